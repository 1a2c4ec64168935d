# Scale-out deployment (issue 14 item 5): deploy/ checked against the real server, and nginx in
# front of two real replicas on one SQLite store, or on a shared PostgreSQL results log. Both scripts run under Debian's /usr/bin/python3
# (python3-yaml); the nginx test reports Skipped without nginx (Debian package nginx).
# ctest builds nothing: `cmake --build build --target deploy_deps` before `ctest -R deploy/`.
find_program(GEOLOC_DEBIAN_PYTHON3 python3 PATHS /usr/bin NO_DEFAULT_PATH)
if(NOT GEOLOC_DEBIAN_PYTHON3)
  set(GEOLOC_DEBIAN_PYTHON3 /usr/bin/python3)
endif()

add_custom_target(deploy_deps)
foreach(target geoloc-server geoloc-map geoloc-client geoloc-sim)
  if(TARGET ${target})
    add_dependencies(deploy_deps ${target})
  endif()
endforeach()

add_test(NAME deploy/manifests
  COMMAND ${GEOLOC_DEBIAN_PYTHON3} ${CMAKE_CURRENT_SOURCE_DIR}/manifests_test.py
    --bin ${PROJECT_BINARY_DIR}/bin --source ${PROJECT_SOURCE_DIR})
set_tests_properties(deploy/manifests PROPERTIES LABELS "process;deploy" TIMEOUT 60
  SKIP_RETURN_CODE 77)

add_test(NAME deploy/nginx_replicas
  COMMAND ${GEOLOC_DEBIAN_PYTHON3} ${CMAKE_CURRENT_SOURCE_DIR}/nginx_replicas_test.py
    --bin ${PROJECT_BINARY_DIR}/bin --source ${PROJECT_SOURCE_DIR}
    --work ${CMAKE_CURRENT_BINARY_DIR}/work --drones 8 --strict)
set_tests_properties(deploy/nginx_replicas PROPERTIES LABELS "process;deploy" TIMEOUT 300
  ENVIRONMENT PYTHONDONTWRITEBYTECODE=1
  SKIP_RETURN_CODE 77)

# The same scenario with the replicas on a shared PostgreSQL results log (a real server the test
# starts on loopback, postgres_harness.py), each replica with its own copy of the map file as on
# separate hosts; 20 drones (issue 14: "flies 20 drones through it"); Skipped without the
# postgresql-15 server binaries.
add_test(NAME deploy/nginx_replicas_postgres
  COMMAND ${GEOLOC_DEBIAN_PYTHON3} ${CMAKE_CURRENT_SOURCE_DIR}/nginx_replicas_test.py
    --bin ${PROJECT_BINARY_DIR}/bin --source ${PROJECT_SOURCE_DIR}
    --work ${CMAKE_CURRENT_BINARY_DIR}/work --drones 20 --strict --results-store postgres)
set_tests_properties(deploy/nginx_replicas_postgres PROPERTIES
  LABELS "process;deploy;integration" TIMEOUT 300
  ENVIRONMENT PYTHONDONTWRITEBYTECODE=1
  SKIP_RETURN_CODE 77)

# HTTP/2 rapid reset (issue 15): 20,000 HEADERS + RST_STREAM pairs on one connection against the
# real server, directly and through nginx with deploy/nginx-grpc.conf, an honest client beside.
add_test(NAME deploy/rapid_reset
  COMMAND ${GEOLOC_DEBIAN_PYTHON3} ${CMAKE_CURRENT_SOURCE_DIR}/rapid_reset_test.py
    --bin ${PROJECT_BINARY_DIR}/bin --source ${PROJECT_SOURCE_DIR}
    --work ${CMAKE_CURRENT_BINARY_DIR}/work --pairs 20000)
set_tests_properties(deploy/rapid_reset PROPERTIES LABELS "process;deploy;reliability" TIMEOUT 180
  ENVIRONMENT PYTHONDONTWRITEBYTECODE=1
  SKIP_RETURN_CODE 77)
