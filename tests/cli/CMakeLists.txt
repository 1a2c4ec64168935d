# Process-level tests of the command lines and the install tree (not gtest binaries).
find_package(Python3 COMPONENTS Interpreter REQUIRED)
set(_cli_args ${PROJECT_BINARY_DIR}/bin ${PROJECT_VERSION})
if(GEOLOC_BUILD_BENCHMARKS)
  list(APPEND _cli_args --with-ortho-eval)
endif()
add_test(NAME cli/contract
  COMMAND ${Python3_EXECUTABLE} ${CMAKE_CURRENT_SOURCE_DIR}/cli_contract_test.py ${_cli_args})
set_tests_properties(cli/contract PROPERTIES LABELS process TIMEOUT 600)

add_test(NAME cli/install
  COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/install_test.sh ${PROJECT_BINARY_DIR} ${PROJECT_SOURCE_DIR})
set_tests_properties(cli/install PROPERTIES LABELS install TIMEOUT 900)
