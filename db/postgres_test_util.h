// A real, throw-away PostgreSQL server for tests and benchmarks: initdb into a temporary
// directory, listen on 127.0.0.1 on a free port (unix socket in the same directory), trust
// authentication for user "postgres", stopped (immediate) and deleted on destruction.
// initdb refuses to run as root, so when the test runs as root the server's commands run as
// the "postgres" system user (runuser) and the directory is handed to that user.
// The binaries come from $GEOLOC_PG_BIN, else the newest /usr/lib/postgresql/*/bin (Debian
// package postgresql-15). Start() is NOT_FOUND when they are absent: callers skip with that
// message (GTEST_SKIP), never pass.
#pragma once

#include <memory>
#include <string>

#include "absl/status/status.h"
#include "absl/status/statusor.h"

namespace geoloc::testing {

struct PostgresTestServerOptions {
  bool fsync = true;  // false: faster, not durable (tests that do not measure commits)
};

class PostgresTestServer {
 public:
  static absl::StatusOr<std::unique_ptr<PostgresTestServer>> Start(
      const PostgresTestServerOptions& options = {});
  ~PostgresTestServer();
  PostgresTestServer(const PostgresTestServer&) = delete;
  PostgresTestServer& operator=(const PostgresTestServer&) = delete;

  // "postgresql://postgres@127.0.0.1:PORT/DBNAME".
  std::string Url(const std::string& dbname) const;
  // CREATE DATABASE `dbname` (lower-case letters, digits, '_'); an error if present.
  absl::Status CreateDatabase(const std::string& dbname);
  // A fresh database with a unique name; returns its URL.
  absl::StatusOr<std::string> FreshDatabaseUrl();
  int port() const { return port_; }
  const std::string& dir() const { return dir_; }

 private:
  PostgresTestServer() = default;
  std::string bin_, dir_;
  int port_ = 0;
  bool started_ = false;
  int databases_ = 0;
};

}  // namespace geoloc::testing
