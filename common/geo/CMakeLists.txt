geoloc_add_library(NAME geo
  SRCS geodetic.cc crs_transform.cc raster_georeference.cc attitude.cc
  PUBLIC_LINK_LIBS geoloc::util Eigen3::Eigen GeographicLib::GeographicLib absl::status absl::statusor
  PRIVATE_LINK_LIBS PkgConfig::PROJ absl::str_format)
geoloc_add_test(NAME geo/geodetic SRCS geodetic_test.cc LINK_LIBS geoloc::geo)
geoloc_add_test(NAME geo/raster_georeference SRCS raster_georeference_test.cc LINK_LIBS geoloc::geo)
geoloc_add_test(NAME geo/crs_transform SRCS crs_transform_test.cc LINK_LIBS geoloc::geo)
geoloc_add_test(NAME geo/attitude SRCS attitude_test.cc LINK_LIBS geoloc::geo)
