# Localization engines (gRPC-free): orthophoto registration (seed 001 OML, seed 003) and object
# geolocation. Reads the map through common/map ReferenceStore only.
geoloc_add_library(NAME localization
  SRCS
    terrain.cc
    ortho_registrar_options.cc
    ground_pose.cc
    registration_checks.cc
    ortho_tile_cache.cc
    rendered_reference_cache.cc
    ortho_model.cc
    keyframe_view.cc
    point_refinement.cc
    ortho_registrar.cc
    object_geolocator.cc
  PUBLIC_LINK_LIBS geoloc::geo geoloc::geometry geoloc::image geoloc::map Eigen3::Eigen
    opencv_core absl::status absl::statusor
  PRIVATE_LINK_LIBS opencv_imgproc opencv_imgcodecs opencv_calib3d opencv_features2d
    absl::strings absl::str_format)

# The registrar as an engine::Engine (its own target: engine_core sits between the two).
geoloc_add_library(NAME ortho_engine
  SRCS ortho_engine.cc
  PUBLIC_LINK_LIBS geoloc::engine_core geoloc::localization
  PRIVATE_LINK_LIBS absl::str_format)

geoloc_add_test(NAME localization/terrain SRCS terrain_test.cc LINK_LIBS geoloc::localization)
geoloc_add_test(NAME localization/point_refinement SRCS point_refinement_test.cc
  LINK_LIBS geoloc::localization geoloc::testing opencv_imgproc)
geoloc_add_test(NAME localization/ground_pose SRCS ground_pose_test.cc
  LINK_LIBS geoloc::localization opencv_calib3d)
geoloc_add_test(NAME localization/registration_checks SRCS registration_checks_test.cc
  LINK_LIBS geoloc::localization geoloc::testing opencv_imgproc)
geoloc_add_test(NAME localization/ortho_registrar SRCS ortho_registrar_test.cc
  LINK_LIBS geoloc::localization geoloc::testing opencv_imgproc opencv_imgcodecs
    opencv_calib3d LABELS slow)
geoloc_add_test(NAME localization/object_geolocator SRCS object_geolocator_test.cc
  LINK_LIBS geoloc::localization)
geoloc_add_test(NAME localization/ortho_model SRCS ortho_model_test.cc
  LINK_LIBS geoloc::localization geoloc::testing opencv_imgcodecs opencv_calib3d
  LABELS unit realdata)
# Wrong-place calibration of the acceptance test (1,000 wrong-place trials + a permissive subset).
geoloc_add_test(NAME localization/ortho_acceptance SRCS ortho_acceptance_test.cc
  LINK_LIBS geoloc::localization geoloc::testing opencv_imgproc opencv_imgcodecs LABELS slow)
if(GEOLOC_BUILD_TESTS)
  # 1,300 registrations: several minutes on one free core, more on a loaded machine.
  set_tests_properties(localization/ortho_acceptance PROPERTIES TIMEOUT 900)
endif()

# Engines of their own folders.
add_subdirectory(markers)
add_subdirectory(landmarks)
add_subdirectory(streetview)
geoloc_add_test(NAME localization/rendered_reference_cache SRCS rendered_reference_cache_test.cc
  LINK_LIBS geoloc::localization geoloc::testing geoloc::db)
