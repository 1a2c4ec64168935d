# Checks GEOLOC_GTEST_SKIP_REGEX (cmake/GeolocHelpers.cmake) on gtest 1.12 summaries: ctest
# applies a test's SKIP_REGULAR_EXPRESSION with the same regex engine as string(REGEX), and a
# match wins over the exit code, so the expression must match a run whose only non-passes are
# skips, and nothing else. Run: cmake -DREGEX=<expression> -P skip_regex_check.cmake
if(NOT DEFINED REGEX OR REGEX STREQUAL "")
  message(FATAL_ERROR "pass the expression under test with -DREGEX=...")
endif()

set(head "Running main() from ./googletest/src/gtest_main.cc\n[==========] Running 2 tests from 1 test suite.\n[----------] 2 tests from RealData\n[ RUN      ] RealData.Set\n/src/a_test.cc:12: Skipped\nreal data set 'x' not found under /tmp/empty (set GEOLOC_DATA_DIR, environment or CMake cache, to the folder holding the sets)\n\n[  SKIPPED ] RealData.Set (0 ms)\n")
set(ok_tail "[ RUN      ] RealData.Synthetic\n[       OK ] RealData.Synthetic (3 ms)\n[----------] 2 tests from RealData (3 ms total)\n\n[==========] 2 tests from 1 test suite ran. (3 ms total)\n[  PASSED  ] 1 test.\n")
set(fail_tail "[ RUN      ] RealData.Synthetic\n/src/a_test.cc:30: Failure\nExpected: (rmse) < (1.1), actual: 2.3 vs 1.1\n[  FAILED  ] RealData.Synthetic (3 ms)\n[----------] 2 tests from RealData (3 ms total)\n\n[==========] 2 tests from 1 test suite ran. (3 ms total)\n[  PASSED  ] 0 tests.\n")
set(skip_list "[  SKIPPED ] 1 test, listed below:\n[  SKIPPED ] RealData.Set\n")

set(cases
  "skip only|${head}${ok_tail}${skip_list}|1"
  "two skips|${head}${ok_tail}[  SKIPPED ] 2 tests, listed below:\n[  SKIPPED ] RealData.Set\n[  SKIPPED ] RealData.Other\n\n  YOU HAVE 1 DISABLED TEST\n\n|1"
  "skip and failure|${head}${fail_tail}${skip_list}[  FAILED  ] 1 test, listed below:\n[  FAILED  ] RealData.Synthetic\n\n 1 FAILED TEST\n|0"
  "crash after a skip|${head}[ RUN      ] RealData.Synthetic\n|0"
  "all passed|[==========] 1 test from 1 test suite ran. (3 ms total)\n[  PASSED  ] 1 test.\n|0"
)
set(failures 0)
foreach(case IN LISTS cases)
  string(REPLACE "|" ";" parts "${case}")
  list(GET parts 0 name)
  list(GET parts 1 output)
  list(GET parts 2 want)
  string(REPLACE "\\n" "\n" output "${output}")
  string(REGEX MATCH "${REGEX}" match "${output}")
  if(match STREQUAL "")
    set(got 0)
  else()
    set(got 1)
  endif()
  if(NOT got EQUAL want)
    message("skip regex: case '${name}': matched=${got}, want ${want}")
    math(EXPR failures "${failures} + 1")
  else()
    message("skip regex: case '${name}': matched=${got} as expected")
  endif()
endforeach()
if(failures GREATER 0)
  message(FATAL_ERROR "${failures} case(s) of the gtest skip expression are wrong")
endif()
