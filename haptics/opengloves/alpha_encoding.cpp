#include "haptics/opengloves/alpha_encoding.h"

#include <algorithm>
#include <cmath>
#include <cstdio>

namespace sb::haptics::opengloves {
namespace {

bool is_key_char(char c) noexcept { return (c >= 'A' && c <= 'Z') || c == '(' || c == ')'; }
bool is_digit(char c) noexcept { return c >= '0' && c <= '9'; }

}  // namespace

const char* decode_status_name(DecodeStatus s) noexcept {
  switch (s) {
    case DecodeStatus::kOk: return "ok";
    case DecodeStatus::kEmpty: return "empty";
    case DecodeStatus::kOutOfRange: return "out_of_range";
    case DecodeStatus::kMalformed: return "malformed";
  }
  return "unknown";
}

DecodeStatus decode_alpha_line(std::string_view line, int max_analog, AlphaInput& out) noexcept {
  out = AlphaInput{};
  const double max = static_cast<double>(max_analog);
  int keys = 0;
  std::size_t i = 0;
  while (i < line.size()) {
    if (!is_key_char(line[i]) || line[i] == ')') {
      ++i;  // garbage between keys is skipped
      continue;
    }
    char key[8] = {};
    std::size_t key_len = 0;
    if (line[i] == '(') {
      ++i;
      while (i < line.size() && line[i] >= 'A' && line[i] <= 'Z' && key_len < 3) {
        key[key_len++] = line[i++];
      }
      if (i >= line.size() || line[i] != ')') {
        return DecodeStatus::kMalformed;
      }
      ++i;
    } else {
      key[key_len++] = line[i++];
    }
    long value = -1;
    std::size_t digits = 0;
    while (i < line.size() && is_digit(line[i])) {
      if (++digits > 6) {
        return DecodeStatus::kMalformed;
      }
      value = (value < 0 ? 0 : value * 10) + (line[i] - '0');
      ++i;
    }
    ++keys;
    const bool has_value = value >= 0;
    if (has_value && value > max_analog) {
      return DecodeStatus::kOutOfRange;
    }
    const double v = has_value ? static_cast<double>(value) / max : 0.0;
    if (key_len == 1) {
      const char k = key[0];
      if (k >= 'A' && k <= 'E') {
        if (!has_value) {
          return DecodeStatus::kMalformed;
        }
        const int f = k - 'A';
        out.has_curl[f] = true;
        out.curl[f] = v;
        out.curl_raw[f] = static_cast<int>(value);
      } else if (k == 'F' || k == 'G') {
        const double axis = has_value ? 2.0 * v - 1.0 : 0.0;
        (k == 'F' ? out.joy_x : out.joy_y) = axis;
      } else if (k == 'P') {
        out.trigger = v;
      } else if (k >= 'H' && k <= 'O') {
        out.buttons |= 1U << (k - 'H');
      } else {
        ++out.unknown_keys;
      }
    } else if (key_len == 2 && key[1] == 'B' && key[0] >= 'A' && key[0] <= 'E' && has_value) {
      const int f = key[0] - 'A';
      out.has_splay[f] = true;
      out.splay[f] = 2.0 * v - 1.0;
      out.splay_raw[f] = static_cast<int>(value);
    } else if (key_len == 3 && key[1] == 'A' && key[0] >= 'A' && key[0] <= 'E' && key[2] >= 'A' &&
               key[2] <= 'D' && has_value) {
      out.has_joint[key[0] - 'A'][key[2] - 'A'] = true;
      out.joint[key[0] - 'A'][key[2] - 'A'] = v;
    } else {
      ++out.unknown_keys;
    }
  }
  return keys == 0 ? DecodeStatus::kEmpty : DecodeStatus::kOk;
}

std::size_t encode_force_feedback(const std::array<double, 5>& fraction, char* buffer,
                                  std::size_t size) noexcept {
  int v[5];
  for (int f = 0; f < 5; ++f) {
    const double x = std::isfinite(fraction[f]) ? std::clamp(fraction[f], 0.0, 1.0) : 0.0;
    v[f] = static_cast<int>(std::lround(x * kMaxForceFeedback));
  }
  const int n = std::snprintf(buffer, size, "A%dB%dC%dD%dE%d\n", v[0], v[1], v[2], v[3], v[4]);
  return n > 0 ? std::min(static_cast<std::size_t>(n), size) : 0;
}

}  // namespace sb::haptics::opengloves
