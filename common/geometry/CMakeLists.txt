geoloc_add_library(NAME geometry INTERFACE HDRS rigid3.h PUBLIC_LINK_LIBS Eigen3::Eigen)
geoloc_add_test(NAME geometry/rigid3 SRCS rigid3_test.cc LINK_LIBS geoloc::geometry)
