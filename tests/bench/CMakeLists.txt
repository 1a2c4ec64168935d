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

# Hostile inputs (issue 15): each case of the issue's list against the real geoloc-server on
# loopback, its gRPC status and the server CPU it cost (/proc and getrusage); fails unless every
# case gets its expected status within 100 ms of server CPU (or is served). Debian's python3
# (python3-grpcio); ctest builds nothing: build geoloc-server, geoloc-map, geoloc_python_proto.
find_program(GEOLOC_DEBIAN_PYTHON3 python3 PATHS /usr/bin NO_DEFAULT_PATH)
if(NOT GEOLOC_DEBIAN_PYTHON3)
  set(GEOLOC_DEBIAN_PYTHON3 /usr/bin/python3)
endif()
add_test(NAME bench/hostile_cost
  COMMAND ${GEOLOC_DEBIAN_PYTHON3} ${CMAKE_CURRENT_SOURCE_DIR}/hostile_cost.py
    --bin ${PROJECT_BINARY_DIR}/bin --build ${PROJECT_BINARY_DIR} --source ${PROJECT_SOURCE_DIR}
    --work ${CMAKE_CURRENT_BINARY_DIR}/hostile_cost --json ${CMAKE_CURRENT_BINARY_DIR}/hostile_cost.json
    --tries 3 --check --max-cpu-ms 100)
set_tests_properties(bench/hostile_cost PROPERTIES LABELS "integration;process" TIMEOUT 300
  ENVIRONMENT PYTHONDONTWRITEBYTECODE=1 SKIP_RETURN_CODE 77)
