# Integration tests: the real binaries on loopback.
geoloc_add_library(NAME integration_testing
  SRCS flight_fixture.cc fly_test_util.cc csv_rows.cc
  PUBLIC_LINK_LIBS geoloc::testing geoloc::util geoloc::proto geoloc::geo GTest::gtest gRPC::grpc++ absl::strings opencv_core opencv_imgcodecs opencv_imgproc)
set(integration_bins geoloc-server geoloc-map geoloc-client)
geoloc_add_test(NAME integration/fly_end_to_end SRCS fly_end_to_end_test.cc
  LINK_LIBS geoloc::integration_testing geoloc::db absl::strings LABELS integration process)
geoloc_add_test(NAME integration/bad_input SRCS bad_input_test.cc
  LINK_LIBS geoloc::integration_testing geoloc::db LABELS integration process)
if(TARGET test_integration_fly_end_to_end)  # absent with GEOLOC_BUILD_TESTS=OFF
  add_dependencies(test_integration_fly_end_to_end ${integration_bins})
endif()
if(TARGET test_integration_bad_input)  # absent with GEOLOC_BUILD_TESTS=OFF
  add_dependencies(test_integration_bad_input ${integration_bins})
endif()
geoloc_add_test(NAME integration/shutdown SRCS shutdown_test.cc
  LINK_LIBS geoloc::integration_testing geoloc::db LABELS integration process)
if(TARGET test_integration_shutdown)  # absent with GEOLOC_BUILD_TESTS=OFF
  add_dependencies(test_integration_shutdown ${integration_bins})
endif()
geoloc_add_test(NAME integration/ortho_flight SRCS ortho_flight_test.cc
  LINK_LIBS geoloc::integration_testing geoloc::geo absl::strings LABELS integration process slow)
if(TARGET test_integration_ortho_flight)  # absent with GEOLOC_BUILD_TESTS=OFF
  add_dependencies(test_integration_ortho_flight ${integration_bins} geoloc-sim)
endif()
geoloc_add_test(NAME integration/server_logging SRCS server_logging_test.cc
  LINK_LIBS geoloc::integration_testing LABELS integration process slow)
if(TARGET test_integration_server_logging)  # absent with GEOLOC_BUILD_TESTS=OFF
  add_dependencies(test_integration_server_logging ${integration_bins})
endif()
geoloc_add_test(NAME integration/marker_fix SRCS marker_fix_test.cc
  LINK_LIBS geoloc::integration_testing geoloc::marker_scene geoloc::geo opencv_imgcodecs
  LABELS integration process)
if(TARGET test_integration_marker_fix)  # absent with GEOLOC_BUILD_TESTS=OFF
  add_dependencies(test_integration_marker_fix ${integration_bins})
endif()
geoloc_add_test(NAME integration/landmark_fix SRCS landmark_fix_test.cc
  LINK_LIBS geoloc::integration_testing geoloc::landmarks geoloc::geo geoloc::map geoloc::testing opencv_imgcodecs
    opencv_imgproc
  LABELS integration process)
if(TARGET test_integration_landmark_fix)  # absent with GEOLOC_BUILD_TESTS=OFF
  add_dependencies(test_integration_landmark_fix ${integration_bins})
endif()
geoloc_add_test(NAME integration/admission SRCS admission_test.cc
  LINK_LIBS geoloc::integration_testing LABELS integration process)
if(TARGET test_integration_admission)  # absent with GEOLOC_BUILD_TESTS=OFF
  add_dependencies(test_integration_admission geoloc-server geoloc-map)
endif()
geoloc_add_test(NAME integration/security SRCS security_test.cc
  LINK_LIBS geoloc::integration_testing geoloc::db LABELS integration process)
if(TARGET test_integration_security)  # absent with GEOLOC_BUILD_TESTS=OFF
  add_dependencies(test_integration_security geoloc-server geoloc-map)
endif()
geoloc_add_test(NAME integration/marker_session_flight SRCS marker_session_flight_test.cc
  LINK_LIBS geoloc::integration_testing geoloc::marker_scene geoloc::geo opencv_imgcodecs
  LABELS integration process)
if(TARGET test_integration_marker_session_flight)  # absent with GEOLOC_BUILD_TESTS=OFF
  add_dependencies(test_integration_marker_session_flight ${integration_bins})
endif()
# Issue 13 item 4: the client's detection tracks geolocated by ray convergence through the
# fused poses of a marker walk (no ortho tiles in the map).
geoloc_add_test(NAME integration/track_rays_flight SRCS track_rays_flight_test.cc
  LINK_LIBS geoloc::integration_testing geoloc::markers geoloc::marker_scene geoloc::geo opencv_imgcodecs
    opencv_calib3d
  LABELS integration process)
if(TARGET test_integration_track_rays_flight)  # absent with GEOLOC_BUILD_TESTS=OFF
  add_dependencies(test_integration_track_rays_flight ${integration_bins})
endif()
geoloc_add_test(NAME integration/altitude_fusion SRCS altitude_fusion_test.cc
  LINK_LIBS geoloc::integration_testing geoloc::testing geoloc::db geoloc::geo
  LABELS integration process)
if(TARGET test_integration_altitude_fusion)  # absent with GEOLOC_BUILD_TESTS=OFF
  add_dependencies(test_integration_altitude_fusion geoloc-server geoloc-map)
endif()
# Issue 10 item 4: a server killed mid-flight, restarted, the session resumed through the C++
# client library: its answers against an uninterrupted run (fusion inputs replayed).
geoloc_add_test(NAME integration/resume_fusion SRCS resume_fusion_test.cc
  LINK_LIBS geoloc::integration_testing geoloc::client geoloc::marker_scene geoloc::geo
    SQLite::SQLite3 opencv_imgcodecs
  LABELS integration process)
if(TARGET test_integration_resume_fusion)  # absent with GEOLOC_BUILD_TESTS=OFF
  add_dependencies(test_integration_resume_fusion geoloc-server geoloc-map)
endif()
# Issue 10 item 6: the client's CurrentPose at 30 Hz between 1 Hz answers, against the
# simulator's ground truth, through the real server on loopback.
geoloc_add_test(NAME integration/current_pose SRCS current_pose_test.cc
  LINK_LIBS geoloc::integration_testing geoloc::client geoloc::testing geoloc::geo
  LABELS integration process)
if(TARGET test_integration_current_pose)  # absent with GEOLOC_BUILD_TESTS=OFF
  add_dependencies(test_integration_current_pose geoloc-server geoloc-map)
endif()
