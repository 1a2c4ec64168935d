geoloc_add_library(NAME util
  SRCS thread_pool.cc cli.cc version.cc csv.cc
  PUBLIC_LINK_LIBS absl::status absl::statusor absl::strings Threads::Threads)
geoloc_add_test(NAME util/thread_pool SRCS thread_pool_test.cc LINK_LIBS geoloc::util)
geoloc_add_test(NAME util/csv SRCS csv_test.cc LINK_LIBS geoloc::util)

# Process-wide logging (glog; plain or JSON lines). Its own library so that linking the util
# helpers does not pull glog into thin programs.
if(NOT TARGET glog::glog)
  find_package(glog 0.6 CONFIG REQUIRED)
endif()
geoloc_add_library(NAME logging
  SRCS logging.cc
  PUBLIC_LINK_LIBS glog::glog absl::status
  PRIVATE_LINK_LIBS absl::strings absl::str_format)
geoloc_add_test(NAME util/logging SRCS logging_test.cc
  LINK_LIBS geoloc::logging)  # nlohmann/json.hpp is in /usr/include (header-only)
# Only version.cc sees the version, so a version bump rebuilds one file.
set_source_files_properties(version.cc PROPERTIES
  COMPILE_DEFINITIONS GEOLOC_VERSION="${PROJECT_VERSION}")
geoloc_add_test(NAME util/cli SRCS cli_test.cc LINK_LIBS geoloc::util)
