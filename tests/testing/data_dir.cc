#include "tests/testing/data_dir.h"

#include <cstdlib>
#include <system_error>

#ifndef GEOLOC_DEFAULT_DATA_DIR
#error "GEOLOC_DEFAULT_DATA_DIR must be defined by the build (tests/testing/CMakeLists.txt)"
#endif

namespace geoloc::testing {
namespace {

std::optional<std::string> NonEmptyEnv(const char* name) {
  const char* value = std::getenv(name);
  if (value == nullptr || value[0] == '\0') return std::nullopt;
  return std::string(value);
}

}  // namespace

std::filesystem::path RealDataRoot() {
  if (auto dir = NonEmptyEnv("GEOLOC_DATA_DIR")) return *dir;
  if (auto dir = NonEmptyEnv("GEOLOC_CONFIGURED_DATA_DIR")) return *dir;
  return GEOLOC_DEFAULT_DATA_DIR;
}

std::optional<std::filesystem::path> RealDataDir(const std::string& set) {
  const std::filesystem::path dir = RealDataRoot() / set;
  std::error_code error;  // an unreadable path counts as absent, never as a throw
  if (!std::filesystem::is_directory(dir, error)) return std::nullopt;
  return dir;
}

std::string RealDataMissing(const std::string& set) {
  return "real data set '" + set + "' not found under " + RealDataRoot().string() +
         " (set GEOLOC_DATA_DIR, environment or CMake cache, to the folder holding the sets)";
}

}  // namespace geoloc::testing
