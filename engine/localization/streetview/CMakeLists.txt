# Street-view engine (seed 000, issue 11): ASIFT-style virtual views, FLANN over the street-view
# database with (image, view) histogram voting, USAC verification; the plain SIFT baseline; PnP
# of a recognized street view against the keyframe's VO map points.
geoloc_add_library(NAME streetview
  SRCS virtual_views.cc place_recognizer.cc plain_baseline.cc street_view_pnp.cc
  PUBLIC_LINK_LIBS geoloc::image geoloc::geometry Eigen3::Eigen opencv_core opencv_flann
    opencv_calib3d absl::status absl::statusor
  PRIVATE_LINK_LIBS opencv_imgproc opencv_features2d absl::strings
    absl::str_format)

geoloc_add_test(NAME streetview/street_view_pnp SRCS street_view_pnp_test.cc
  LINK_LIBS geoloc::streetview)
geoloc_add_test(NAME streetview/virtual_views SRCS virtual_views_test.cc
  LINK_LIBS geoloc::streetview opencv_imgproc opencv_calib3d)
# ~15-30 s on a free core (10 facades with three views each, a dozen recognitions).
geoloc_add_test(NAME streetview/place_recognizer SRCS place_recognizer_test.cc
  LINK_LIBS geoloc::streetview opencv_imgproc opencv_calib3d LABELS slow)
# Street views loaded by area from a source (the server path), cache cap, prefetch, early exit.
geoloc_add_test(NAME streetview/place_recognizer_source SRCS place_recognizer_source_test.cc
  LINK_LIBS geoloc::streetview opencv_imgproc opencv_calib3d)
# Real data: leave-one-out retrieval over the 29 Lund street photos (OpenSfM sample), scored by
# GPS, engine and plain baseline side by side. Skipped when ../shared/data is absent.
geoloc_add_test(NAME streetview/streetview_realdata SRCS streetview_realdata_test.cc
  LINK_LIBS geoloc::streetview geoloc::geo geoloc::testing geoloc::eval opencv_imgcodecs
    opencv_imgproc absl::str_format
  LABELS realdata slow)

# The recognizer as an engine::Engine (own target: engine_core sits between).
geoloc_add_library(NAME streetview_engine
  SRCS streetview_engine.cc
  PUBLIC_LINK_LIBS geoloc::engine_core geoloc::streetview geoloc::geo
  PRIVATE_LINK_LIBS opencv_calib3d absl::strings absl::str_format)
geoloc_add_test(NAME streetview/streetview_engine SRCS streetview_engine_test.cc
  LINK_LIBS geoloc::streetview_engine geoloc::importers geoloc::db opencv_imgcodecs
    opencv_imgproc LABELS slow)

# Recognition latency per 640x480 keyframe with and without a prior (issue 11 goal).
if(GEOLOC_BUILD_BENCHMARKS)
  geoloc_add_executable(NAME geoloc-streetview-benchmark SRCS streetview_benchmark.cc
    LINK_LIBS geoloc::streetview benchmark::benchmark opencv_imgproc opencv_calib3d)
endif()
