# Marker engine (seed 002, issue 13): ArUco detection + PnP with covariance, multiple line
# convergence, plane alignment, local and global (ENU) marker frames.
geoloc_add_library(NAME markers
  SRCS
    marker_detector.cc
    line_convergence.cc
    plane_alignment.cc
    marker_frames.cc
    vo_path_correction.cc
    ground_plane_scale.cc
    marker_point_fusion.cc
    marker_session.cc
    track_rays.cc
  PUBLIC_LINK_LIBS geoloc::geometry geoloc::image geoloc::map geoloc::geo Eigen3::Eigen
    opencv_core opencv_aruco absl::status absl::statusor
  PRIVATE_LINK_LIBS opencv_imgproc opencv_calib3d absl::strings)

# Synthetic marker images (test support only: the tests, the evaluation, the benchmark).
geoloc_add_library(NAME marker_scene
  SRCS marker_scene_test_util.cc
  PUBLIC_LINK_LIBS geoloc::geometry geoloc::image opencv_core opencv_aruco
  PRIVATE_LINK_LIBS opencv_imgproc)

geoloc_add_test(NAME markers/marker_detector SRCS marker_detector_test.cc
  LINK_LIBS geoloc::markers geoloc::marker_scene)
geoloc_add_test(NAME markers/line_convergence SRCS line_convergence_test.cc
  LINK_LIBS geoloc::markers)
geoloc_add_test(NAME markers/plane_alignment SRCS plane_alignment_test.cc
  LINK_LIBS geoloc::markers)
geoloc_add_test(NAME markers/vo_path_correction SRCS vo_path_correction_test.cc
  LINK_LIBS geoloc::markers)
geoloc_add_test(NAME markers/marker_point_fusion SRCS marker_point_fusion_test.cc
  LINK_LIBS geoloc::markers)
geoloc_add_test(NAME markers/marker_session SRCS marker_session_test.cc
  LINK_LIBS geoloc::markers geoloc::marker_scene)
geoloc_add_test(NAME markers/track_rays SRCS track_rays_test.cc
  LINK_LIBS geoloc::markers opencv_calib3d)
geoloc_add_test(NAME markers/marker_frames SRCS marker_frames_test.cc
  LINK_LIBS geoloc::markers)
# Detection + PnP on the OpenCV tutorial photos (../shared/data/aruco_opencv_tutorial);
# Skipped when the set is absent.
geoloc_add_test(NAME markers/marker_realdata SRCS marker_realdata_test.cc
  LINK_LIBS geoloc::markers geoloc::testing opencv_imgcodecs nlohmann_json::nlohmann_json
  LABELS realdata)
# Seed 002's markers scenario: 20 repetitions x 2 camera attitudes, rendered and detected
# (about 30 s on one core); GEOLOC_MARKER_EVAL_RUNS=80 gives the seed's 80-run table.
geoloc_add_test(NAME markers/marker_seed_eval
  SRCS marker_seed_eval_test.cc marker_seed_scenario_test_util.cc
  LINK_LIBS geoloc::markers geoloc::marker_scene LABELS slow)

if(GEOLOC_BUILD_BENCHMARKS)
  geoloc_add_executable(NAME geoloc-marker-benchmark SRCS marker_benchmark.cc
    LINK_LIBS geoloc::markers geoloc::marker_scene benchmark::benchmark)
endif()

# Surveyed markers as an engine::Engine (own target: engine_core sits between).
geoloc_add_library(NAME marker_engine
  SRCS marker_engine.cc
  PUBLIC_LINK_LIBS geoloc::engine_core geoloc::markers
  PRIVATE_LINK_LIBS geoloc::util absl::str_format)
geoloc_add_test(NAME markers/marker_engine SRCS marker_engine_test.cc
  LINK_LIBS geoloc::marker_engine geoloc::marker_scene geoloc::geo geoloc::db)
geoloc_add_test(NAME markers/ground_plane_scale SRCS ground_plane_scale_test.cc
  LINK_LIBS geoloc::markers)
