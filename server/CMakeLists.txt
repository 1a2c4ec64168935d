geoloc_add_library(NAME server
  SRCS server_options.cc validation.cc map_context.cc pose_convert.cc engine_adapter.cc session.cc fly_reactor.cc services.cc server.cc server_stats.cc admission.cc auth.cc
  PUBLIC_LINK_LIBS geoloc::proto geoloc::db geoloc::geo geoloc::fusion geoloc::localization geoloc::ortho_engine geoloc::landmark_engine geoloc::marker_engine geoloc::streetview_engine geoloc::engine_core geoloc::logging geoloc::util gRPC::grpc++
  PRIVATE_LINK_LIBS geoloc::image gRPC::grpc++_reflection yaml-cpp absl::str_format)
geoloc_add_executable(NAME geoloc-server SRCS server_main.cc LINK_LIBS geoloc::server)

geoloc_add_test(NAME server/server_options SRCS server_options_test.cc
  LINK_LIBS geoloc::server yaml-cpp)
geoloc_add_test(NAME server/validation SRCS validation_test.cc
  LINK_LIBS geoloc::server opencv_core opencv_imgcodecs)
geoloc_add_test(NAME server/session SRCS session_test.cc
  LINK_LIBS geoloc::server opencv_core opencv_imgcodecs)
geoloc_add_test(NAME server/session_cluster SRCS session_cluster_test.cc
  LINK_LIBS geoloc::server geoloc::postgres_test_util opencv_core opencv_imgcodecs LABELS integration)
geoloc_add_test(NAME server/engine_adapter SRCS engine_adapter_test.cc LINK_LIBS geoloc::server)
geoloc_add_test(NAME server/engine_adapter_map_points SRCS engine_adapter_map_points_test.cc
  LINK_LIBS geoloc::server)
geoloc_add_test(NAME server/pose_convert SRCS pose_convert_test.cc LINK_LIBS geoloc::server)
geoloc_add_test(NAME server/session_attitude SRCS session_attitude_test.cc
  LINK_LIBS geoloc::server geoloc::testing opencv_core opencv_imgcodecs LABELS slow)
geoloc_add_test(NAME server/admission SRCS admission_test.cc LINK_LIBS geoloc::server)
