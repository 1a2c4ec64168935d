# Integration tests, simulator, evaluation, benchmarks.
foreach(dir sim eval integration bench)
  if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/${dir}/CMakeLists.txt)
    add_subdirectory(${dir})
  endif()
endforeach()
