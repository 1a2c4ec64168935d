geoloc_add_library(NAME image
  SRCS jpeg_header.cc feature_extractor.cc feature_matcher.cc camera_model.cc
  PUBLIC_LINK_LIBS absl::status absl::statusor opencv_core
  PRIVATE_LINK_LIBS absl::str_format absl::strings opencv_imgproc opencv_features2d opencv_flann
    opencv_calib3d)
geoloc_add_test(NAME image/jpeg_header SRCS jpeg_header_test.cc
  LINK_LIBS geoloc::image opencv_core opencv_imgcodecs)
geoloc_add_test(NAME image/feature_extractor SRCS feature_extractor_test.cc
  LINK_LIBS geoloc::image geoloc::testing opencv_imgproc)
geoloc_add_test(NAME image/feature_matcher SRCS feature_matcher_test.cc
  LINK_LIBS geoloc::image geoloc::testing opencv_imgproc opencv_calib3d)
