// ServerOptions: flags and YAML through the one option registry, exit codes of the command line,
// every option round-tripping through its text, and deploy/server.example.yaml holding every
// key with its default.
#include "server/server_options.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <yaml-cpp/yaml.h>

#include <cstdlib>
#include <fstream>
#include <set>
#include <sstream>

#include "absl/strings/str_split.h"

namespace geoloc {
namespace {

using ::testing::HasSubstr;
using ::testing::StartsWith;

struct Parsed {
  std::optional<int> code;
  ServerOptions options;
  std::string out, err;
};

Parsed Parse(const std::vector<std::string>& args) {
  Parsed p;
  std::ostringstream out, err;
  p.code = ParseServerCommandLine(args, &p.options, out, err);
  p.out = out.str();
  p.err = err.str();
  return p;
}

std::string WriteTemp(const std::string& name, const std::string& text) {
  const std::string path = testing::TempDir() + "/" + name;
  std::ofstream(path) << text;
  return path;
}

TEST(ServerCommandLine, FlagsAndDefaults) {
  const Parsed p = Parse({"--map", "m.sqlite", "--listen=127.0.0.1:0", "--threads", "3",
                          "--max-message-mib", "4", "--store-images"});
  ASSERT_FALSE(p.code.has_value()) << p.err;
  EXPECT_EQ(p.options.map_path, "m.sqlite");
  EXPECT_EQ(p.options.listen, "127.0.0.1:0");
  EXPECT_EQ(p.options.worker_threads, 3);
  EXPECT_EQ(p.options.max_message_bytes, 4u << 20);
  EXPECT_TRUE(p.options.store_images);
  EXPECT_FALSE(p.options.enable_reflection);
  EXPECT_EQ(p.options.max_inflight_keyframes, 8);
  EXPECT_EQ(p.options.log.level, "info");
  EXPECT_TRUE(p.options.enable_ortho);
}

TEST(ServerCommandLine, EngineAndLoggingFlags) {
  const Parsed p = Parse({"--map", "m", "--ortho-min-inliers", "21", "--ortho-max-log-nfa", "-6.5",
                          "--ortho-features-detector", "orb", "--ortho-usac-method", "prosac",
                          "--ortho-scale-search-agl-m", "25,50", "--fusion-method", "paper",
                          "--fusion-sliding-window-keyframes", "30", "--fusion-paper-r-in", "0.05",
                          "--log-level", "debug", "--log-json", "--no-ortho",
                          "--worker-threads", "4"});
  ASSERT_FALSE(p.code.has_value()) << p.err;
  const ServerOptions& o = p.options;
  EXPECT_EQ(o.ortho.min_inliers, 21);
  EXPECT_EQ(o.ortho.max_log_nfa, -6.5);
  EXPECT_EQ(o.ortho.features.detector, FeatureDetector::kOrb);
  EXPECT_EQ(o.ortho.usac_method, cv::USAC_PROSAC);
  EXPECT_EQ(o.ortho.scale_search_agl_m, (std::vector<double>{25, 50}));
  EXPECT_EQ(o.fusion.method, FusionMethod::kPaperScale);
  EXPECT_EQ(o.fusion.sliding_window_keyframes, 30);
  EXPECT_EQ(o.fusion.paper.r_in, 0.05);
  EXPECT_EQ(o.log.level, "debug");
  EXPECT_TRUE(o.log.json);
  EXPECT_FALSE(o.enable_ortho);
  EXPECT_EQ(o.worker_threads, 4);
  EXPECT_FALSE(Parse({"--map", "m", "--log-json=false"}).options.log.json);
}

TEST(ServerCommandLine, ExitCodes) {
  struct Case {
    std::vector<std::string> args;
    std::string expect;
  };
  for (const Case& c : std::vector<Case>{
           {{"--listen", "127.0.0.1:1"}, "--map is required"},
           {{"--map", "m", "--threads", "x"}, "--threads: worker_threads: 'x' is not an integer"},
           {{"--map", "m", "--threads", "0"}, "worker_threads must be in [1, 256]"},
           {{"--map", "m", "--bogus"}, "--bogus"},
           {{"--map", "m", "--listen"}, "--listen"},
           {{"--map", "m", "--listen", "nocolon"}, "not host:port"},
           {{"--map", "m", "--log-level", "loud"}, "log.level 'loud'"},
           {{"--map", "m", "--fusion-method", "magic"}, "pose_graph, paper"},
           {{"--map", "m", "--ortho-min-inliers", "-1"}, "ortho: "},
           {{"--map", "m", "--fusion-sliding-window-keyframes", "1"}, "fusion: "}}) {
    const Parsed p = Parse(c.args);
    ASSERT_TRUE(p.code.has_value()) << c.expect;
    EXPECT_EQ(*p.code, 2) << c.expect;
    EXPECT_THAT(p.err, StartsWith("geoloc-server: ")) << c.expect;
    EXPECT_THAT(p.err, HasSubstr(c.expect));
  }
  const Parsed help = Parse({"--help"});
  ASSERT_TRUE(help.code.has_value());
  EXPECT_EQ(*help.code, 0);
  EXPECT_THAT(help.out, HasSubstr("Usage: geoloc-server"));
  EXPECT_THAT(help.out, HasSubstr("--ortho-min-inliers"));
  EXPECT_THAT(help.out, HasSubstr("--log-level"));
  const Parsed version = Parse({"--version"});
  ASSERT_TRUE(version.code.has_value());
  EXPECT_EQ(*version.code, 0);
  EXPECT_THAT(version.out, StartsWith("geoloc-server "));
  const Parsed missing = Parse({"--map", "m", "--config", testing::TempDir() + "/none.yaml"});
  ASSERT_TRUE(missing.code.has_value());
  EXPECT_EQ(*missing.code, 1);
  EXPECT_THAT(missing.err, StartsWith("geoloc-server: config "));
  EXPECT_THAT(missing.err, HasSubstr("cannot open"));
}

TEST(ServerCommandLine, YamlSectionsThenFlagsOverride) {
  const std::string path = WriteTemp(
      "server.yaml",
      "map: from_yaml.sqlite\nworker_threads: 5\nmax_message_mib: 2\nreflection: true\n"
      "log:\n  level: warning\n  json: true\n"
      "fusion:\n  method: paper\n  paper:\n    r_out: 0.03\n"
      "ortho:\n  enabled: false\n  min_inliers: 30\n  scale_search_agl_m: [40, 80]\n"
      "  features:\n    max_features: 1500\n");
  const Parsed p = Parse({"--config", path, "--threads", "7", "--ortho-min-inliers=31"});
  ASSERT_FALSE(p.code.has_value()) << p.err;
  const ServerOptions& o = p.options;
  EXPECT_EQ(o.map_path, "from_yaml.sqlite");
  EXPECT_EQ(o.worker_threads, 7);
  EXPECT_EQ(o.max_message_bytes, 2u << 20);
  EXPECT_TRUE(o.enable_reflection);
  EXPECT_EQ(o.log.level, "warning");
  EXPECT_TRUE(o.log.json);
  EXPECT_EQ(o.fusion.method, FusionMethod::kPaperScale);
  EXPECT_EQ(o.fusion.paper.r_out, 0.03);
  EXPECT_FALSE(o.enable_ortho);
  EXPECT_EQ(o.ortho.min_inliers, 31);
  EXPECT_EQ(o.ortho.scale_search_agl_m, (std::vector<double>{40, 80}));
  EXPECT_EQ(o.ortho.features.max_features, 1500);

  for (const auto& [text, expect] : std::vector<std::pair<std::string, std::string>>{
           {"map: x\nnot_a_key: 1\n", "unknown key 'not_a_key'"},
           {"map: x\northo:\n  min_inlier: 3\n", "unknown key 'ortho.min_inlier'"},
           {"map: x\nworker_threads: many\n", "worker_threads: 'many' is not an integer"},
           {"map: [unclosed\n", "config "}}) {
    const Parsed bad = Parse({"--config", WriteTemp("bad.yaml", text)});
    ASSERT_TRUE(bad.code.has_value()) << expect;
    EXPECT_EQ(*bad.code, 1) << expect;
    EXPECT_THAT(bad.err, HasSubstr(expect));
  }
}

TEST(ServerOptionRegistry, EveryOptionRoundTripsAndFlagsAreUnique) {
  const ServerOptions defaults;
  std::set<std::string> keys, flags;
  ASSERT_GT(ServerOptionList().size(), 100u);
  for (const ServerOption& o : ServerOptionList()) {
    EXPECT_TRUE(keys.insert(o.key).second) << "duplicate key " << o.key;
    for (const std::string& flag : std::vector<std::string>(absl::StrSplit(o.flags, ','))) {
      EXPECT_TRUE(flags.insert(flag).second) << "duplicate flag " << flag;
    }
    // get() is YAML text; read it back as the YAML loader does (scalar, or list joined).
    const YAML::Node node = YAML::Load(o.get(defaults));
    std::string text;
    if (node.IsSequence()) {
      for (const auto& element : node) {
        text += (text.empty() ? "" : ",") + element.as<std::string>();
      }
    } else {
      text = node.IsNull() ? "" : node.as<std::string>();
    }
    ServerOptions copy;
    ASSERT_TRUE(o.set(text, &copy).ok()) << o.key << " = " << o.get(defaults);
    EXPECT_EQ(o.get(copy), o.get(defaults)) << o.key;
    EXPECT_FALSE(o.help.empty()) << o.key;
  }
  // The banner lists every key.
  const std::string banner = defaults.ToString();
  for (const std::string& key : keys) EXPECT_THAT(banner, HasSubstr("  " + key + ": "));
}

void FlattenKeys(const YAML::Node& node, const std::string& prefix, std::set<std::string>* out) {
  for (const auto& item : node) {
    const std::string key = prefix + item.first.as<std::string>();
    if (item.second.IsMap()) {
      FlattenKeys(item.second, key + ".", out);
    } else {
      out->insert(key);
    }
  }
}

TEST(ServerOptionRegistry, ExampleConfigShowsEveryKeyWithItsDefault) {
  const char* source = std::getenv("GEOLOC_SOURCE_DIR");
  ASSERT_NE(source, nullptr) << "GEOLOC_SOURCE_DIR is set by geoloc_add_test";
  const std::string path = std::string(source) + "/deploy/server.example.yaml";
  std::set<std::string> in_file, registered;
  FlattenKeys(YAML::LoadFile(path), "", &in_file);
  for (const ServerOption& o : ServerOptionList()) registered.insert(o.key);
  EXPECT_EQ(in_file, registered) << "regenerate: geoloc-server --dump-config --map "
                                    "/var/lib/geoloc/map.sqlite";
  ServerOptions loaded;
  ASSERT_TRUE(LoadServerOptionsYaml(path, &loaded).ok());
  const ServerOptions defaults;
  EXPECT_EQ(loaded.map_path, "/var/lib/geoloc/map.sqlite");
  for (const ServerOption& o : ServerOptionList()) {
    if (o.key == "map") continue;
    EXPECT_EQ(o.get(loaded), o.get(defaults)) << o.key << " in " << path;
  }
  // And the dump a user would make is loadable and equal to what it dumped.
  const std::string dumped = WriteTemp("dumped.yaml", ServerOptionsYaml(defaults));
  ServerOptions reloaded;
  ASSERT_TRUE(LoadServerOptionsYaml(dumped, &reloaded).ok());
  EXPECT_EQ(reloaded.ToString(), defaults.ToString());
}

}  // namespace
}  // namespace geoloc
