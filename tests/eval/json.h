// A small JSON value with a parser and a deterministic writer, enough for the evaluator's
// inputs (flight.json, world.json, summary.json) and outputs (metrics.json, eval.geojson).
// Objects keep insertion order so the files written are stable and diff-friendly.
#pragma once

#include <cstdint>
#include <map>
#include <memory>
#include <string>
#include <utility>
#include <vector>

#include "absl/status/statusor.h"

namespace geoloc::eval {

class Json {
 public:
  enum class Type { kNull, kBool, kNumber, kString, kArray, kObject };

  Json() = default;  // null
  Json(std::nullptr_t) {}
  Json(bool value) : type_(Type::kBool), bool_(value) {}
  Json(int value) : type_(Type::kNumber), number_(value) {}
  Json(int64_t value) : type_(Type::kNumber), number_(static_cast<double>(value)) {}
  Json(size_t value) : type_(Type::kNumber), number_(static_cast<double>(value)) {}
  // A non-finite double is stored as null (JSON has no NaN).
  Json(double value);
  Json(const char* value) : type_(Type::kString), string_(value) {}
  Json(std::string value) : type_(Type::kString), string_(std::move(value)) {}

  static Json Array() {
    Json j;
    j.type_ = Type::kArray;
    return j;
  }
  static Json Object() {
    Json j;
    j.type_ = Type::kObject;
    return j;
  }

  Type type() const { return type_; }
  bool is_null() const { return type_ == Type::kNull; }
  bool is_number() const { return type_ == Type::kNumber; }
  bool is_string() const { return type_ == Type::kString; }
  bool is_array() const { return type_ == Type::kArray; }
  bool is_object() const { return type_ == Type::kObject; }

  double number() const { return number_; }
  bool boolean() const { return bool_; }
  const std::string& string() const { return string_; }
  const std::vector<Json>& items() const { return items_; }
  const std::vector<std::pair<std::string, Json>>& members() const { return members_; }
  size_t size() const { return is_array() ? items_.size() : members_.size(); }

  // Appends to an array (a null becomes an array first).
  Json& Push(Json value);
  // Sets a member of an object (a null becomes an object first); replaces an existing key.
  Json& Set(const std::string& key, Json value);
  // The member `key`, or nullptr when absent or when this is not an object.
  const Json* Find(const std::string& key) const;

  // Serialises; indent < 0 gives one line, otherwise pretty-printed with `indent` spaces.
  // Numbers are written with up to `precision` significant digits.
  std::string Dump(int indent = 2, int precision = 10) const;

 private:
  void DumpTo(std::string& out, int indent, int depth, int precision) const;

  Type type_ = Type::kNull;
  bool bool_ = false;
  double number_ = 0;
  std::string string_;
  std::vector<Json> items_;
  std::vector<std::pair<std::string, Json>> members_;
};

// Parses a complete JSON text (RFC 8259; \u escapes to UTF-8). INVALID_ARGUMENT with the byte
// offset on a syntax error.
absl::StatusOr<Json> ParseJson(const std::string& text);

// Reads and parses a file. NOT_FOUND when it cannot be opened.
absl::StatusOr<Json> ReadJsonFile(const std::string& path);

}  // namespace geoloc::eval
