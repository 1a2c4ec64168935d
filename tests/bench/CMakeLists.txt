# Google Benchmark executables (one block per benchmark).
if(GEOLOC_BUILD_BENCHMARKS)
  geoloc_add_executable(NAME geoloc-bench-fusion
    SRCS fusion_benchmark.cc
    LINK_LIBS geoloc::fusion geoloc::fusion_testing benchmark::benchmark)
endif()
