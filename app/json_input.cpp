#include "app/json_input.h"

#include <filesystem>
#include <fstream>
#include <iterator>
#include <system_error>

#include "app/command.h"

namespace sb::app {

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
  try {
    return nlohmann::json::parse(text, depth_limit);
  } catch (const nlohmann::json::out_of_range& e) {
    throw UsageError(file + ": a number out of range (" + e.what() + ")");
  } catch (const nlohmann::json::exception& e) {
    throw UsageError(file + ": not valid JSON: " + e.what());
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
