# Helpers every CMakeLists.txt in the tree uses (COLMAP CMakeHelper style):
#   geoloc_add_library(NAME name SRCS ... [PUBLIC_LINK_LIBS ...] [PRIVATE_LINK_LIBS ...])
#     -> static library geoloc_<name>, alias geoloc::<name>; its headers staged on their own
#        (see geoloc_stage_headers), so using a header means linking its library.
#   geoloc_add_executable(NAME name SRCS ... [LINK_LIBS ...])
#   geoloc_add_test(NAME module/name SRCS ... [LINK_LIBS ...] [LABELS ...] [ENVIRONMENT ...])
#     -> gtest binary registered with CTest under the name module/name.

# Each library's headers are staged (symlinked) into build/include/<name>/<path in repo>, and
# that folder is the library's only public include directory: a target sees a header only when it
# links the library that owns it, so an undeclared dependency fails to build. A library owns the
# *.h files in the folders of its sources (HDRS adds more; INTERFACE makes a header-only library).
function(geoloc_stage_headers target name)
  set(stage ${PROJECT_BINARY_DIR}/include/${name})
  foreach(header ${ARGN})
    get_filename_component(abs ${header} ABSOLUTE BASE_DIR ${CMAKE_CURRENT_SOURCE_DIR})
    file(RELATIVE_PATH rel ${PROJECT_SOURCE_DIR} ${abs})
    get_filename_component(rel_dir ${rel} DIRECTORY)
    file(MAKE_DIRECTORY ${stage}/${rel_dir})
    if(NOT EXISTS ${stage}/${rel})
      file(CREATE_LINK ${abs} ${stage}/${rel} SYMBOLIC)
    endif()
  endforeach()
  if(NOT EXISTS ${stage})
    file(MAKE_DIRECTORY ${stage})
  endif()
endfunction()

