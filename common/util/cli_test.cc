// The shared CLI glue: help and --version on stdout with exit 0 (subcommands included), parse
// errors as usage errors (exit 2) prefixed with the program name, Fail as exit 1.
#include "common/util/cli.h"

#include <sstream>

#include "common/util/version.h"
#include "gmock/gmock.h"
#include "gtest/gtest.h"

namespace geoloc::cli {
namespace {

using ::testing::HasSubstr;
using ::testing::StartsWith;

struct Outcome {
  std::optional<int> code;
  std::string out, err;
};

// A program "tool" with a subcommand "run" taking a required positional and an int flag.
Outcome ParseTool(const std::vector<std::string>& args, int* count = nullptr) {
  CLI::App app{"A test tool.", "tool"};
  app.require_subcommand(1);
  CLI::App* run = app.add_subcommand("run", "Runs it.");
  std::string input;
  int n = 0;
  run->add_option("INPUT", input, "Input file")->required();
  run->add_option("--count", n, "How many");
  AddVersionFlags(app);
  std::ostringstream out, err;
  Outcome o;
  o.code = Parse(app, args, out, err);
  o.out = out.str();
  o.err = err.str();
  if (count != nullptr) *count = n;
  return o;
}

TEST(CliTest, VersionIsTheProjectVersion) {
  EXPECT_THAT(std::string(kGeolocVersion), ::testing::MatchesRegex("[0-9]+\\.[0-9]+\\.[0-9]+.*"));
  EXPECT_EQ(VersionText("tool"), std::string("tool ") + kGeolocVersion);
}

TEST(CliTest, HelpAndVersionExitZeroOnStdout) {
  for (const std::vector<std::string>& args :
       std::vector<std::vector<std::string>>{{"--help"}, {"-h"}, {"run", "--help"}}) {
    const Outcome o = ParseTool(args);
    ASSERT_TRUE(o.code.has_value());
    EXPECT_EQ(*o.code, kExitOk);
    EXPECT_THAT(o.out, HasSubstr("Usage"));
    EXPECT_TRUE(o.err.empty()) << o.err;
  }
  EXPECT_THAT(ParseTool({"run", "--help"}).out, HasSubstr("--count"));
  for (const std::vector<std::string>& args :
       std::vector<std::vector<std::string>>{{"--version"}, {"run", "--version"}}) {
    const Outcome o = ParseTool(args);
    ASSERT_TRUE(o.code.has_value());
    EXPECT_EQ(*o.code, kExitOk);
    EXPECT_EQ(o.out, VersionText("tool") + "\n");
  }
}

TEST(CliTest, ParseErrorsAreUsageErrors) {
  for (const std::vector<std::string>& args : std::vector<std::vector<std::string>>{
           {}, {"fly"}, {"run"}, {"run", "x", "--count", "many"}, {"run", "x", "--bogus"}}) {
    const Outcome o = ParseTool(args);
    ASSERT_TRUE(o.code.has_value()) << args.size();
    EXPECT_EQ(*o.code, kExitUsage);
    EXPECT_THAT(o.err, StartsWith("tool: "));
    EXPECT_THAT(o.err, HasSubstr("--help"));
    EXPECT_TRUE(o.out.empty());
  }
}

TEST(CliTest, UnknownFlagBeatsMissingRequirement) {
  const Outcome o = ParseTool({"run", "--bogus"});
  ASSERT_TRUE(o.code.has_value());
  EXPECT_EQ(*o.code, kExitUsage);
  EXPECT_THAT(o.err, StartsWith("tool: unknown argument '--bogus'"));
}

TEST(CliTest, UnknownCommandIsNamed) {
  const Outcome o = ParseTool({"teleport", "x"});
  ASSERT_TRUE(o.code.has_value());
  EXPECT_EQ(*o.code, kExitUsage);
  EXPECT_THAT(o.err, StartsWith("tool: unknown command 'teleport' (commands: run)"));
}

TEST(CliTest, GoodArgumentsParse) {
  int count = 0;
  const Outcome o = ParseTool({"run", "in.txt", "--count=7"}, &count);
  EXPECT_FALSE(o.code.has_value()) << o.err;
  EXPECT_EQ(count, 7);
  EXPECT_FALSE(ParseTool({"run", "in.txt", "--count", "-3"}, &count).code.has_value());
  EXPECT_EQ(count, -3);
}

TEST(CliTest, FailAndUsageErrorPrefixTheProgram) {
  std::ostringstream err;
  EXPECT_EQ(Fail(err, "tool", absl::NotFoundError("no such file x")), kExitFailure);
  EXPECT_EQ(err.str(), "tool: no such file x\n");
  err.str("");
  EXPECT_EQ(UsageError(err, "tool", "--rate must be >= 0"), kExitUsage);
  EXPECT_THAT(err.str(), StartsWith("tool: --rate must be >= 0\n"));
}

}  // namespace
}  // namespace geoloc::cli
