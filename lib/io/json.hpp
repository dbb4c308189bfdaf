#pragma once
// One JSON object on one line: the summary every stage prints last on stdout.
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <sstream>
#include <string>
#include <utility>
#include <vector>

namespace percola::io {

// A JSON string literal, control characters escaped.
inline std::string json_string(const std::string& s) {
  std::string out = "\"";
  for (char c : s) {
    if (c == '"' || c == '\\') {
      out += '\\';
      out += c;
    } else if (static_cast<unsigned char>(c) < 0x20) {
      char buf[8];
      std::snprintf(buf, sizeof buf, "\\u%04x", c);
      out += buf;
    } else {
      out += c;
    }
  }
  return out + "\"";
}

// A JSON number with `digits` significant digits; JSON has no NaN or infinity: null.
inline std::string json_number(double v, int digits = 17) {
  if (!std::isfinite(v)) return "null";
  char buf[40];
  std::snprintf(buf, sizeof buf, "%.*g", digits, v);
  return buf;
}

class JsonLine {
 public:
  JsonLine& add(const std::string& key, double v) {
    return raw(key, json_number(v));
  }
  JsonLine& add(const std::string& key, std::int64_t v) { return raw(key, std::to_string(v)); }
  JsonLine& add(const std::string& key, std::uint64_t v) { return raw(key, std::to_string(v)); }
  JsonLine& add(const std::string& key, int v) { return raw(key, std::to_string(v)); }
  JsonLine& add(const std::string& key, bool v) { return raw(key, v ? "true" : "false"); }
  JsonLine& add(const std::string& key, const std::string& v) { return raw(key, quote(v)); }
  JsonLine& add(const std::string& key, const char* v) { return add(key, std::string(v)); }
  // A nested object of numbers, {"a": 1, "b": 2}.
  JsonLine& add(const std::string& key, const std::vector<std::pair<std::string, double>>& v) {
    JsonLine inner;
    for (const auto& [k, x] : v) inner.add(k, x);
    return raw(key, inner.str());
  }
  std::string str() const { return "{" + body_ + "}"; }

  static std::string quote(const std::string& s) { return json_string(s); }

 private:
  JsonLine& raw(const std::string& key, const std::string& value) {
    if (!body_.empty()) body_ += ", ";
    body_ += quote(key) + ": " + value;
    return *this;
  }
  std::string body_;
};

}  // namespace percola::io