function(geoloc_owned_headers out)
  set(dirs)
  foreach(src ${ARGN})
    get_filename_component(abs ${src} ABSOLUTE BASE_DIR ${CMAKE_CURRENT_SOURCE_DIR})
    get_filename_component(dir ${abs} DIRECTORY)
    if(dir MATCHES "^${PROJECT_SOURCE_DIR}")  # generated sources own no headers
      list(APPEND dirs ${dir})
    endif()
  endforeach()
  list(REMOVE_DUPLICATES dirs)
  set(headers)
  foreach(dir ${dirs})
    file(GLOB found CONFIGURE_DEPENDS ${dir}/*.h)
    list(APPEND headers ${found})
  endforeach()
  set(${out} ${headers} PARENT_SCOPE)
endfunction()

function(geoloc_add_library)
  cmake_parse_arguments(ARG "INTERFACE" "NAME" "SRCS;HDRS;PUBLIC_LINK_LIBS;PRIVATE_LINK_LIBS" ${ARGN})
  set(stage ${PROJECT_BINARY_DIR}/include/${ARG_NAME})
  if(ARG_INTERFACE)
    add_library(geoloc_${ARG_NAME} INTERFACE)
    add_library(geoloc::${ARG_NAME} ALIAS geoloc_${ARG_NAME})
    geoloc_stage_headers(geoloc_${ARG_NAME} ${ARG_NAME} ${ARG_HDRS})
    target_include_directories(geoloc_${ARG_NAME} INTERFACE ${stage})
    target_link_libraries(geoloc_${ARG_NAME} INTERFACE ${ARG_PUBLIC_LINK_LIBS})
    return()
  endif()
  add_library(geoloc_${ARG_NAME} STATIC ${ARG_SRCS})
  add_library(geoloc::${ARG_NAME} ALIAS geoloc_${ARG_NAME})
  geoloc_owned_headers(owned ${ARG_SRCS})
  geoloc_stage_headers(geoloc_${ARG_NAME} ${ARG_NAME} ${owned} ${ARG_HDRS})
  target_include_directories(geoloc_${ARG_NAME} PUBLIC ${stage})
  target_link_libraries(geoloc_${ARG_NAME} PUBLIC ${ARG_PUBLIC_LINK_LIBS} PRIVATE ${ARG_PRIVATE_LINK_LIBS})
  target_compile_options(geoloc_${ARG_NAME} PRIVATE -Wall -Wextra -Wno-unused-parameter)
endfunction()

function(geoloc_add_executable)
  cmake_parse_arguments(ARG "" "NAME" "SRCS;LINK_LIBS" ${ARGN})
  add_executable(${ARG_NAME} ${ARG_SRCS})
  target_link_libraries(${ARG_NAME} PRIVATE ${ARG_LINK_LIBS})
  target_compile_options(${ARG_NAME} PRIVATE -Wall -Wextra -Wno-unused-parameter)
  set_target_properties(${ARG_NAME} PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR}/bin)
endfunction()

# Real data sets (../shared/data beside the source tree, one folder per set). Tests find them
# through tests/testing/data_dir.h, which ctest points here with GEOLOC_CONFIGURED_DATA_DIR; the
# environment variable GEOLOC_DATA_DIR overrides both at configure time and at run time.
if(DEFINED ENV{GEOLOC_DATA_DIR} AND NOT "$ENV{GEOLOC_DATA_DIR}" STREQUAL "")
  set(geoloc_default_data_dir "$ENV{GEOLOC_DATA_DIR}")
else()
  cmake_path(SET geoloc_default_data_dir NORMALIZE "${CMAKE_SOURCE_DIR}/../shared/data")
endif()
set(GEOLOC_DATA_DIR "${geoloc_default_data_dir}" CACHE PATH
  "Folder holding the real data sets (one subfolder per set) used by tests labelled realdata")

# gtest prints "[  SKIPPED ] N tests, listed below:" and the names after its summary, and a
# "[  FAILED  ]" block after that when anything failed. The bare "\[  SKIPPED \]" would turn a
# binary with one skipped and one failed (or crashed) test into Skipped (ctest lets the skip
# expression win over the exit code), so the expression only matches a skip list that runs to
# the end of the output: a failure block, a crash before the summary or any later "[" line keeps
# the test Failed. tests/layering/skip_regex_check.cmake (ctest -L unit) checks both ways.
set(GEOLOC_GTEST_SKIP_REGEX
  [=[\[  SKIPPED \] [0-9]+ tests?, listed below:[^[]*(\[  SKIPPED \][^[]*)*$]=])

# Test sources build faster than the code they test needs to run: 137 gtest translation units
# were 60 % of a fresh build's compile time (session 8: 1,332 of 2,239 CPU-seconds), and most of a
# gtest file's time is the optimiser on its TEST bodies (-ftime-report: 68 % "opt and generate",
# 22 % parsing). So test sources get GEOLOC_TEST_OPT_FLAGS (the libraries under test keep the build
# type's -O2), and with GCC the gtest / gmock / standard headers are precompiled once
# (geoloc_test_pch) and reused by every test target. Measured on 8 test files (CPU seconds, the
# machine shared): -O2 75.7, -O1 63.6, -O1 + this PCH 58.1.
set(GEOLOC_TEST_OPT_FLAGS "-O1" CACHE STRING
  "Optimisation flags of test sources (added after the build type's; the libraries keep theirs)")
option(GEOLOC_PCH "Precompile gtest, gmock and standard headers once for all test targets (GCC)" ON)

function(geoloc_test_pch target)
  if(NOT GEOLOC_PCH OR NOT CMAKE_CXX_COMPILER_ID STREQUAL "GNU")
    return()  # clang refuses a PCH built with other flags; the fuzz tree builds without it
  endif()
  if(NOT TARGET geoloc_test_pch)
    set(src ${PROJECT_BINARY_DIR}/geoloc_test_pch.cc)
    if(NOT EXISTS ${src})
      file(WRITE ${src} "// Owner of the precompiled header every test target reuses.\n")
    endif()
    add_library(geoloc_test_pch OBJECT ${src})
    # -pthread on the PCH and every test target alike: GCC refuses a PCH when _REENTRANT
    # differs, and many tests get -pthread from their libraries (OpenCV, gRPC) anyway.
    target_link_libraries(geoloc_test_pch PRIVATE GTest::gmock GTest::gtest)
    target_compile_options(geoloc_test_pch PRIVATE ${GEOLOC_TEST_OPT_FLAGS} -pthread)
    target_precompile_headers(geoloc_test_pch PRIVATE
      <gmock/gmock.h> <gtest/gtest.h>
      <algorithm> <array> <chrono> <cmath> <cstdint> <cstdio> <cstdlib> <cstring> <filesystem>
      <fstream> <functional> <map> <memory> <mutex> <optional> <set> <sstream> <string>
      <string_view> <thread> <tuple> <unordered_map> <utility> <vector>
      <absl/status/status.h> <absl/status/statusor.h> <absl/strings/str_cat.h>
      <absl/strings/str_format.h>)
  endif()
  target_precompile_headers(${target} REUSE_FROM geoloc_test_pch)
endfunction()

function(geoloc_add_test)
  if(NOT GEOLOC_BUILD_TESTS)
    return()
  endif()
  cmake_parse_arguments(ARG "" "NAME" "SRCS;LINK_LIBS;LABELS;ENVIRONMENT" ${ARGN})
  string(REPLACE "/" "_" target "test_${ARG_NAME}")
  add_executable(${target} ${ARG_SRCS})
  target_link_libraries(${target} PRIVATE ${ARG_LINK_LIBS} GTest::gmock GTest::gtest_main
    Threads::Threads)
  target_compile_options(${target} PRIVATE ${GEOLOC_TEST_OPT_FLAGS} -pthread)
  geoloc_test_pch(${target})
  set_target_properties(${target} PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR}/tests)
  add_test(NAME ${ARG_NAME} COMMAND ${target})
  set(labels ${ARG_LABELS})
  if(NOT labels)
    set(labels unit)
  endif()
  set_tests_properties(${ARG_NAME} PROPERTIES LABELS "${labels}" TIMEOUT 600
    SKIP_REGULAR_EXPRESSION "${GEOLOC_GTEST_SKIP_REGEX}"
    ENVIRONMENT "GEOLOC_BIN_DIR=${PROJECT_BINARY_DIR}/bin;GEOLOC_SOURCE_DIR=${PROJECT_SOURCE_DIR};\
GEOLOC_CONFIGURED_DATA_DIR=${GEOLOC_DATA_DIR};${ARG_ENVIRONMENT}")
endfunction()

