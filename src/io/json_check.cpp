#include "io/json_check.hpp"

#include <fmt/format.h>

#include <cmath>

namespace grainlab {

using nlohmann::json;

namespace {

std::string quoted(const json& v) {
  std::string t = v.dump();
  if (t.size() > 60) t = t.substr(0, 57) + "...";
  return t;
}

}  // namespace

void JsonCheck::error(const std::string& path, const json* value, const std::string& msg) {
  if (diags_.size() >= kMaxDiagnostics) {
    ++beyond_;
    return;
  }
  diags_.push_back(Diagnostic{file_, 0, 0, path, value ? quoted(*value) : std::string(), msg});
}

void JsonCheck::throw_if_any() const {
  if (diags_.empty()) return;
  std::vector<Diagnostic> ds = diags_;
  if (beyond_ > 0) ds.push_back(Diagnostic{file_, 0, 0, "", "", fmt::format("and {} more problem(s) like these", beyond_)});
  throw InputError(std::move(ds));
}

const json* JsonCheck::optional(const json& obj, const std::string& key) {
  if (!obj.is_object()) return nullptr;
  const auto it = obj.find(key);
  return it == obj.end() ? nullptr : &*it;
}

const json* JsonCheck::member(const json& obj, const std::string& path, const std::string& key) {
  const std::string at = path.empty() ? key : path + "." + key;
  if (!obj.is_object()) {
    error(path, &obj, "must be an object");
    return nullptr;
  }
  const json* m = optional(obj, key);
  if (!m) error(at, nullptr, "missing");
  return m;
}

bool JsonCheck::array(const json& v, const std::string& path, std::size_t n) {
  if (!v.is_array()) {
    error(path, &v, n == std::string::npos ? "must be an array" : fmt::format("must be an array of {}", n));
    return false;
  }
  if (n != std::string::npos && v.size() != n) {
    error(path, nullptr, fmt::format("has {} entries; must have {}", v.size(), n));
    return false;
  }
  return true;
}

bool JsonCheck::number(const json& v, const std::string& path, const Range& r, double* out) {
  if (!v.is_number()) {
    error(path, &v, "must be a number" + (r.bounded() ? " in " + r.text() : std::string()));
    return false;
  }
  const double x = v.get<double>();
  if (!std::isfinite(x)) {
    error(path, &v, "must be finite");
    return false;
  }
  if (!r.contains(x)) {
    error(path, &v, "out of range; allowed " + r.text());
    return false;
  }
  if (out) *out = x;
  return true;
}

bool JsonCheck::integer(const json& v, const std::string& path, double lo, double hi, std::int64_t* out) {
  if (!v.is_number_integer()) {
    error(path, &v, fmt::format("must be an integer in [{:.0f}, {:.0f}]", lo, hi));
    return false;
  }
  const double x = v.is_number_unsigned() ? static_cast<double>(v.get<std::uint64_t>()) : static_cast<double>(v.get<std::int64_t>());
  if (x < lo || x > hi) {
    error(path, &v, fmt::format("out of range; allowed [{:.0f}, {:.0f}]", lo, hi));
    return false;
  }
  if (out) *out = static_cast<std::int64_t>(x);
  return true;
}

bool JsonCheck::boolean(const json& v, const std::string& path) {
  if (v.is_boolean()) return true;
  error(path, &v, "must be true or false");
  return false;
}

bool JsonCheck::string(const json& v, const std::string& path, std::string* out) {
  if (!v.is_string()) {
    error(path, &v, "must be a string");
    return false;
  }
  if (out) *out = v.get<std::string>();
  return true;
}

bool JsonCheck::vector(const json& v, const std::string& path, std::size_t n) {
  if (!v.is_array() || v.size() != n) {
    error(path, &v, fmt::format("must be an array of {} numbers", n));
    return false;
  }
  for (std::size_t k = 0; k < n; ++k)
    if (!v[k].is_number() || !std::isfinite(v[k].get<double>())) {
      error(path, &v, fmt::format("must be an array of {} finite numbers (entry {} is not)", n, k));
      return false;
    }
  return true;
}

}  // namespace grainlab
