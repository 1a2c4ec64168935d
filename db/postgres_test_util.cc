// PostgresTestServer (db/postgres_test_util.h).
#include "db/postgres_test_util.h"

#include <algorithm>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <vector>

#include <netinet/in.h>
#include <pwd.h>
#include <sys/socket.h>
#include <unistd.h>

#include "absl/strings/str_cat.h"
#include "common/util/status_macros.h"
#include "db/postgres_connection.h"

namespace geoloc::testing {
namespace {

namespace fs = std::filesystem;

std::string FindPostgresBin() {
  if (const char* env = std::getenv("GEOLOC_PG_BIN"); env != nullptr && *env != '\0') {
    return fs::exists(fs::path(env) / "initdb") ? env : "";
  }
  std::vector<std::string> found;
  std::error_code ec;
  for (const auto& entry : fs::directory_iterator("/usr/lib/postgresql", ec)) {
    if (fs::exists(entry.path() / "bin" / "initdb") && fs::exists(entry.path() / "bin" / "pg_ctl")) {
      found.push_back((entry.path() / "bin").string());
    }
  }
  if (found.empty()) return "";
  std::sort(found.begin(), found.end(), [](const std::string& a, const std::string& b) {
    return a.size() != b.size() ? a.size() < b.size() : a < b;  // "9" < "15"
  });
  return found.back();
}

absl::StatusOr<int> FreePort() {
  int fd = ::socket(AF_INET, SOCK_STREAM, 0);
  if (fd < 0) return absl::InternalError("socket() failed");
  sockaddr_in addr{};
  addr.sin_family = AF_INET;
  addr.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  addr.sin_port = 0;
  socklen_t len = sizeof(addr);
  if (::bind(fd, reinterpret_cast<sockaddr*>(&addr), sizeof(addr)) != 0 ||
      ::getsockname(fd, reinterpret_cast<sockaddr*>(&addr), &len) != 0) {
    ::close(fd);
    return absl::InternalError("could not bind a loopback port");
  }
  ::close(fd);
  return static_cast<int>(ntohs(addr.sin_port));
}

std::string ReadTail(const fs::path& path) {
  std::ifstream in(path);
  std::stringstream text;
  text << in.rdbuf();
  std::string s = text.str();
  return s.size() > 1500 ? s.substr(s.size() - 1500) : s;
}

}  // namespace

absl::StatusOr<std::unique_ptr<PostgresTestServer>> PostgresTestServer::Start(
    const PostgresTestServerOptions& options) {
  std::unique_ptr<PostgresTestServer> server(new PostgresTestServer());
  server->bin_ = FindPostgresBin();
  if (server->bin_.empty()) {
    return absl::NotFoundError(
        "PostgreSQL server binaries not found (no /usr/lib/postgresql/*/bin/initdb; install "
        "Debian package postgresql-15 or set GEOLOC_PG_BIN)");
  }
  std::string pattern = (fs::temp_directory_path() / "geoloc_pg.XXXXXX").string();
  if (mkdtemp(pattern.data()) == nullptr) return absl::InternalError("mkdtemp failed");
  server->dir_ = pattern;
  std::string as_user;  // prefix that runs a command as the postgres user when we are root
  if (::geteuid() == 0) {
    passwd* pw = ::getpwnam("postgres");
    if (pw == nullptr) {
      return absl::NotFoundError(
          "running as root and there is no 'postgres' user to run initdb as (initdb refuses "
          "root); install Debian package postgresql-15, which creates it");
    }
    if (::chown(server->dir_.c_str(), pw->pw_uid, pw->pw_gid) != 0) {
      return absl::InternalError(absl::StrCat("chown ", server->dir_, " to postgres failed"));
    }
    as_user = "runuser -u postgres -- ";
  }
  GEOLOC_ASSIGN_OR_RETURN(server->port_, FreePort());
  const std::string data = server->dir_ + "/data", log = server->dir_ + "/server.log";
  const std::string initdb = absl::StrCat(
      as_user, server->bin_, "/initdb -D ", data, " -A trust -U postgres -E UTF8 --locale=C",
      " --no-sync > ", server->dir_, "/initdb.log 2>&1");
  if (std::system(initdb.c_str()) != 0) {
    return absl::InternalError(absl::StrCat("initdb failed: ",
                                            ReadTail(server->dir_ + "/initdb.log")));
  }
  const std::string start = absl::StrCat(
      as_user, server->bin_, "/pg_ctl -D ", data, " -l ", log, " -w -t 30 -o \"",
      "-c listen_addresses=127.0.0.1 -p ", server->port_, " -k ", server->dir_,
      " -c fsync=", options.fsync ? "on" : "off", " -c max_connections=200",
      " -c shared_buffers=32MB\" start > ", server->dir_, "/pg_ctl.log 2>&1");
  if (std::system(start.c_str()) != 0) {
    return absl::InternalError(absl::StrCat("pg_ctl start failed: ", ReadTail(log)));
  }
  server->started_ = true;
  return server;
}

PostgresTestServer::~PostgresTestServer() {
  if (started_) {
    const std::string as_user = ::geteuid() == 0 ? "runuser -u postgres -- " : "";
    const std::string stop = absl::StrCat(as_user, bin_, "/pg_ctl -D ", dir_,
                                          "/data -m immediate -w stop > /dev/null 2>&1");
    (void)std::system(stop.c_str());
  }
  if (!dir_.empty()) {
    std::error_code ec;
    fs::remove_all(dir_, ec);
  }
}

std::string PostgresTestServer::Url(const std::string& dbname) const {
  return absl::StrCat("postgresql://postgres@127.0.0.1:", port_, "/", dbname);
}

absl::Status PostgresTestServer::CreateDatabase(const std::string& dbname) {
  for (char c : dbname) {
    if (!((c >= 'a' && c <= 'z') || (c >= '0' && c <= '9') || c == '_')) {
      return absl::InvalidArgumentError(absl::StrCat("database name \"", dbname, "\""));
    }
  }
  GEOLOC_ASSIGN_OR_RETURN(std::unique_ptr<PgConnection> admin,
                          PgConnection::Connect(Url("postgres")));
  return admin->Exec(absl::StrCat("CREATE DATABASE ", dbname)).status();
}

absl::StatusOr<std::string> PostgresTestServer::FreshDatabaseUrl() {
  const std::string name = absl::StrCat("geoloc_test_", ++databases_);
  GEOLOC_RETURN_IF_ERROR(CreateDatabase(name));
  return Url(name);
}

}  // namespace geoloc::testing
