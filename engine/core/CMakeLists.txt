# The interface every localization engine implements (Engine, KeyframeInput, FixCandidate).
geoloc_add_library(NAME engine_core
  SRCS keyframe_input.cc search_region.cc
  PUBLIC_LINK_LIBS geoloc::image geoloc::geometry geoloc::map Eigen3::Eigen
    opencv_core absl::status absl::statusor absl::synchronization
  PRIVATE_LINK_LIBS opencv_imgcodecs)
geoloc_add_test(NAME engine_core/keyframe_input SRCS keyframe_input_test.cc
  LINK_LIBS geoloc::engine_core geoloc::testing opencv_imgproc opencv_imgcodecs)
geoloc_add_test(NAME engine_core/search_region SRCS search_region_test.cc
  LINK_LIBS geoloc::engine_core)
