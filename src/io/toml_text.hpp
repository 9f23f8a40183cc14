#pragma once
// Every TOML text grainlab reads (scenarios, --set values, sweep and calibration files) is parsed
// here: its size and nesting are checked before toml++ sees it, and a syntax error becomes an
// InputError with the file, line and column.
//
// Why the limits: toml++ builds, copies and destroys a table by recursion, one stack frame per
// level, so a key of tens of thousands of dotted parts (`a.a.a...`) or a header of as many
// overflows the stack before any of grainlab's checks. toml++ caps the nesting of arrays and
// inline tables (256); nothing caps the parts of a dotted key. The scan below bounds both with
// limits no scenario comes near, so that the deepest table toml++ can build is a few thousand
// levels (kTomlMaxNesting x kTomlMaxKeyParts), a fraction of the smallest thread stack grainlab
// parses on.
#include <toml++/toml.h>

#include <string>
#include <string_view>

namespace grainlab {

inline constexpr std::size_t kTomlMaxBytes = std::size_t{16} << 20;  // 16 MiB
inline constexpr int kTomlMaxKeyParts = 32;                          // parts of one dotted key
inline constexpr int kTomlMaxNesting = 32;                           // brackets and braces open at once

// InputError (file, line, what is allowed) when `text` exceeds a limit above. The scan knows
// TOML's strings (basic, literal, multi-line) and comments, and counts the dots of every run
// of key characters (bare-key characters, quoted strings, blanks and dots): a dotted key is one
// such run, so its parts are bounded even in a file that toml++ would reject further on.
void check_toml_limits(std::string_view text, const std::string& name);

// check_toml_limits, then toml::parse; a syntax error is an InputError with line and column.
toml::table parse_toml_text(const std::string& text, const std::string& name);

// Reads a whole file for parsing: InputError when it is missing, unreadable, a directory, or
// larger than kTomlMaxBytes (`what` names the kind of file in the message: "scenario file").
std::string read_toml_file(const std::string& path, const std::string& what);

}  // namespace grainlab
