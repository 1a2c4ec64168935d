// A tiny streaming JSON writer (objects, arrays, numbers with fixed precision, strings), enough
// for world.json and flight.json; output is deterministic. Nesting deeper than `pretty_depth`
// is written on one line to keep large files readable.
#pragma once

#include <string>
#include <vector>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"

namespace geoloc::sim {

class JsonWriter {
 public:
  explicit JsonWriter(int pretty_depth = 2) : pretty_depth_(pretty_depth) {}

  JsonWriter& BeginObject() { Open('{'); return *this; }
  JsonWriter& EndObject() { Close('}'); return *this; }
  JsonWriter& BeginArray() { Open('['); return *this; }
  JsonWriter& EndArray() { Close(']'); return *this; }
  JsonWriter& Key(const std::string& k) {
    Separate();
    absl::StrAppend(&out_, Quote(k), ": ");
    after_key_ = true;
    return *this;
  }
  JsonWriter& Value(const std::string& s) { Raw(Quote(s)); return *this; }
  JsonWriter& Value(const char* s) { Raw(Quote(s)); return *this; }
  JsonWriter& Value(bool b) { Raw(b ? "true" : "false"); return *this; }
  JsonWriter& Value(int v) { Raw(absl::StrCat(v)); return *this; }
  JsonWriter& Value(uint64_t v) { Raw(absl::StrCat(v)); return *this; }
  // Doubles with `digits` decimals (9 for degrees ~ 0.1 mm, 4 for metres).
  JsonWriter& Value(double v, int digits = 4) { Raw(absl::StrFormat("%.*f", digits, v)); return *this; }
  template <typename T>
  JsonWriter& Field(const std::string& k, const T& v) { Key(k); Value(v); return *this; }
  JsonWriter& Field(const std::string& k, double v, int digits) { Key(k); Value(v, digits); return *this; }
  const std::string& str() const { return out_; }

 private:
  static std::string Quote(const std::string& s) {
    std::string q = "\"";
    for (char c : s) {
      if (c == '"' || c == '\\') q.push_back('\\');
      q.push_back(c);
    }
    return q + "\"";
  }
  void Separate() {
    if (after_key_) { after_key_ = false; return; }
    if (!first_.empty()) {
      if (!first_.back()) out_ += ",";
      first_.back() = false;
      if (static_cast<int>(first_.size()) <= pretty_depth_) {
        out_ += "\n" + std::string(2 * first_.size(), ' ');
      } else {
        out_ += " ";
      }
    }
  }
  void Raw(const std::string& s) { Separate(); out_ += s; }
  void Open(char c) { Separate(); out_ += c; first_.push_back(true); }
  void Close(char c) {
    const bool empty = first_.back();
    first_.pop_back();
    if (!empty && static_cast<int>(first_.size()) < pretty_depth_)
      out_ += "\n" + std::string(2 * first_.size(), ' ');
    out_ += c;
  }
  std::string out_;
  std::vector<bool> first_;
  bool after_key_ = false;
  int pretty_depth_;
};

}  // namespace geoloc::sim
