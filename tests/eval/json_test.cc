// Json: parse/dump round trip, escapes, errors.
#include "tests/eval/json.h"

#include <cmath>

#include <gtest/gtest.h>

namespace geoloc::eval {
namespace {

TEST(JsonTest, ParsesNestedDocument) {
  auto j = ParseJson(R"({"a": [1, 2.5, -3e2], "b": {"c": "x\"y\u00e9"}, "d": true, "e": null})");
  ASSERT_TRUE(j.ok()) << j.status();
  ASSERT_TRUE(j->is_object());
  const Json* a = j->Find("a");
  ASSERT_NE(a, nullptr);
  ASSERT_EQ(a->size(), 3u);
  EXPECT_DOUBLE_EQ(a->items()[1].number(), 2.5);
  EXPECT_DOUBLE_EQ(a->items()[2].number(), -300);
  EXPECT_EQ(j->Find("b")->Find("c")->string(), "x\"y\xc3\xa9");
  EXPECT_TRUE(j->Find("d")->boolean());
  EXPECT_TRUE(j->Find("e")->is_null());
  EXPECT_EQ(j->Find("missing"), nullptr);
}

TEST(JsonTest, DumpRoundTripsAndKeepsOrder) {
  Json j = Json::Object();
  j.Set("zeta", 1);
  j.Set("alpha", "tab\there");
  j.Set("nan", std::nan(""));
  Json& arr = j.Set("list", Json::Array());
  arr.Push(0.125);
  arr.Push(Json::Object()).Set("k", false);
  for (int indent : {-1, 2}) {
    auto back = ParseJson(j.Dump(indent));
    ASSERT_TRUE(back.ok()) << back.status();
    EXPECT_EQ(back->members()[0].first, "zeta");
    EXPECT_EQ(back->Find("alpha")->string(), "tab\there");
    EXPECT_TRUE(back->Find("nan")->is_null());  // NaN is written as null
    EXPECT_DOUBLE_EQ(back->Find("list")->items()[0].number(), 0.125);
    EXPECT_FALSE(back->Find("list")->items()[1].Find("k")->boolean());
  }
}

TEST(JsonTest, RejectsMalformedText) {
  EXPECT_FALSE(ParseJson("{\"a\": 1,}").ok());
  EXPECT_FALSE(ParseJson("[1 2]").ok());
  EXPECT_FALSE(ParseJson("\"open").ok());
  EXPECT_FALSE(ParseJson("{} extra").ok());
  EXPECT_FALSE(ReadJsonFile("/nonexistent/file.json").ok());
}

}  // namespace
}  // namespace geoloc::eval
