# Landmark engine (seed 003, issue 12): templates with GCPs from the map (ReferenceStore only),
# AKAZE recognition with the edge-correlation guard, GCP georeferencing of the frame, UAV
# position and PnP pose.
geoloc_add_library(NAME landmarks
  SRCS gcp_fit.cc landmark_template.cc landmark_recognizer.cc landmark_georeferencer.cc
  PUBLIC_LINK_LIBS geoloc::localization geoloc::geo geoloc::image geoloc::map Eigen3::Eigen
    opencv_core absl::status absl::statusor
  PRIVATE_LINK_LIBS geoloc::util opencv_imgproc opencv_imgcodecs opencv_calib3d
    opencv_features2d opencv_flann absl::strings absl::str_format)

geoloc_add_test(NAME landmarks/gcp_fit SRCS gcp_fit_test.cc LINK_LIBS geoloc::landmarks)
geoloc_add_test(NAME landmarks/landmark_recognizer SRCS landmark_recognizer_test.cc
  LINK_LIBS geoloc::landmarks geoloc::testing opencv_imgproc)
geoloc_add_test(NAME landmarks/landmark_georeferencer SRCS landmark_georeferencer_test.cc
  LINK_LIBS geoloc::landmarks geoloc::testing)
geoloc_add_test(NAME landmarks/landmark_template SRCS landmark_template_test.cc
  LINK_LIBS geoloc::landmarks geoloc::importers geoloc::db geoloc::testing)
# Real data: templates from an NGI ortho recognized in the overlapping raw frame (Skipped when
# ../shared/data is absent).
geoloc_add_test(NAME landmarks/landmark_realdata SRCS landmark_realdata_test.cc
  LINK_LIBS geoloc::landmarks geoloc::tools geoloc::testing opencv_imgcodecs LABELS realdata)

# Recognition latency per 640x480 keyframe against 1..1000 templates on one core (issue 12).
if(GEOLOC_BUILD_BENCHMARKS)
  geoloc_add_executable(NAME geoloc-landmark-benchmark SRCS landmark_benchmark.cc
    LINK_LIBS geoloc::landmarks benchmark::benchmark opencv_imgproc)
endif()

# The recognizer + georeferencer as an engine::Engine (own target: engine_core sits between).
geoloc_add_library(NAME landmark_engine
  SRCS landmark_engine.cc
  PUBLIC_LINK_LIBS geoloc::engine_core geoloc::landmarks
  PRIVATE_LINK_LIBS geoloc::util opencv_imgproc absl::str_format)
geoloc_add_test(NAME landmarks/landmark_engine SRCS landmark_engine_test.cc
  LINK_LIBS geoloc::landmark_engine geoloc::importers geoloc::db geoloc::testing opencv_imgproc)
