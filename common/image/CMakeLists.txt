geoloc_add_library(NAME image
  SRCS jpeg_header.cc
  PUBLIC_LINK_LIBS absl::status absl::statusor
  PRIVATE_LINK_LIBS absl::str_format)
geoloc_add_test(NAME image/jpeg_header SRCS jpeg_header_test.cc
  LINK_LIBS geoloc::image opencv_core opencv_imgcodecs)
