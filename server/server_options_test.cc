// Flag and YAML parsing of ServerOptions.
#include "server/server_options.h"

#include <gtest/gtest.h>

#include <cstdio>
#include <fstream>

namespace geoloc {
namespace {

TEST(ParseServerArgs, FlagsAndDefaults) {
  bool help = false;
  auto o = ParseServerArgs({"--map", "m.sqlite", "--listen", "127.0.0.1:0", "--threads", "3",
                            "--max-message-mib", "4", "--store-images"},
                           &help);
  ASSERT_TRUE(o.ok()) << o.status();
  EXPECT_FALSE(help);
  EXPECT_EQ(o->map_path, "m.sqlite");
  EXPECT_EQ(o->listen, "127.0.0.1:0");
  EXPECT_EQ(o->worker_threads, 3);
  EXPECT_EQ(o->max_message_bytes, 4u << 20);
  EXPECT_TRUE(o->store_images);
  EXPECT_FALSE(o->enable_reflection);
  EXPECT_EQ(o->max_inflight_keyframes, 8);
}

TEST(ParseServerArgs, RejectsBadInput) {
  bool help = false;
  EXPECT_FALSE(ParseServerArgs({"--listen", "127.0.0.1:1"}, &help).ok());           // no map
  EXPECT_FALSE(ParseServerArgs({"--map", "m", "--threads", "x"}, &help).ok());
  EXPECT_FALSE(ParseServerArgs({"--map", "m", "--threads", "0"}, &help).ok());
  EXPECT_FALSE(ParseServerArgs({"--map", "m", "--bogus"}, &help).ok());
  EXPECT_FALSE(ParseServerArgs({"--map", "m", "--listen"}, &help).ok());
  EXPECT_FALSE(ParseServerArgs({"--map", "m", "--listen", "nocolon"}, &help).ok());
  auto h = ParseServerArgs({"--help"}, &help);
  EXPECT_TRUE(help);
}

TEST(ParseServerArgs, YamlThenFlagsOverride) {
  const std::string path = testing::TempDir() + "/server.yaml";
  {
    std::ofstream out(path);
    out << "map: from_yaml.sqlite\nworker_threads: 5\nmax_message_mib: 2\nreflection: true\n";
  }
  bool help = false;
  auto o = ParseServerArgs({"--config", path, "--threads", "7"}, &help);
  ASSERT_TRUE(o.ok()) << o.status();
  EXPECT_EQ(o->map_path, "from_yaml.sqlite");
  EXPECT_EQ(o->worker_threads, 7);
  EXPECT_EQ(o->max_message_bytes, 2u << 20);
  EXPECT_TRUE(o->enable_reflection);
  {
    std::ofstream out(path);
    out << "map: x\nnot_a_key: 1\n";
  }
  auto bad = ParseServerArgs({"--config", path}, &help);
  ASSERT_FALSE(bad.ok());
  EXPECT_NE(bad.status().message().find("not_a_key"), std::string::npos);
  EXPECT_FALSE(ParseServerArgs({"--config", path + ".missing"}, &help).ok());
}

}  // namespace
}  // namespace geoloc
