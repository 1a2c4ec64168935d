// InitLogging: levels filter, JSON lines parse with every field, bad levels are refused.
#include "common/util/logging.h"

#include <gtest/gtest.h>

#include <regex>
#include <sstream>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

namespace geoloc {
namespace {

using testing::internal::CaptureStderr;
using testing::internal::GetCapturedStderr;

std::vector<std::string> Lines(const std::string& text) {
  std::vector<std::string> lines;
  std::istringstream in(text);
  for (std::string line; std::getline(in, line);) {
    if (!line.empty()) lines.push_back(line);
  }
  return lines;
}

std::vector<nlohmann::json> LogJson(const std::string& level, void (*emit)()) {
  EXPECT_TRUE(InitLogging("logging_test", {level, /*json=*/true}).ok());
  CaptureStderr();
  emit();
  const std::string captured = GetCapturedStderr();
  std::vector<nlohmann::json> out;
  for (const std::string& line : Lines(captured)) {
    out.push_back(nlohmann::json::parse(line));  // throws (fails the test) on a bad line
  }
  return out;
}

void EmitAllLevels() {
  GEOLOC_LOG_DEBUG << "debug line";
  LOG(INFO) << "info line with \"quotes\", a backslash \\ and\na newline\x01";
  LOG(WARNING) << "warning line";
  LOG(ERROR) << "error line";
}

TEST(Logging, JsonLinesCarryEveryFieldAndParse) {
  const std::vector<nlohmann::json> lines = LogJson("debug", EmitAllLevels);
  ASSERT_EQ(lines.size(), 4u);
  const std::vector<std::string> levels = {"debug", "info", "warning", "error"};
  const std::regex ts(R"(\d{4}-\d\d-\d\dT\d\d:\d\d:\d\d\.\d{6}Z)");
  for (size_t i = 0; i < lines.size(); ++i) {
    EXPECT_EQ(lines[i].at("level"), levels[i]);
    EXPECT_EQ(lines[i].at("file"), "logging_test.cc");
    EXPECT_GT(lines[i].at("line").get<int>(), 0);
    EXPECT_TRUE(std::regex_match(lines[i].at("ts").get<std::string>(), ts)) << lines[i];
  }
  EXPECT_EQ(lines[0].at("msg"), "debug line");
  EXPECT_EQ(lines[1].at("msg"),
            "info line with \"quotes\", a backslash \\ and\na newline\x01");
  EXPECT_EQ(lines[3].at("msg"), "error line");
  // Lines are in source order of the emitting function.
  EXPECT_LT(lines[0].at("line").get<int>(), lines[3].at("line").get<int>());
}

TEST(Logging, LevelsFilter) {
  EXPECT_EQ(LogJson("info", EmitAllLevels).size(), 3u);     // no debug
  EXPECT_EQ(LogJson("warning", EmitAllLevels).size(), 2u);  // warning, error
  const std::vector<nlohmann::json> errors = LogJson("error", EmitAllLevels);
  ASSERT_EQ(errors.size(), 1u);
  EXPECT_EQ(errors[0].at("level"), "error");
  // Back to debug: the debug line returns (levels can be changed after start-up).
  EXPECT_EQ(LogJson("debug", EmitAllLevels).size(), 4u);
}

TEST(Logging, PlainLinesAreGlogsFormat) {
  ASSERT_TRUE(InitLogging("logging_test", {"info", /*json=*/false}).ok());
  CaptureStderr();
  GEOLOC_LOG_DEBUG << "hidden";
  LOG(WARNING) << "plain warning";
  const std::vector<std::string> lines = Lines(GetCapturedStderr());
  ASSERT_EQ(lines.size(), 1u);
  const std::regex glog_line(
      R"(^W\d{8} \d\d:\d\d:\d\d\.\d{6} +\d+ logging_test\.cc:\d+\] plain warning$)");
  EXPECT_TRUE(std::regex_search(lines[0], glog_line)) << lines[0];
  // Not JSON any more: the sink is detached.
  EXPECT_EQ(lines[0].find('{'), std::string::npos);
}

TEST(Logging, UnknownLevelIsInvalidArgumentAndChangesNothing) {
  ASSERT_TRUE(InitLogging("logging_test", {"error", /*json=*/true}).ok());
  const absl::Status s = InitLogging("logging_test", {"verbose", /*json=*/false});
  EXPECT_EQ(s.code(), absl::StatusCode::kInvalidArgument);
  EXPECT_NE(s.message().find("verbose"), std::string_view::npos) << s;
  CaptureStderr();
  LOG(WARNING) << "still filtered";
  LOG(ERROR) << "still json";
  const std::vector<std::string> lines = Lines(GetCapturedStderr());
  ASSERT_EQ(lines.size(), 1u);
  EXPECT_EQ(nlohmann::json::parse(lines[0]).at("msg"), "still json");
}

}  // namespace
}  // namespace geoloc
