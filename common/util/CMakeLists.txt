geoloc_add_library(NAME util
  SRCS thread_pool.cc
  PUBLIC_LINK_LIBS absl::status absl::statusor absl::strings Threads::Threads)
geoloc_add_test(NAME util/thread_pool SRCS thread_pool_test.cc LINK_LIBS geoloc::util)
