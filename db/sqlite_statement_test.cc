// Tests of the SQLite RAII helpers: binding and reading every type, the status mapping of
// constraint failures, single-statement preparation and transaction rollback.
#include "db/sqlite_statement.h"

#include <string>

#include "gtest/gtest.h"

namespace geoloc {
namespace {

class StatementTest : public ::testing::Test {
 protected:
  void SetUp() override {
    ASSERT_EQ(sqlite3_open(":memory:", &db_), SQLITE_OK);
    sqlite3_extended_result_codes(db_, 1);
    ASSERT_TRUE(ExecSql(db_, "CREATE TABLE t (id INTEGER PRIMARY KEY, name TEXT UNIQUE,"
                             " value REAL, data BLOB, n INTEGER CHECK (n >= 0))")
                    .ok());
  }
  void TearDown() override { sqlite3_close(db_); }
  int64_t CountRows() {
    auto count = Statement::Prepare(db_, "SELECT count(*) FROM t");
    EXPECT_TRUE(count.ok());
    EXPECT_TRUE(*count->Step());
    return count->ColumnInt64(0);
  }
  sqlite3* db_ = nullptr;
};

TEST_F(StatementTest, BindsAndReadsEveryType) {
  const std::string blob("a\0b\xff", 4);
  auto insert = Statement::Prepare(db_, "INSERT INTO t (name, value, data, n) VALUES (?, ?, ?, ?)");
  ASSERT_TRUE(insert.ok()) << insert.status();
  ASSERT_TRUE(insert->BindText(1, "x").BindDouble(2, 0.1).BindBlob(3, blob).BindInt64(4, 1LL << 40)
                  .Run()
                  .ok());
  insert->Reset();
  ASSERT_TRUE(insert->BindText(1, "").BindNull(2).BindBlob(3, "").BindInt64(4, 0).Run().ok());

  auto select = Statement::Prepare(db_, "SELECT name, value, data, n, typeof(data) FROM t ORDER BY id");
  ASSERT_TRUE(select.ok());
  ASSERT_TRUE(*select->Step());
  EXPECT_EQ(select->ColumnText(0), "x");
  EXPECT_EQ(select->ColumnDouble(1), 0.1);
  EXPECT_EQ(select->ColumnBlob(2), blob);
  EXPECT_EQ(select->ColumnInt64(3), 1LL << 40);
  ASSERT_TRUE(*select->Step());
  EXPECT_EQ(select->ColumnText(0), "");
  EXPECT_TRUE(select->ColumnIsNull(1));
  EXPECT_EQ(select->ColumnBlob(2), "");
  EXPECT_EQ(select->ColumnText(4), "blob");  // empty blob is a blob, not NULL
  EXPECT_FALSE(*select->Step());
}

TEST_F(StatementTest, MapsConstraintFailures) {
  ASSERT_TRUE(ExecSql(db_, "INSERT INTO t (name, n) VALUES ('a', 1)").ok());
  auto insert = Statement::Prepare(db_, "INSERT INTO t (name, n) VALUES (?1, ?2)");
  ASSERT_TRUE(insert.ok());
  absl::Status duplicate = insert->BindText(1, "a").BindInt64(2, 1).Run();
  EXPECT_EQ(duplicate.code(), absl::StatusCode::kAlreadyExists) << duplicate;
  EXPECT_NE(duplicate.message().find("UNIQUE constraint failed: t.name"), std::string::npos)
      << duplicate;
  insert->Reset();
  absl::Status check = insert->BindText(1, "b").BindInt64(2, -1).Run();
  EXPECT_EQ(check.code(), absl::StatusCode::kInvalidArgument) << check;
  EXPECT_EQ(CountRows(), 1);
}

TEST_F(StatementTest, BindErrorIsReportedByStep) {
  auto select = Statement::Prepare(db_, "SELECT ?1");
  ASSERT_TRUE(select.ok());
  absl::Status status = select->BindInt64(5, 1).Run();  // index out of range
  EXPECT_EQ(status.code(), absl::StatusCode::kInvalidArgument) << status;
}

TEST_F(StatementTest, PrepareRejectsBadSqlAndSeveralStatements) {
  auto bad = Statement::Prepare(db_, "SELEKT 1");
  EXPECT_FALSE(bad.ok());
  EXPECT_NE(bad.status().message().find("syntax error"), std::string::npos) << bad.status();
  auto missing = Statement::Prepare(db_, "SELECT * FROM no_such_table");
  EXPECT_NE(missing.status().message().find("no such table"), std::string::npos);
  auto two = Statement::Prepare(db_, "SELECT 1; SELECT 2");
  EXPECT_EQ(two.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_TRUE(Statement::Prepare(db_, "SELECT 1;  \n").ok());
}

TEST_F(StatementTest, TransactionRollsBackUnlessCommitted) {
  {
    auto transaction = Transaction::Begin(db_);
    ASSERT_TRUE(transaction.ok());
    ASSERT_TRUE(ExecSql(db_, "INSERT INTO t (name, n) VALUES ('gone', 1)").ok());
  }
  EXPECT_EQ(CountRows(), 0);
  EXPECT_TRUE(sqlite3_get_autocommit(db_));
  {
    auto transaction = Transaction::Begin(db_);
    ASSERT_TRUE(transaction.ok());
    ASSERT_TRUE(ExecSql(db_, "INSERT INTO t (name, n) VALUES ('kept', 1)").ok());
    ASSERT_TRUE(transaction->Commit().ok());
    EXPECT_FALSE(transaction->Commit().ok());
  }
  EXPECT_EQ(CountRows(), 1);
}

TEST(SqliteStatusTest, CodesMapToAbslCodes) {
  EXPECT_EQ(SqliteStatus(nullptr, SQLITE_BUSY, "x").code(), absl::StatusCode::kUnavailable);
  EXPECT_EQ(SqliteStatus(nullptr, SQLITE_NOTADB, "x").code(),
            absl::StatusCode::kFailedPrecondition);
  EXPECT_EQ(SqliteStatus(nullptr, SQLITE_FULL, "x").code(),
            absl::StatusCode::kResourceExhausted);
  EXPECT_EQ(SqliteStatus(nullptr, SQLITE_CONSTRAINT_FOREIGNKEY, "x").code(),
            absl::StatusCode::kFailedPrecondition);
  EXPECT_EQ(SqliteStatus(nullptr, SQLITE_IOERR, "ctx").message(),
            "ctx: disk I/O error (sqlite code 10)");
}

}  // namespace
}  // namespace geoloc
