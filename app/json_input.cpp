#include "app/json_input.h"

#include <algorithm>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <system_error>

#include "app/command.h"

namespace sb::app {

namespace {

// "LINE:COLUMN" (both from 1, the column in bytes) of byte `offset` of text.
std::string where(const std::string& text, std::size_t offset) {
  offset = std::min(offset, text.size());
  std::size_t line = 1;
  std::size_t line_start = 0;
  for (std::size_t i = 0; i < offset; ++i) {
    if (text[i] == '\n') {
      ++line;
      line_start = i + 1;
    }
  }
  return std::to_string(line) + ":" + std::to_string(offset - line_start + 1);
}

// nlohmann's message without its "[json.exception.name.id] " tag and "parse error at line L,
// column C: " (the position is given apart).
std::string after_prefix(const std::string& message) {
  std::string s = message;
  if (!s.empty() && s.front() == '[') {
    const auto close = s.find("] ");
    if (close != std::string::npos) {
      s = s.substr(close + 2);
    }
  }
  if (s.rfind("parse error", 0) == 0) {
    const auto colon = s.find(": ");
    if (colon != std::string::npos) {
      s = s.substr(colon + 2);
    }
  }
  // The bytes it quotes from the file ("last read: ...") as \xNN where they are not printable
  // ASCII, so that a damaged file does not garble the terminal.
  std::string out;
  for (const char c : s) {
    const auto u = static_cast<unsigned char>(c);
    if (u >= 0x20 && u < 0x7f) {
      out += c;
    } else {
      static constexpr char kHex[] = "0123456789abcdef";
      out += "\\x";
      out += kHex[u >> 4];
      out += kHex[u & 15u];
    }
  }
  return out;
}

}  // namespace

void require_input_file(const std::string& file, const std::string& what) {
  std::error_code ec;
  const auto status = std::filesystem::status(file, ec);
  if (ec || !std::filesystem::exists(status)) {
    throw UsageError(file + ": no such file; expected " + what);
  }
  if (std::filesystem::is_directory(status)) {
    throw UsageError(file + ": is a folder, not a file; expected " + what);
  }
  if (!std::filesystem::is_regular_file(status)) {
    throw UsageError(file + ": not a regular file; expected " + what);
  }
}

nlohmann::json read_json_file(const std::string& file, const std::string& what) {
  require_input_file(file, what);
  std::ifstream in(file, std::ios::binary);
  if (!in) {
    throw UsageError(file + ": cannot be read; expected " + what);
  }
  const std::string text{std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>()};
  if (in.bad()) {
    throw UsageError(file + ": cannot be read; expected " + what);
  }
  const auto depth_limit = [&](int depth, nlohmann::json::parse_event_t, nlohmann::json&) {
    if (depth > kMaxJsonDepth) {
      throw UsageError(file + ": arrays and objects nested deeper than " +
                       std::to_string(kMaxJsonDepth) + " levels; expected " + what);
    }
    return true;
  };
  if (text.find_first_not_of(" \t\r\n") == std::string::npos) {
    throw UsageError(file + ": " + (text.empty() ? "empty" : "only white space") + "; expected " +
                     what + ", a JSON document");
  }
  try {
    return nlohmann::json::parse(text, depth_limit);
  } catch (const nlohmann::json::parse_error& e) {
    // nlohmann's text is "[json.exception.parse_error.101] parse error at line L, column C:
    // <reason>"; the position goes where a compiler puts it, the reason stays.
    throw UsageError(file + ":" + where(text, e.byte > 0 ? e.byte - 1 : 0) +
                     ": not valid JSON: " + after_prefix(e.what()));
  } catch (const nlohmann::json::out_of_range& e) {
    // "number overflow parsing '1e999'": find the number for its position.
    const std::string message = e.what();
    const auto q0 = message.find('\'');
    const auto q1 = q0 == std::string::npos ? q0 : message.find('\'', q0 + 1);
    if (q1 == std::string::npos) {
      throw UsageError(file + ": " + after_prefix(message));
    }
    const std::string number = message.substr(q0 + 1, q1 - q0 - 1);
    const auto pos = text.find(number);
    throw UsageError(file + (pos == std::string::npos ? "" : ":" + where(text, pos)) +
                     ": the number " + number + " is beyond a double's range (about 1.8e308)");
  } catch (const nlohmann::json::exception& e) {
    throw UsageError(file + ": not valid JSON: " + after_prefix(e.what()));
  }
}

std::string json_excerpt(const nlohmann::json& value, std::size_t max_chars) {
  std::string s = value.dump(-1, ' ', false, nlohmann::json::error_handler_t::replace);
  if (s.size() > max_chars) {
    s = s.substr(0, max_chars > 3 ? max_chars - 3 : 0) + "...";
  }
  return s;
}

}  // namespace sb::app
