// The evaluator's JSON wrappers: parse errors, missing files, NaN as null, insertion order and
// full double precision (1e-9 deg must survive a write and a read).
#include "tests/eval/json_io.h"

#include <cmath>
#include <filesystem>
#include <fstream>

#include "gmock/gmock.h"
#include "gtest/gtest.h"

namespace geoloc::eval {
namespace {

using ::testing::HasSubstr;

TEST(JsonIoTest, ParsesNestedDocument) {
  absl::StatusOr<Json> j =
      ParseJson(R"({"a": [1, 2.5, -3e2], "b": {"c": "x\"y\u00e9"}, "d": true, "e": null})");
  ASSERT_TRUE(j.ok()) << j.status();
  ASSERT_EQ(j->at("a").size(), 3u);
  EXPECT_DOUBLE_EQ(j->at("a")[2].get<double>(), -300);
  EXPECT_EQ(j->at("b").at("c"), "x\"y\xc3\xa9");
  EXPECT_TRUE(j->at("d").get<bool>());
  EXPECT_TRUE(j->at("e").is_null());
  EXPECT_FALSE(j->contains("missing"));
}

TEST(JsonIoTest, DumpKeepsOrderFullPrecisionAndWritesNanAsNull) {
  Json j = Json::object();
  j["zeta"] = 1;
  j["alpha"] = "tab\there";
  j["nan"] = JsonNumber(std::nan(""));
  j["inf"] = JsonNumber(INFINITY);
  j["latitude_deg"] = 47.123456789123;
  j["longitude_deg"] = 8.000000001;
  for (int indent : {-1, 2}) {
    absl::StatusOr<Json> back = ParseJson(DumpJson(j, indent));
    ASSERT_TRUE(back.ok()) << back.status();
    EXPECT_EQ(back->begin().key(), "zeta");
    EXPECT_EQ(back->at("alpha"), "tab\there");
    EXPECT_TRUE(back->at("nan").is_null());
    EXPECT_TRUE(back->at("inf").is_null());
    EXPECT_EQ(back->at("latitude_deg").get<double>(), 47.123456789123);  // bit-exact
    EXPECT_EQ(back->at("longitude_deg").get<double>(), 8.000000001);
  }
  Json bad = Json::object();
  bad["name"] = std::string("ab\xff");
  EXPECT_THAT(DumpJson(bad, -1), HasSubstr("ab\xef\xbf\xbd"));  // replacement character
}

TEST(JsonIoTest, ErrorsNameTheSource) {
  EXPECT_EQ(ParseJson("{\"a\": 1,}").status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_FALSE(ParseJson("[1 2]").ok());
  EXPECT_FALSE(ParseJson("\"open").ok());
  EXPECT_THAT(std::string(ParseJson("{} extra", "x.json").status().message()),
              HasSubstr("x.json: "));
  EXPECT_EQ(ReadJsonFile("/nonexistent/file.json").status().code(), absl::StatusCode::kNotFound);
  const std::string path = (std::filesystem::path(::testing::TempDir()) / "bad.json").string();
  std::ofstream(path) << "{\"a\": }";
  EXPECT_THAT(std::string(ReadJsonFile(path).status().message()), HasSubstr(path + ": "));
  std::filesystem::remove(path);
}

}  // namespace
}  // namespace geoloc::eval
