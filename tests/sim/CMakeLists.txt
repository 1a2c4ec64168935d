# geoloc-sim: synthetic world, renderer and flights with ground truth (issue 3).
geoloc_add_library(NAME sim
  SRCS camera_model.cc world.cc ground_shader.cc scene.cc renderer.cc appearance.cc geotiff.cc
    world_writer.cc trajectory.cc vo_sim.cc map_point_sim.cc gnss_sim.cc detection_sim.cc
    flight.cc
  PUBLIC_LINK_LIBS geoloc::geo geoloc::geometry geoloc::util opencv_core opencv_imgproc
    opencv_imgcodecs opencv_aruco absl::status absl::statusor absl::strings absl::str_format
  PRIVATE_LINK_LIBS GDAL::GDAL nlohmann_json::nlohmann_json Threads::Threads)

geoloc_add_executable(NAME geoloc-sim SRCS main.cc LINK_LIBS geoloc::sim)

geoloc_add_test(NAME sim/camera_model SRCS camera_model_test.cc LINK_LIBS geoloc::sim)
geoloc_add_test(NAME sim/renderer SRCS renderer_test.cc LINK_LIBS geoloc::sim opencv_aruco)
geoloc_add_test(NAME sim/world SRCS world_test.cc LINK_LIBS geoloc::sim)
geoloc_add_test(NAME sim/ground_shader SRCS ground_shader_test.cc LINK_LIBS geoloc::sim)
geoloc_add_test(NAME sim/vo_sim SRCS vo_sim_test.cc LINK_LIBS geoloc::sim)
geoloc_add_test(NAME sim/gnss_sim SRCS gnss_sim_test.cc LINK_LIBS geoloc::sim)
geoloc_add_test(NAME sim/geotiff SRCS geotiff_test.cc LINK_LIBS geoloc::sim GDAL::GDAL)
geoloc_add_test(NAME sim/determinism SRCS determinism_test.cc LINK_LIBS geoloc::sim)
geoloc_add_test(NAME sim/map_point_sim SRCS map_point_sim_test.cc LINK_LIBS geoloc::sim)

# Seed 000's place-recognition evaluation on a sim flight (issue 11): recall at 100 % precision
# of the keyframes among the map's street views, scored by the scene geometry; confusion PNG.
geoloc_add_executable(NAME geoloc-streetview-eval SRCS streetview_flight_eval.cc
  LINK_LIBS geoloc::sim geoloc::streetview_engine geoloc::db geoloc::eval geoloc::bench_flight_files
    geoloc::util opencv_imgcodecs opencv_imgproc absl::str_format)
