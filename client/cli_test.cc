// geoloc-client command line: the real binary for usage errors (exit 2) and an unreachable
// server (exit 1, "cannot connect to ..."), and info / localize in-process against the fake.
#include "client/cli.h"

#include <sys/wait.h>

#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>

#include "client/fake_server_test_util.h"
#include "gmock/gmock.h"
#include "gtest/gtest.h"

namespace geoloc {
namespace {

using ::testing::HasSubstr;

struct RunResult {
  int exit_code = -1;
  std::string output;  // stdout + stderr
};

RunResult RunBinary(const std::string& args) {
  const char* bin_dir = std::getenv("GEOLOC_BIN_DIR");
  const std::string bin = std::string(bin_dir ? bin_dir : ".") + "/geoloc-client";
  RunResult r;
  FILE* pipe = popen((bin + " " + args + " 2>&1").c_str(), "r");
  if (pipe == nullptr) return r;
  char buf[512];
  while (size_t n = fread(buf, 1, sizeof(buf), pipe)) r.output.append(buf, n);
  const int status = pclose(pipe);
  r.exit_code = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  return r;
}

std::string MakeFlight() {
  namespace fs = std::filesystem;
  const fs::path root = fs::path(::testing::TempDir()) / "cli_flight";
  fs::remove_all(root);
  fs::create_directories(root / "frames");
  std::ofstream(root / "camera.yaml") << "width: 64\nheight: 48\nfx: 50\nfy: 50\ncx: 32\ncy: 24\n";
  std::ofstream(root / "vo.csv") << "1 0 0 0 0 0 0 1\n";
  std::ofstream(root / "frames" / "a.jpg") << "x";
  return root.string();
}

TEST(CliBinaryTest, UsageErrorsExitTwo) {
  RunResult r = RunBinary("");
  EXPECT_EQ(r.exit_code, 2) << r.output;
  EXPECT_THAT(r.output, HasSubstr("missing command"));
  EXPECT_THAT(r.output, HasSubstr("usage:"));
  r = RunBinary("teleport");
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_THAT(r.output, HasSubstr("unknown command 'teleport'"));
  r = RunBinary("fly /tmp");
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_THAT(r.output, HasSubstr("missing --server ADDR"));
  r = RunBinary("fly --server 127.0.0.1:1");
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_THAT(r.output, HasSubstr("exactly one positional argument"));
  r = RunBinary("fly /tmp --server 127.0.0.1:1 --rate fast");
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_THAT(r.output, HasSubstr("--rate must be a number >= 0"));
  r = RunBinary("fly /tmp --server 127.0.0.1:1 --speed 3");
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_THAT(r.output, HasSubstr("unknown flag --speed"));
  r = RunBinary("localize img.jpg --server 127.0.0.1:1");
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_THAT(r.output, HasSubstr("missing --camera"));
  r = RunBinary("info --server");
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_THAT(r.output, HasSubstr("--server needs a value"));
  EXPECT_EQ(RunBinary("--help").exit_code, 0);
}

TEST(CliBinaryTest, UnreachableServerExitsOne) {
  const std::string dir = MakeFlight();
  RunResult r = RunBinary("fly " + dir + " --server 127.0.0.1:1 --timeout-s 0.5");
  EXPECT_EQ(r.exit_code, 1) << r.output;
  EXPECT_THAT(r.output, HasSubstr("cannot connect to 127.0.0.1:1: "));
  r = RunBinary("info --server=127.0.0.1:1 --timeout-s=0.3");
  EXPECT_EQ(r.exit_code, 1) << r.output;
  EXPECT_THAT(r.output, HasSubstr("cannot connect to 127.0.0.1:1: "));
  std::filesystem::remove_all(dir);
}

TEST(CliBinaryTest, BadFlightDirectoryExitsOne) {
  const RunResult r = RunBinary("fly /nonexistent/flight --server 127.0.0.1:1");
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_THAT(r.output, HasSubstr("cannot read flight directory /nonexistent/flight"));
}

TEST(CliArgsTest, ParsesFlagsBothWays) {
  absl::StatusOr<CliArgs> a =
      ParseCliArgs({"fly", "dir", "--server", "h:1", "--rate=2.5"}, {"server", "rate"});
  ASSERT_TRUE(a.ok()) << a.status();
  EXPECT_EQ(a->positional, (std::vector<std::string>{"fly", "dir"}));
  EXPECT_EQ(a->flags.at("server"), "h:1");
  EXPECT_EQ(a->flags.at("rate"), "2.5");
  EXPECT_FALSE(ParseCliArgs({"--server", "a", "--server", "b"}, {"server"}).ok());
  EXPECT_FALSE(ParseCliArgs({"--out"}, {"out"}).ok());
}

TEST(CliInProcessTest, InfoAndLocalizeAgainstFake) {
  testing::FakeServer server;
  ASSERT_TRUE(server.ok());
  std::ostringstream out, err;
  EXPECT_EQ(RunClientCli({"info", "--server", server.address()}, out, err), 0) << err.str();
  EXPECT_THAT(out.str(), HasSubstr("map fake-map"));
  EXPECT_THAT(out.str(), HasSubstr("12 ortho tiles"));

  const std::string dir = MakeFlight();
  out.str("");
  EXPECT_EQ(RunClientCli({"localize", dir + "/frames/a.jpg", "--camera", dir + "/camera.yaml",
                          "--server", server.address(), "--prior", "47.1,8.2,500,30"},
                         out, err),
            0)
      << err.str();
  EXPECT_THAT(out.str(), HasSubstr("status LOCALIZED lat 47.000000000"));
  EXPECT_THAT(out.str(), HasSubstr("reference 42"));
  EXPECT_EQ(RunClientCli({"localize", dir + "/frames/a.jpg", "--camera", dir + "/camera.yaml",
                          "--server", server.address(), "--prior", "47.1,8.2"},
                         out, err),
            2);
  std::filesystem::remove_all(dir);
}

}  // namespace
}  // namespace geoloc
