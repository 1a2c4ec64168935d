// RFC 4180 reader/writer: quoting, line breaks, line-numbered errors, header lookup, typed
// cells and write -> read round trips (including a seeded random one).
#include "common/util/csv.h"

#include <filesystem>
#include <random>

#include "gmock/gmock.h"
#include "gtest/gtest.h"

namespace geoloc {
namespace {

using ::testing::ElementsAre;
using ::testing::HasSubstr;

std::vector<std::vector<std::string>> Fields(const std::vector<CsvRecord>& records) {
  std::vector<std::vector<std::string>> out;
  for (const CsvRecord& r : records) out.push_back(r.fields);
  return out;
}

TEST(CsvRecordsTest, QuotedFieldsHoldCommasQuotesAndLineBreaks) {
  absl::StatusOr<std::vector<CsvRecord>> r =
      ParseCsvRecords("a,\"b, c\",\"say \"\"hi\"\"\"\n\"two\nlines\",\"\",x\n", "f.csv");
  ASSERT_TRUE(r.ok()) << r.status();
  ASSERT_EQ(r->size(), 2u);
  EXPECT_THAT((*r)[0].fields, ElementsAre("a", "b, c", "say \"hi\""));
  EXPECT_THAT((*r)[1].fields, ElementsAre("two\nlines", "", "x"));
  EXPECT_EQ((*r)[0].line, 1);
  EXPECT_EQ((*r)[1].line, 2);
}

TEST(CsvRecordsTest, LineEndingsAndLineNumbers) {
  // CRLF, bare CR, LF, a record spanning two lines, blank lines and no final newline.
  absl::StatusOr<std::vector<CsvRecord>> r =
      ParseCsvRecords("h1,h2\r\n1,2\r3,\"x\r\ny\"\n\n   \n5,6", "f.csv");
  ASSERT_TRUE(r.ok()) << r.status();
  ASSERT_EQ(r->size(), 4u);
  EXPECT_EQ((*r)[2].fields[1], "x\r\ny");  // the quoted CRLF is content
  EXPECT_EQ((*r)[0].line, 1);
  EXPECT_EQ((*r)[1].line, 2);
  EXPECT_EQ((*r)[2].line, 3);
  EXPECT_EQ((*r)[3].line, 7);  // line 3-4 is the quoted record, 5 and 6 blank
  EXPECT_THAT((*r)[3].fields, ElementsAre("5", "6"));
}

TEST(CsvRecordsTest, TrimsUnquotedFieldsKeepsQuotedSpaces) {
  absl::StatusOr<std::vector<CsvRecord>> r = ParseCsvRecords("  a , b\t,  \" c \"  ,\n", "f.csv");
  ASSERT_TRUE(r.ok()) << r.status();
  EXPECT_THAT(Fields(*r), ElementsAre(ElementsAre("a", "b", " c ", "")));
}

TEST(CsvRecordsTest, CommentsOnlyWhenAskedAndOnlyAtRecordStart) {
  const std::string text = "# note, with comma\nt,x\n  # indented\n1,\"#not a comment\"\n";
  CsvReadOptions options;
  options.comments = true;
  absl::StatusOr<std::vector<CsvRecord>> with = ParseCsvRecords(text, "f.csv", options);
  ASSERT_TRUE(with.ok()) << with.status();
  EXPECT_THAT(Fields(*with),
              ElementsAre(ElementsAre("t", "x"), ElementsAre("1", "#not a comment")));
  EXPECT_EQ((*with)[1].line, 4);
  absl::StatusOr<std::vector<CsvRecord>> without = ParseCsvRecords(text, "f.csv");
  ASSERT_TRUE(without.ok());
  EXPECT_EQ(without->size(), 4u);
  EXPECT_THAT((*without)[0].fields, ElementsAre("# note", "with comma"));
}

TEST(CsvRecordsTest, ByteOrderMarkIsDropped) {
  absl::StatusOr<std::vector<CsvRecord>> r = ParseCsvRecords("\xEF\xBB\xBFt,x\n1,2\n", "f.csv");
  ASSERT_TRUE(r.ok());
  EXPECT_EQ((*r)[0].fields[0], "t");
}

TEST(CsvRecordsTest, MalformedQuotingNamesTheLine) {
  EXPECT_THAT(std::string(ParseCsvRecords("a,b\n1,\"open\n2,3\n", "f.csv").status().message()),
              HasSubstr("f.csv:2: quoted field is never closed"));
  EXPECT_THAT(std::string(ParseCsvRecords("a,b\n\"x\"y,2\n", "f.csv").status().message()),
              HasSubstr("f.csv:2: unexpected 'y' after a closing quote"));
  EXPECT_THAT(std::string(ParseCsvRecords("a,b\n\"1\n2\"z,2\n", "f.csv").status().message()),
              HasSubstr("f.csv:3: unexpected 'z'"));
  EXPECT_THAT(std::string(ParseCsvRecords("a,b\nx\"y,2\n", "f.csv").status().message()),
              HasSubstr("f.csv:2: '\"' inside an unquoted field"));
  EXPECT_EQ(ParseCsvRecords("a\n\"x", "f.csv").status().code(), absl::StatusCode::kInvalidArgument);
}

TEST(CsvTableTest, HeaderLookupByTrimmedName) {
  absl::StatusOr<CsvTable> t =
      CsvTable::Parse("t , roll_deg,\"yaw_deg\"\n1.5, -2 ,350\n", "attitude.csv");
  ASSERT_TRUE(t.ok()) << t.status();
  EXPECT_THAT(t->header(), ElementsAre("t", "roll_deg", "yaw_deg"));
  EXPECT_EQ(t->ColumnIndex("yaw_deg"), 2u);
  EXPECT_FALSE(t->HasColumn("pitch_deg"));
  EXPECT_EQ(t->Cell(0, "roll_deg"), "-2");
  EXPECT_EQ(t->Cell(0, "pitch_deg"), "");
  EXPECT_DOUBLE_EQ(*t->Double(0, "t"), 1.5);
  EXPECT_DOUBLE_EQ(*t->Double(0, "yaw_deg"), 350);
  EXPECT_EQ(t->line(0), 2);
  EXPECT_TRUE(t->RequireColumns({"t", "yaw_deg"}).ok());
  EXPECT_THAT(
      std::string(t->RequireColumns({"t", "pitch_deg"}).message()),
      HasSubstr("attitude.csv:1: missing column 'pitch_deg' (header 't,roll_deg,yaw_deg')"));
}

TEST(CsvTableTest, TypedCellErrorsNameFileLineAndColumn) {
  absl::StatusOr<CsvTable> t =
      CsvTable::Parse("t,yaw_deg,id,n\n1,inf,7,-3\n2,,-1,x\n", "attitude.csv");
  ASSERT_TRUE(t.ok()) << t.status();
  EXPECT_EQ(t->Double(0, "yaw_deg").status().message(),
            "attitude.csv:2: column yaw_deg: 'inf' is not a finite number");
  EXPECT_EQ(t->Double(1, "yaw_deg").status().message(),
            "attitude.csv:3: column yaw_deg: empty value");
  EXPECT_EQ(*t->Uint64(0, "id"), 7u);
  EXPECT_EQ(t->Uint64(1, "id").status().message(),
            "attitude.csv:3: column id: '-1' is not a non-negative integer");
  EXPECT_EQ(*t->Int64(0, "n"), -3);
  EXPECT_EQ(t->Int64(1, "n").status().message(), "attitude.csv:3: column n: 'x' is not an integer");
  EXPECT_THAT(std::string(t->Double(0, "pitch").status().message()),
              HasSubstr("attitude.csv:2: no column 'pitch'"));
  // Optional: empty or absent is "no value" (never zero), malformed still an error.
  EXPECT_FALSE(t->OptionalDouble(1, "yaw_deg")->has_value());
  EXPECT_FALSE(t->OptionalDouble(0, "absent")->has_value());
  EXPECT_DOUBLE_EQ(**t->OptionalDouble(1, "t"), 2.0);
  EXPECT_FALSE(t->OptionalDouble(0, "yaw_deg").ok());
}

TEST(CsvTableTest, RowWidthAndHeaderErrors) {
  EXPECT_EQ(CsvTable::Parse("a,b\n1,2,3\n", "f.csv").status().message(),
            "f.csv:2: expected 2 columns, got 3");
  EXPECT_EQ(CsvTable::Parse("a,b\n\n1\n", "f.csv").status().message(),
            "f.csv:3: expected 2 columns, got 1");
  CsvReadOptions pad;
  pad.pad_short_rows = true;
  absl::StatusOr<CsvTable> padded = CsvTable::Parse("a,b\n1\n", "f.csv", pad);
  ASSERT_TRUE(padded.ok());
  EXPECT_EQ(padded->Cell(0, "b"), "");
  EXPECT_FALSE(CsvTable::Parse("a,b\n1,2,3\n", "f.csv", pad).ok());  // long rows never pass
  EXPECT_EQ(CsvTable::Parse("", "f.csv").status().message(), "f.csv: empty file (no header line)");
  EXPECT_EQ(CsvTable::Parse("\n\n", "f.csv").status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_EQ(CsvTable::Parse("a,,c\n", "f.csv").status().message(),
            "f.csv:1: header column 2 has no name");
  EXPECT_EQ(CsvTable::Parse("a,b,a\n", "f.csv").status().message(),
            "f.csv:1: header names column 'a' twice");
  absl::StatusOr<CsvTable> header_only = CsvTable::Parse("a,b\n", "f.csv");
  ASSERT_TRUE(header_only.ok());
  EXPECT_EQ(header_only->num_rows(), 0u);
}

TEST(CsvWriterTest, EscapesOnlyWhatNeedsIt) {
  EXPECT_EQ(CsvEscape("plain"), "plain");
  EXPECT_EQ(CsvEscape(""), "");
  EXPECT_EQ(CsvEscape("a,b"), "\"a,b\"");
  EXPECT_EQ(CsvEscape("say \"hi\""), "\"say \"\"hi\"\"\"");
  EXPECT_EQ(CsvEscape("two\nlines"), "\"two\nlines\"");
  EXPECT_EQ(CsvEscape(" padded"), "\" padded\"");
  EXPECT_EQ(CsvEscape("#first"), "\"#first\"");
  EXPECT_EQ(CsvLine({"1", "a,b", ""}), "1,\"a,b\",\n");
  EXPECT_EQ(CsvLine({""}), "\"\"\n");
  CsvWriter w({"seq", "reason"});
  EXPECT_TRUE(w.AddRow({"1", "no match, too dark"}).ok());
  EXPECT_EQ(w.AddRow({"2"}).message(), "CSV row has 1 fields, header has 2");
  EXPECT_EQ(w.str(), "seq,reason\n1,\"no match, too dark\"\n");
}

TEST(CsvRoundTripTest, HandPickedAwkwardFields) {
  const std::vector<std::vector<std::string>> rows = {
      {"a", "b", "c"},
      {"", "x", ""},
      {"comma, inside", "\"quoted\"", "line\nbreak"},
      {"crlf\r\ninside", " lead", "trail\t"},
      {"#hash", "\"", ",,,"},
  };
  std::string text;
  for (const auto& row : rows) text += CsvLine(row);
  absl::StatusOr<std::vector<CsvRecord>> back = ParseCsvRecords(text, "rt.csv");
  ASSERT_TRUE(back.ok()) << back.status();
  EXPECT_EQ(Fields(*back), rows);
}

TEST(CsvRoundTripTest, SeededRandomFieldsSurviveWriteAndRead) {
  std::mt19937 rng(20240607);
  const std::string alphabet = "ab ,\"\n\r\t#x1.";
  std::uniform_int_distribution<int> length(0, 8), pick(0, static_cast<int>(alphabet.size()) - 1);
  std::vector<std::string> header = {"c0", "c1", "c2", "c3"};
  CsvWriter writer(header);
  std::vector<std::vector<std::string>> rows;
  for (int r = 0; r < 300; ++r) {
    std::vector<std::string> row;
    for (size_t c = 0; c < header.size(); ++c) {
      std::string s;
      for (int i = length(rng); i > 0; --i) s += alphabet[pick(rng)];
      row.push_back(s);
    }
    ASSERT_TRUE(writer.AddRow(row).ok());
    rows.push_back(row);
  }
  absl::StatusOr<CsvTable> t = CsvTable::Parse(writer.str(), "random.csv");
  ASSERT_TRUE(t.ok()) << t.status();
  ASSERT_EQ(t->num_rows(), rows.size());
  int multi_line = 0;
  for (size_t r = 0; r < rows.size(); ++r) {
    ASSERT_EQ(t->fields(r), rows[r]) << "row " << r;
    if (r > 0 && t->line(r) > t->line(r - 1) + 1) ++multi_line;
  }
  EXPECT_GT(multi_line, 10);  // the alphabet makes embedded line breaks common
}

TEST(CsvFileTest, WriteThenReadAndMissingFile) {
  const std::string path =
      (std::filesystem::path(::testing::TempDir()) / "csv_file_test.csv").string();
  CsvWriter w({"t", "name"});
  ASSERT_TRUE(w.AddRow({"0.5", "car, red"}).ok());
  ASSERT_TRUE(WriteTextFile(path, w.str()).ok());
  absl::StatusOr<CsvTable> t = CsvTable::Read(path);
  ASSERT_TRUE(t.ok()) << t.status();
  EXPECT_EQ(t->source(), path);
  EXPECT_EQ(t->Cell(0, "name"), "car, red");
  std::filesystem::remove(path);
  EXPECT_EQ(CsvTable::Read(path).status().code(), absl::StatusCode::kNotFound);
  EXPECT_THAT(std::string(CsvTable::Read(path).status().message()), HasSubstr("no such file"));
  EXPECT_EQ(WriteTextFile("/nonexistent-dir/x.csv", "x").code(), absl::StatusCode::kInternal);
}

}  // namespace
}  // namespace geoloc
