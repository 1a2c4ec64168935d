# Session fusion engine (issue 5): VO + absolute fixes -> global pose per keyframe.
geoloc_add_library(NAME fusion
  SRCS fusion_types.cc fusion_options.cc paper_scale_estimator.cc paper_alignment.cc
    sim3_alignment.cc chain_covariance.cc pose_graph.cc session_fusion.cc
    session_fusion_segments.cc geodetic_pose.cc
  PUBLIC_LINK_LIBS geoloc::geometry geoloc::geo geoloc::util Ceres::ceres Eigen3::Eigen absl::status
    absl::statusor
  PRIVATE_LINK_LIBS absl::strings absl::str_format)


geoloc_add_test(NAME fusion/paper_scale_estimator SRCS paper_scale_estimator_test.cc
  LINK_LIBS geoloc::fusion)
geoloc_add_test(NAME fusion/sim3_alignment SRCS sim3_alignment_test.cc LINK_LIBS geoloc::fusion)
geoloc_add_test(NAME fusion/chain_covariance SRCS chain_covariance_test.cc LINK_LIBS geoloc::fusion)
geoloc_add_test(NAME fusion/pose_graph SRCS pose_graph_test.cc LINK_LIBS geoloc::testing)
geoloc_add_test(NAME fusion/session_fusion SRCS session_fusion_test.cc
  LINK_LIBS geoloc::testing)
geoloc_add_test(NAME fusion/geodetic_pose SRCS geodetic_pose_test.cc LINK_LIBS geoloc::fusion)
geoloc_add_test(NAME fusion/pose_graph_factors SRCS pose_graph_factors_test.cc
  LINK_LIBS geoloc::fusion)
geoloc_add_test(NAME fusion/evaluation SRCS fusion_evaluation_test.cc
  LINK_LIBS geoloc::testing absl::str_format LABELS slow realdata)
geoloc_add_test(NAME fusion/live SRCS live_fusion_test.cc
  LINK_LIBS geoloc::testing absl::str_format LABELS slow)
