// Same seed, same bytes: a tiny world (with street view) and a 3-frame rendered flight written
// twice must be byte-identical file by file; a different flight seed must change the output.
#include <filesystem>
#include <fstream>
#include <map>
#include <sstream>

#include <gtest/gtest.h>

#include "tests/sim/flight.h"
#include "tests/sim/world_writer.h"

namespace geoloc::sim {
namespace {
namespace fs = std::filesystem;

std::map<std::string, std::string> ReadTree(const fs::path& root) {
  std::map<std::string, std::string> files;
  for (const auto& e : fs::recursive_directory_iterator(root)) {
    if (!e.is_regular_file()) continue;
    std::ifstream f(e.path(), std::ios::binary);
    std::stringstream ss;
    ss << f.rdbuf();
    files[fs::relative(e.path(), root).string()] = ss.str();
  }
  return files;
}

void Generate(const fs::path& root, uint64_t flight_seed) {
  WorldOptions wo;
  wo.size_m = 150;
  wo.gsd_m = 0.5;
  wo.streetview_spacing_m = 70;
  const World world = GenerateWorld(wo).value();
  WorldWriteOptions write;
  write.streetview_width = 160;
  write.streetview_height = 120;
  ASSERT_TRUE(WriteWorld(world, (root / "world").string(), write).ok());
  // The flight regenerates the world from world.json, as geoloc-sim flight does.
  const World again = GenerateWorld(ReadWorldOptions((root / "world").string()).value()).value();
  FlightOptions fo;
  fo.profile = "street";
  fo.world_dir = "world";
  fo.out_dir = (root / "flight").string();
  fo.seed = flight_seed;
  fo.max_frames = 3;
  fo.width = 160;
  fo.height = 120;
  ApplyProfileDefaults(&fo);
  ASSERT_TRUE(RunFlight(again, fo).ok());
}

TEST(DeterminismTest, SameSeedSameBytes) {
  const fs::path base = fs::path(::testing::TempDir()) / "geoloc_sim_determinism";
  fs::remove_all(base);
  Generate(base / "a", 1);
  Generate(base / "b", 1);
  const auto a = ReadTree(base / "a"), b = ReadTree(base / "b");
  ASSERT_EQ(a.size(), b.size());
  EXPECT_GT(a.size(), 15u);
  for (const auto& [name, bytes] : a) {
    ASSERT_TRUE(b.count(name)) << name;
    EXPECT_TRUE(bytes == b.at(name)) << name << " differs";
  }
  EXPECT_TRUE(a.count("flight/frames/000003.jpg"));
  EXPECT_TRUE(a.count("world/streetview.csv"));
  Generate(base / "c", 2);
  const auto c = ReadTree(base / "c");
  EXPECT_NE(a.at("flight/vo.csv"), c.at("flight/vo.csv"));
  EXPECT_EQ(a.at("world/world.json"), c.at("world/world.json"));
  fs::remove_all(base);
}

// Street views render in parallel over views: 1 thread and 3 threads must write the same bytes
// (images and streetview.csv).
TEST(DeterminismTest, StreetViewsIndependentOfThreadCount) {
  const fs::path base = fs::path(::testing::TempDir()) / "geoloc_sim_sv_threads";
  fs::remove_all(base);
  WorldOptions wo;
  wo.size_m = 150;
  wo.gsd_m = 0.5;
  wo.streetview_spacing_m = 45;
  const World world = GenerateWorld(wo).value();
  for (int threads : {1, 3}) {
    WorldWriteOptions write;
    write.streetview_width = 160;
    write.streetview_height = 120;
    write.threads = threads;
    write.progress = false;
    ASSERT_TRUE(WriteWorld(world, (base / std::to_string(threads)).string(), write).ok());
  }
  const auto one = ReadTree(base / "1"), three = ReadTree(base / "3");
  ASSERT_EQ(one.size(), three.size());
  int views = 0;
  for (const auto& [name, bytes] : one) {
    views += name.rfind("streetview/", 0) == 0;
    ASSERT_TRUE(three.count(name)) << name;
    EXPECT_TRUE(bytes == three.at(name)) << name << " differs between 1 and 3 threads";
  }
  EXPECT_GE(views, 4);
  fs::remove_all(base);
}

}  // namespace
}  // namespace geoloc::sim
