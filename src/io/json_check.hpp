#pragma once
// Validation of a JSON input file at the boundary (the specimen file): every member present,
// of its type, finite and in its range, before any of it is converted. Problems are collected
// (up to a cap) as Diagnostics naming the file, the member's path ("particles.radius[12]") and
// the value, then thrown at once as one InputError.
#include <nlohmann/json.hpp>

#include <string>
#include <vector>

#include "core/error.hpp"
#include "io/schema.hpp"

namespace grainlab {

class JsonCheck {
 public:
  static constexpr std::size_t kMaxDiagnostics = 20;
  explicit JsonCheck(std::string file) : file_(std::move(file)) {}

  // Records a problem with the member at `path` (its value quoted when given).
  void error(const std::string& path, const nlohmann::json* value, const std::string& msg);
  bool ok() const { return diags_.empty(); }
  // Throws the problems found so far, if any (with a count of those beyond the cap).
  void throw_if_any() const;

  // The member `key` of object `obj` (at `path`), or null with a problem recorded.
  const nlohmann::json* member(const nlohmann::json& obj, const std::string& path, const std::string& key);
  // The member, null without a problem when absent.
  static const nlohmann::json* optional(const nlohmann::json& obj, const std::string& key);
  // `v` is an array of exactly `n` entries (n = npos: any size).
  bool array(const nlohmann::json& v, const std::string& path, std::size_t n = std::string::npos);
  // A finite number in `r` (its meaning in `what`, e.g. "a radius (m)"); stores it in *out.
  bool number(const nlohmann::json& v, const std::string& path, const Range& r, double* out = nullptr);
  // An integer in [lo, hi].
  bool integer(const nlohmann::json& v, const std::string& path, double lo, double hi, std::int64_t* out = nullptr);
  bool boolean(const nlohmann::json& v, const std::string& path);
  bool string(const nlohmann::json& v, const std::string& path, std::string* out = nullptr);
  // An array of `n` finite numbers.
  bool vector(const nlohmann::json& v, const std::string& path, std::size_t n = 3);

  static Range any() { return {}; }
  static Range positive() { return {0.0, std::numeric_limits<double>::infinity(), true, false}; }
  static Range nonneg() { return {0.0, std::numeric_limits<double>::infinity(), false, false}; }
  static Range closed(double a, double b) { return {a, b, false, false}; }

 private:
  std::string file_;
  std::vector<Diagnostic> diags_;
  std::size_t beyond_ = 0;
};

}  // namespace grainlab
