# Layering check (ARCHITECTURE.md): every #include "..." points down the layer table kept in
# check_includes.py; the self test checks the checker on a generated tree. Also the check of
# geoloc_add_test's skip expression (a failing binary with a skipped test must stay Failed).
if(NOT GEOLOC_BUILD_TESTS)
  return()
endif()
find_package(Python3 COMPONENTS Interpreter REQUIRED)
add_test(NAME layering/includes
  COMMAND Python3::Interpreter ${CMAKE_CURRENT_SOURCE_DIR}/check_includes.py ${PROJECT_SOURCE_DIR})
add_test(NAME layering/self_test
  COMMAND Python3::Interpreter ${CMAKE_CURRENT_SOURCE_DIR}/check_includes.py --self-test)
add_test(NAME layering/skip_regex
  COMMAND ${CMAKE_COMMAND} "-DREGEX=${GEOLOC_GTEST_SKIP_REGEX}"
    -P ${CMAKE_CURRENT_SOURCE_DIR}/skip_regex_check.cmake)
set_tests_properties(layering/includes layering/self_test layering/skip_regex
  PROPERTIES LABELS unit TIMEOUT 60)
