// Reading the JSON documents a user hands the program (scripts, sessions, views, device maps and
// configurations): every way such a file can fail to be a JSON document is a UsageError (exit
// code 2) that names the file, never a crash or a runtime failure. Nesting is limited so that
// copying a value or showing it in an error message (both recursive in nlohmann::json) stays
// shallow whatever the file holds.
//
// Threading: any thread.
#pragma once

#include <cstddef>
#include <string>

#include <nlohmann/json.hpp>

namespace sb::app {

// Deepest nesting of arrays and objects accepted (the program's own documents need about 6).
inline constexpr int kMaxJsonDepth = 64;

// The document in `file`. Throws UsageError "<file>: ..." when it is missing, not a regular file,
// unreadable, not valid JSON ("<file>:<line>:<column>: not valid JSON: <why>"), holds a number
// out of a double's range, or nests deeper than kMaxJsonDepth. `what` names the document in the
// message when it cannot be opened ("the script", "the device map").
nlohmann::json read_json_file(const std::string& file, const std::string& what);

// Throws UsageError "<file>: ..." unless `file` names an existing regular file (or what a link
// there points to): for inputs that are not JSON. `what` as above.
void require_input_file(const std::string& file, const std::string& what);

// A value as an error message shows it: compact JSON, at most max_chars characters ("..." at
// the end when cut).
std::string json_excerpt(const nlohmann::json& value, std::size_t max_chars = 60);

}  // namespace sb::app
