# Real-photo tools (issue 9): orthorectification of posed frames, photo-set import (EXIF / DJI
# XMP), and batch localization with the engine and the plain SIFT baseline side by side.
# Top layer: may link engine/, db/, common/ and client/.
find_package(CLI11 CONFIG REQUIRED)
find_package(exiv2 CONFIG REQUIRED)

geoloc_add_library(NAME tools
  SRCS
    posed_frame.cc
    geoid.cc
    orthorectify.cc
    map_crop.cc
    sift_baseline.cc
    batch_localize.cc
    photo_import.cc
    streetview_photos.cc
  PUBLIC_LINK_LIBS geoloc::localization geoloc::db geoloc::importers geoloc::geo
    geoloc::geometry opencv_core absl::status absl::statusor
  PRIVATE_LINK_LIBS GDAL::GDAL opencv_imgproc opencv_imgcodecs opencv_calib3d opencv_features2d
    exiv2lib yaml-cpp nlohmann_json::nlohmann_json absl::strings absl::str_format)

geoloc_add_library(NAME photos_cli
  SRCS photos_cli.cc
  PUBLIC_LINK_LIBS geoloc::tools
  PRIVATE_LINK_LIBS geoloc::client_io geoloc::server geoloc::util CLI11::CLI11 opencv_imgcodecs absl::strings
    absl::str_format)
geoloc_add_executable(NAME geoloc-photos SRCS photos_main.cc LINK_LIBS geoloc::photos_cli)

geoloc_add_test(NAME tools/posed_frame SRCS posed_frame_test.cc LINK_LIBS geoloc::tools)
geoloc_add_test(NAME tools/orthorectify SRCS orthorectify_test.cc
  LINK_LIBS geoloc::tools geoloc::testing opencv_imgproc)
geoloc_add_test(NAME tools/photo_import SRCS photo_import_test.cc
  LINK_LIBS geoloc::tools geoloc::testing exiv2lib opencv_imgcodecs)
add_subdirectory(load)
add_subdirectory(convert)
# Geotagged street photos -> the street-view CSV of geoloc-map import-streetview (issue 11).
geoloc_add_test(NAME tools/streetview_photos SRCS streetview_photos_test.cc
  LINK_LIBS geoloc::tools geoloc::importers exiv2lib opencv_imgcodecs)
