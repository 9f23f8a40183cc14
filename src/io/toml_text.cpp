#include "io/toml_text.hpp"

#include <fmt/format.h>

#include <filesystem>
#include <fstream>
#include <sstream>

#include "core/error.hpp"

namespace grainlab {

namespace {

bool key_char(unsigned char c) {
  // Bare-key characters, and every byte of a multi-byte character (a superset of what any TOML
  // version allows in a bare key, so the bound holds for a lenient parser too).
  return (c >= 'A' && c <= 'Z') || (c >= 'a' && c <= 'z') || (c >= '0' && c <= '9') || c == '_' || c == '-' || c >= 0x80;
}

[[noreturn]] void refuse(const std::string& name, int line, const std::string& msg) {
  throw InputError(Diagnostic{name, line, 0, "", "", msg});
}

}  // namespace

void check_toml_limits(std::string_view text, const std::string& name) {
  if (text.size() > kTomlMaxBytes)
    refuse(name, 0, fmt::format("is {:.1f} MiB; a TOML file grainlab reads may be at most {} MiB (large particle sets belong "
                                "in a specimen file, docs/lab/specimens.md)",
                                static_cast<double>(text.size()) / (1 << 20), kTomlMaxBytes >> 20));
  const std::size_t n = text.size();
  int line = 1, dots = 0, depth = 0;
  std::size_t i = 0;
  auto at = [&](std::size_t k) -> char { return k < n ? text[k] : '\0'; };
  // Skips a string whose opening quote is at i; leaves i after its closing quote.
  auto skip_string = [&]() {
    const char q = text[i];
    const bool multi = at(i + 1) == q && at(i + 2) == q;
    const bool escapes = q == '"';
    i += multi ? 3 : 1;
    while (i < n) {
      const char c = text[i];
      if (c == '\n') {
        ++line;
        if (!multi) return;  // an unterminated one-line string: toml++ reports it
        ++i;
        continue;
      }
      if (escapes && c == '\\') {
        if (at(i + 1) == '\n') ++line;
        i += 2;
        continue;
      }
      if (c == q) {
        if (!multi) {
          ++i;
          return;
        }
        std::size_t run = 0;
        while (at(i + run) == q) ++run;
        if (run >= 3) {  // the closing delimiter; up to two quotes before it belong to the string
          i += run;
          return;
        }
        i += run;
        continue;
      }
      ++i;
    }
  };
  while (i < n) {
    const unsigned char c = static_cast<unsigned char>(text[i]);
    if (c == '"' || c == '\'') {
      skip_string();  // a quoted key part: the run goes on
      continue;
    }
    if (c == '#') {
      while (i < n && text[i] != '\n') ++i;
      dots = 0;
      continue;
    }
    if (c == '.') {
      if (++dots >= kTomlMaxKeyParts)
        refuse(name, line, fmt::format("a dotted key or table header of more than {} parts; grainlab reads keys of at most {} parts",
                                       kTomlMaxKeyParts, kTomlMaxKeyParts));
    } else if (!(key_char(c) || c == ' ' || c == '\t')) {
      dots = 0;
      if (c == '[' || c == '{') {
        if (++depth > kTomlMaxNesting)
          refuse(name, line, fmt::format("arrays, inline tables and headers nested more than {} deep; grainlab reads at most {}",
                                         kTomlMaxNesting, kTomlMaxNesting));
      } else if ((c == ']' || c == '}') && depth > 0) {
        --depth;
      } else if (c == '\n') {
        ++line;
      }
    }
    ++i;
  }
}

toml::table parse_toml_text(const std::string& text, const std::string& name) {
  check_toml_limits(text, name);
  try {
    return toml::parse(text, name);
  } catch (const toml::parse_error& e) {
    Diagnostic d;
    d.file = name;
    d.line = static_cast<int>(e.source().begin.line);
    d.column = static_cast<int>(e.source().begin.column);
    d.message = fmt::format("not valid TOML: {}", e.description());
    throw InputError(d);
  }
}

std::string read_toml_file(const std::string& path, const std::string& what) {
  namespace fs = std::filesystem;
  std::error_code ec;
  const fs::file_status st = fs::status(path, ec);
  auto refuse_file = [&](const std::string& msg) { throw InputError(Diagnostic{path, 0, 0, "", "", msg}); };
  if (ec || !fs::exists(st)) refuse_file(fmt::format("no such {}", what));
  if (fs::is_directory(st)) refuse_file(fmt::format("is a directory; expected a {} (TOML)", what));
  if (!fs::is_regular_file(st)) refuse_file(fmt::format("is not a regular file; expected a {} (TOML)", what));
  const auto size = fs::file_size(path, ec);
  if (!ec && size > kTomlMaxBytes)
    refuse_file(fmt::format("is {:.1f} MiB; a {} may be at most {} MiB", static_cast<double>(size) / (1 << 20), what,
                            kTomlMaxBytes >> 20));
  std::ifstream in(path, std::ios::binary);
  if (!in) refuse_file("cannot be read (permissions?)");
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

}  // namespace grainlab
