// libpq helpers (db/postgres_connection.h).
#include "db/postgres_connection.h"

#include <cmath>
#include <cstdlib>
#include <cstring>

#include "absl/strings/escaping.h"
#include "absl/strings/match.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include <libpq-fe.h>

namespace geoloc {
namespace {

absl::Status StatusFromSqlState(absl::string_view state, std::string text) {
  if (state == "23505") return absl::AlreadyExistsError(text);
  if (state == "23503") return absl::NotFoundError(text);
  if (state == "23514" || state == "23502" || absl::StartsWith(state, "22")) {
    return absl::InvalidArgumentError(text);
  }
  if (state == "40001" || state == "40P01") return absl::AbortedError(text);
  if (absl::StartsWith(state, "53")) return absl::ResourceExhaustedError(text);
  if (absl::StartsWith(state, "28") || state == "42501") {
    return absl::PermissionDeniedError(text);
  }
  if (state == "3D000") return absl::NotFoundError(text);
  if (absl::StartsWith(state, "08") || absl::StartsWith(state, "57P")) {
    return absl::UnavailableError(text);
  }
  return absl::InternalError(text);
}

std::string Trimmed(const char* message) {
  std::string text = message != nullptr ? message : "";
  while (!text.empty() && (text.back() == '\n' || text.back() == ' ')) text.pop_back();
  return text;
}

}  // namespace

PgParam PgInt(int64_t value) { return {absl::StrCat(value)}; }
PgParam PgDouble(double value) {
  if (std::isnan(value)) return {"NaN"};
  if (std::isinf(value)) return {value > 0 ? "Infinity" : "-Infinity"};
  return {absl::StrFormat("%.17g", value)};
}
PgParam PgBool(bool value) { return {value ? "t" : "f"}; }
PgParam PgText(std::string value) { return {std::move(value)}; }
PgParam PgBytes(std::string value) { return {std::move(value), false, true}; }
PgParam PgNull() { return {"", true, false}; }

PgResult& PgResult::operator=(PgResult&& other) noexcept {
  if (this != &other) {
    if (result_ != nullptr) PQclear(result_);
    result_ = other.result_;
    other.result_ = nullptr;
  }
  return *this;
}
PgResult::~PgResult() {
  if (result_ != nullptr) PQclear(result_);
}
int PgResult::rows() const { return result_ != nullptr ? PQntuples(result_) : 0; }
uint64_t PgResult::affected() const {
  if (result_ == nullptr) return 0;
  const char* n = PQcmdTuples(result_);
  return (n != nullptr && *n != '\0') ? std::strtoull(n, nullptr, 10) : 0;
}
bool PgResult::IsNull(int row, int col) const { return PQgetisnull(result_, row, col) != 0; }
std::string PgResult::Text(int row, int col) const {
  return std::string(PQgetvalue(result_, row, col),
                     static_cast<size_t>(PQgetlength(result_, row, col)));
}
int64_t PgResult::Int64(int row, int col) const {
  return std::strtoll(PQgetvalue(result_, row, col), nullptr, 10);
}
double PgResult::Double(int row, int col) const {
  return std::strtod(PQgetvalue(result_, row, col), nullptr);  // "NaN", "Infinity" parse too
}
bool PgResult::Bool(int row, int col) const { return PQgetvalue(result_, row, col)[0] == 't'; }
std::string PgResult::Bytea(int row, int col) const {
  if (IsNull(row, col)) return "";
  const char* text = PQgetvalue(result_, row, col);
  const int length = PQgetlength(result_, row, col);
  // bytea_output = hex (forced at connect): "\x" then two hex digits per byte.
  if (length >= 2 && text[0] == '\\' && text[1] == 'x') {
    return absl::HexStringToBytes(absl::string_view(text + 2, static_cast<size_t>(length - 2)));
  }
  size_t size = 0;
  unsigned char* raw = PQunescapeBytea(reinterpret_cast<const unsigned char*>(text), &size);
  if (raw == nullptr) return "";
  std::string out(reinterpret_cast<const char*>(raw), size);
  PQfreemem(raw);
  return out;
}

absl::StatusOr<std::unique_ptr<PgConnection>> PgConnection::Connect(const std::string& url) {
  // Defaults first: with expand_dbname the URL in "dbname" overrides them.
  const char* keywords[] = {"connect_timeout", "application_name", "keepalives",
                            "keepalives_idle", "keepalives_interval", "keepalives_count",
                            "options", "dbname", nullptr};
  const char* values[] = {"5", "geoloc", "1", "10", "5", "3",
                          "-c bytea_output=hex -c extra_float_digits=3 -c client_min_messages=warning", url.c_str(), nullptr};
  pg_conn* conn = PQconnectdbParams(keywords, values, /*expand_dbname=*/1);
  if (conn == nullptr) return absl::ResourceExhaustedError("libpq could not allocate a connection");
  if (PQstatus(conn) != CONNECTION_OK) {
    std::string message = Trimmed(PQerrorMessage(conn));
    PQfinish(conn);
    std::string text = absl::StrCat("cannot connect to PostgreSQL results store: ", message);
    if (absl::StrContains(message, "invalid URI") || absl::StrContains(message, "invalid connection option") ||
        absl::StrContains(message, "missing \"=\"") || absl::StrContains(message, "invalid integer")) {
      return absl::InvalidArgumentError(text);
    }
    if (absl::StrContains(message, "does not exist") && absl::StrContains(message, "database")) {
      return absl::NotFoundError(text);
    }
    if (absl::StrContains(message, "authentication failed") ||
        absl::StrContains(message, "no pg_hba.conf entry") ||
        absl::StrContains(message, "password")) {
      return absl::PermissionDeniedError(text);
    }
    return absl::UnavailableError(text);
  }
  return std::unique_ptr<PgConnection>(new PgConnection(conn));
}

PgConnection::~PgConnection() {
  if (conn_ != nullptr) PQfinish(conn_);
}

bool PgConnection::healthy() const { return PQstatus(conn_) == CONNECTION_OK; }
int PgConnection::backend_pid() const { return PQbackendPID(conn_); }
std::string PgConnection::Describe() const {
  return absl::StrCat(PQhost(conn_) ? PQhost(conn_) : "", ":", PQport(conn_) ? PQport(conn_) : "",
                      "/", PQdb(conn_) ? PQdb(conn_) : "");
}

absl::Status PgConnection::ResultStatus(pg_result* result, std::string_view sql) const {
  const ExecStatusType status = result != nullptr ? PQresultStatus(result) : PGRES_FATAL_ERROR;
  if (status == PGRES_COMMAND_OK || status == PGRES_TUPLES_OK) return absl::OkStatus();
  std::string message = Trimmed(result != nullptr ? PQresultErrorMessage(result) : "");
  if (message.empty()) message = Trimmed(PQerrorMessage(conn_));
  const char* state = result != nullptr ? PQresultErrorField(result, PG_DIAG_SQLSTATE) : nullptr;
  std::string head(sql.substr(0, 48));
  std::string text = absl::StrCat("PostgreSQL: ", message, " (", state ? state : "no SQLSTATE",
                                  "; in \"", head, sql.size() > 48 ? "...\")" : "\")");
  if (state == nullptr || !healthy()) return absl::UnavailableError(text);
  return StatusFromSqlState(state, std::move(text));
}

absl::StatusOr<PgResult> PgConnection::Exec(std::string_view sql,
                                            const std::vector<PgParam>& params) {
  std::vector<const char*> values(params.size());
  std::vector<int> lengths(params.size()), formats(params.size());
  for (size_t i = 0; i < params.size(); ++i) {
    const PgParam& p = params[i];
    if (!p.binary && p.value.find('\0') != std::string::npos) {
      return absl::InvalidArgumentError(
          absl::StrCat("parameter $", i + 1, " holds a NUL byte, which PostgreSQL text refuses"));
    }
    values[i] = p.is_null ? nullptr : p.value.c_str();
    lengths[i] = static_cast<int>(p.value.size());
    formats[i] = p.binary ? 1 : 0;
  }
  std::string statement(sql);
  pg_result* result = PQexecParams(conn_, statement.c_str(), static_cast<int>(params.size()),
                                   nullptr, values.data(), lengths.data(), formats.data(),
                                   /*resultFormat=*/0);
  PgResult owned(result);
  if (absl::Status s = ResultStatus(result, sql); !s.ok()) return s;
  return owned;
}

absl::Status PgConnection::ExecScript(std::string_view sql) {
  std::string script(sql);
  // PQexec runs every statement of the script (one implicit transaction unless the script has
  // its own BEGIN/COMMIT) and returns the last result, or the first error.
  pg_result* result = PQexec(conn_, script.c_str());
  PgResult owned(result);
  return ResultStatus(result, sql);
}

}  // namespace geoloc
