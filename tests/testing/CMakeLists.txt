# Test and benchmark support shared by every layer's tests (never linked by production code):
# synthetic ortho scenes imported into a real SQLite map, synthetic flights with drifting VO and
# the KITTI loader for fusion, the server subprocess helper.
geoloc_add_library(NAME testing
  SRCS synthetic_flight.cc fusion_evaluation.cc server_process.cc data_dir.cc
  PUBLIC_LINK_LIBS geoloc::fusion geoloc::localization geoloc::db geoloc::importers geoloc::geo
    opencv_core opencv_imgproc opencv_imgcodecs opencv_calib3d absl::status absl::statusor
  PRIVATE_LINK_LIBS absl::strings absl::str_format)
# Where RealDataDir looks when ctest has not set the environment (binaries run by hand).
set_source_files_properties(data_dir.cc PROPERTIES
  COMPILE_DEFINITIONS "GEOLOC_DEFAULT_DATA_DIR=\"${GEOLOC_DATA_DIR}\"")
