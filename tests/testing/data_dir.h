// Where the tests and tools find the real data sets (../shared/data next to the source tree,
// each set a folder with a README.txt). A test that needs one asks RealDataDir and skips
// (GTEST_SKIP, reported by ctest as Skipped, never as Passed) when the set is absent, so a clone
// without the data still runs everything else; a set that is present but incomplete fails.
#ifndef GEOLOC_TESTS_TESTING_DATA_DIR_H_
#define GEOLOC_TESTS_TESTING_DATA_DIR_H_

#include <filesystem>
#include <optional>
#include <string>

namespace geoloc::testing {

// The root of the real data sets, first found of:
//   1. $GEOLOC_DATA_DIR (set it to point one run elsewhere, e.g. at an empty folder);
//   2. $GEOLOC_CONFIGURED_DATA_DIR, which ctest sets from the CMake cache variable
//      GEOLOC_DATA_DIR (default ${CMAKE_SOURCE_DIR}/../shared/data; see GeolocHelpers.cmake);
//   3. the cache variable's value when this file was compiled (binaries run by hand).
std::filesystem::path RealDataRoot();

// RealDataRoot() / set when that is a directory, otherwise nullopt. `set` is a folder name such
// as "homography_gt_pairs" or a relative path below the root ("trajectories_vo_slam/kitti").
std::optional<std::filesystem::path> RealDataDir(const std::string& set);

// "real data set 'SET' not found under ROOT (set GEOLOC_DATA_DIR ...)": the skip message.
std::string RealDataMissing(const std::string& set);

}  // namespace geoloc::testing

#endif  // GEOLOC_TESTS_TESTING_DATA_DIR_H_
