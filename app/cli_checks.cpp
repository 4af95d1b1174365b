#include "app/cli_checks.h"

#include <cctype>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <string>

#include "app/command.h"

namespace sb::app {

namespace {

std::string shown(double x) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%g", x);
  return buf;
}

// The whole of `text` as a number (strtod's grammar: decimal, hexadecimal, nan, inf).
bool as_number(const std::string& text, double& x) {
  if (text.empty()) {
    return false;
  }
  char* end = nullptr;
  x = std::strtod(text.c_str(), &end);
  return end == text.c_str() + text.size();
}

CLI::Validator finite_check(double lo, double hi, const std::string& description) {
  return CLI::Validator(
      [lo, hi, description](std::string& input) {
        double x = 0.0;
        if (!as_number(input, x) || !std::isfinite(x)) {
          return input + " is not a finite number; expected " + description;
        }
        if (!(x >= lo && x <= hi)) {
          return input + " is out of range; expected " + description;
        }
        return std::string();
      },
      description);
}

}  // namespace

CLI::Validator finite_range(double lo, double hi) {
  return finite_check(lo, hi, "a number in [" + shown(lo) + ", " + shown(hi) + "]");
}

CLI::Validator finite_positive() {
  return finite_check(std::nextafter(0.0, 1.0), HUGE_VAL, "a finite number > 0");
}

CLI::Validator finite_non_negative() {
  return finite_check(0.0, HUGE_VAL, "a finite number >= 0");
}

CLI::Validator no_non_finite_numbers() {
  return CLI::Validator(
      [](std::string& input) {
        std::size_t start = 0;
        while (start <= input.size()) {
          const std::size_t end = input.find_first_of(",;:", start);
          std::string item = input.substr(start, end == std::string::npos ? end : end - start);
          const auto first = item.find_first_not_of(" \t");
          const auto last = item.find_last_not_of(" \t");
          item = first == std::string::npos ? std::string() : item.substr(first, last - first + 1);
          double x = 0.0;
          if (as_number(item, x) && !std::isfinite(x)) {
            return item + " is not a finite number; expected finite numbers";
          }
          if (end == std::string::npos) {
            break;
          }
          start = end + 1;
        }
        return std::string();
      },
      "");
}

void require_output_path(const std::string& option, const std::string& path) {
  namespace fs = std::filesystem;
  const fs::path p(path);
  std::error_code ec;
  if (fs::is_directory(p, ec)) {
    throw UsageError(option + " " + path + ": is a folder; expected the path of a file to write");
  }
  const fs::path parent = p.parent_path();
  if (!parent.empty() && !fs::is_directory(parent, ec)) {
    throw UsageError(option + " " + path + ": folder " + parent.string() + " does not exist");
  }
}

void require_png_name(const std::string& option, const std::string& path) {
  std::string ext = std::filesystem::path(path).extension().string();
  for (char& c : ext) {
    c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  }
  if (ext != ".png") {
    throw UsageError(option + " " + path +
                     ": the image is written as PNG; expected a name ending "
                     "in .png");
  }
}

}  // namespace sb::app
