// CsvTable: header addressing, quotes, empty cells, errors.
#include "tests/eval/csv_table.h"

#include <gtest/gtest.h>

namespace geoloc::eval {
namespace {

TEST(CsvTableTest, ReadsQuotedCellsAndEmptyValues) {
  auto t = CsvTable::Parse("a,b,c\r\n1, 2.5 ,\"x, \"\"y\"\"\"\n\n3,,\n4\n");
  ASSERT_TRUE(t.ok()) << t.status();
  ASSERT_EQ(t->num_rows(), 3u);
  EXPECT_EQ(t->Cell(0, "c"), "x, \"y\"");
  EXPECT_DOUBLE_EQ(*t->Number(0, "b"), 2.5);
  EXPECT_FALSE(t->Number(1, "b").has_value());  // empty is not zero
  EXPECT_FALSE(t->Number(2, "c").has_value());  // short row padded
  EXPECT_FALSE(t->Number(0, "c").has_value());  // not a number
  EXPECT_EQ(t->Cell(0, "nope"), "");
  EXPECT_TRUE(t->RequireColumns({"a", "b"}, "f.csv").ok());
  EXPECT_FALSE(t->RequireColumns({"a", "z"}, "f.csv").ok());
}

TEST(CsvTableTest, RejectsBadInput) {
  EXPECT_FALSE(CsvTable::Parse("a,b\n1,2,3\n").ok());
  EXPECT_FALSE(CsvTable::Parse("a,b\n\"open,2\n").ok());
  EXPECT_FALSE(CsvTable::Parse("").ok());
  EXPECT_EQ(CsvTable::Read("/nonexistent.csv").status().code(), absl::StatusCode::kNotFound);
}

TEST(CsvTableTest, ParsesBooleans) {
  EXPECT_EQ(ParseBool("1"), true);
  EXPECT_EQ(ParseBool("True"), true);
  EXPECT_EQ(ParseBool("0"), false);
  EXPECT_EQ(ParseBool("no"), false);
  EXPECT_FALSE(ParseBool("maybe").has_value());
}

}  // namespace
}  // namespace geoloc::eval
