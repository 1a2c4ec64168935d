# install() rules (included last by the top-level CMakeLists.txt, once every target exists):
#   bin/      geoloc-server, geoloc-client, geoloc-map (and the simulator / evaluator tools)
#   lib/      the thin client library (libgeoloc_client.a) and its wire protocol (libgeoloc_proto.a)
#   include/  client/*.h of the thin client and the generated geoloc/v1/*.pb.h
#   lib/cmake/geoloc_client/  the package config: find_package(geoloc_client) gives
#             geoloc::client (gRPC + protobuf + absl only, like the library itself).
include(GNUInstallDirs)
include(CMakePackageConfigHelpers)

set(_geoloc_programs geoloc-server geoloc-client geoloc-map geoloc-sim geoloc-eval)
foreach(program ${_geoloc_programs})
  if(TARGET ${program})
    install(TARGETS ${program} RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
  endif()
endforeach()

# In the build tree the libraries see their staged headers (cmake/GeolocHelpers.cmake); installed,
# the headers sit under include/ with the same repo-relative paths ("client/geoloc_client.h",
# "geoloc/v1/localization.pb.h").
set_target_properties(geoloc_client PROPERTIES
  EXPORT_NAME client
  INTERFACE_INCLUDE_DIRECTORIES
    "$<BUILD_INTERFACE:${PROJECT_BINARY_DIR}/include/client>;$<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>")
set_target_properties(geoloc_proto PROPERTIES
  EXPORT_NAME proto
  INTERFACE_INCLUDE_DIRECTORIES
    "$<BUILD_INTERFACE:${PROJECT_BINARY_DIR}/proto>;$<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>")
install(TARGETS geoloc_client geoloc_proto EXPORT geoloc_clientTargets
  ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR}
  LIBRARY DESTINATION ${CMAKE_INSTALL_LIBDIR})
# The public headers of the thin library (geoloc_client's sources' headers, nothing of client_io
# or the CLI, which need yaml-cpp / nlohmann-json / CLI11).
install(FILES
    ${PROJECT_SOURCE_DIR}/client/geoloc_client.h
    ${PROJECT_SOURCE_DIR}/client/latency_stats.h
    ${PROJECT_SOURCE_DIR}/client/pose_math.h
    ${PROJECT_SOURCE_DIR}/client/pose_tracker.h
  DESTINATION ${CMAKE_INSTALL_INCLUDEDIR}/client)
install(DIRECTORY ${PROJECT_BINARY_DIR}/proto/geoloc/v1/
  DESTINATION ${CMAKE_INSTALL_INCLUDEDIR}/geoloc/v1
  FILES_MATCHING PATTERN "*.pb.h")

set(_geoloc_cmake_dir ${CMAKE_INSTALL_LIBDIR}/cmake/geoloc_client)
install(EXPORT geoloc_clientTargets NAMESPACE geoloc:: DESTINATION ${_geoloc_cmake_dir})
configure_package_config_file(${PROJECT_SOURCE_DIR}/cmake/geoloc_clientConfig.cmake.in
  ${PROJECT_BINARY_DIR}/geoloc_clientConfig.cmake
  INSTALL_DESTINATION ${_geoloc_cmake_dir})
write_basic_package_version_file(${PROJECT_BINARY_DIR}/geoloc_clientConfigVersion.cmake
  VERSION ${PROJECT_VERSION} COMPATIBILITY SameMinorVersion)
install(FILES ${PROJECT_BINARY_DIR}/geoloc_clientConfig.cmake
  ${PROJECT_BINARY_DIR}/geoloc_clientConfigVersion.cmake
  DESTINATION ${_geoloc_cmake_dir})
