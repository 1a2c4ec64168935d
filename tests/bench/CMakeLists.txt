# Google Benchmark executables (one block per benchmark).
if(GEOLOC_BUILD_BENCHMARKS)
  geoloc_add_executable(NAME geoloc-bench-fusion
    SRCS fusion_benchmark.cc
    LINK_LIBS geoloc::fusion geoloc::testing benchmark::benchmark)
endif()

# Readers of geoloc-sim flight directories shared by the evaluators below.
geoloc_add_library(NAME bench_flight_files SRCS flight_files.cc
  PUBLIC_LINK_LIBS geoloc::image PRIVATE_LINK_LIBS absl::strings opencv_core)

# Ortho registration (issue 4): per-keyframe latency split by stage vs feature extraction
# alone, and geoloc-ortho-eval, which scores the registrar and object geolocation on sim flights.
if(GEOLOC_BUILD_BENCHMARKS)
  geoloc_add_executable(NAME geoloc-ortho-benchmark SRCS ortho_benchmark.cc
    LINK_LIBS geoloc::localization geoloc::importers geoloc::testing benchmark::benchmark
      opencv_imgcodecs opencv_imgproc)
  geoloc_add_executable(NAME geoloc-ortho-eval SRCS ortho_flight_eval.cc
    LINK_LIBS geoloc::bench_flight_files geoloc::localization geoloc::db opencv_imgcodecs opencv_imgproc absl::strings
      absl::str_format)
endif()

# Real-data evaluation (issue 9): geoloc-photos' orthorectify + localize on the NGI and ODM
# frames of ../shared/data; Skipped when the data is absent (tests/bench/realdata_eval.sh is
# the same evaluation as a command).
geoloc_add_test(NAME bench/realdata_eval SRCS realdata_eval_test.cc
  LINK_LIBS geoloc::tools geoloc::testing geoloc::importers geoloc::db nlohmann_json::nlohmann_json
    opencv_imgcodecs
  LABELS realdata)

# Street-view retrieval latency and memory against maps of 1,000 to 100,000 street views loaded
# by footprint (issue 11), and the no-prior curve.
if(GEOLOC_BUILD_BENCHMARKS)
  geoloc_add_executable(NAME geoloc-streetview-scale SRCS streetview_scale_benchmark.cc
    LINK_LIBS geoloc::streetview geoloc::db geoloc::geo absl::strings absl::str_format)
endif()

# Landmark engine on a sim flight (issue 12): false positives over the km flown, recall with a
# landmark fully in view, camera error per fix (seed 003 experiment (b)); see
# tests/bench/landmark_flight_eval.sh.
geoloc_add_executable(NAME geoloc-landmark-eval SRCS landmark_flight_eval.cc
  LINK_LIBS geoloc::bench_flight_files geoloc::landmark_engine geoloc::importers geoloc::db geoloc::util nlohmann_json::nlohmann_json
    opencv_imgcodecs opencv_imgproc opencv_calib3d absl::strings absl::str_format)

# Map growth (issue 14 item 6): footprint query, cold tile loads and store opening on maps of
# 1,000 / 10,000 / 100,000 ortho tiles (built once into GEOLOC_BENCH_DIR).
if(GEOLOC_BUILD_BENCHMARKS)
  geoloc_add_executable(NAME geoloc-map-scale-benchmark SRCS map_scale_benchmark.cc
    LINK_LIBS geoloc::localization geoloc::db geoloc::geo benchmark::benchmark opencv_imgcodecs)
endif()
