// How a number is shown in a message: the shortest form that still shows it (std::to_string
// prints 1e-12 as 0.000000 and 1e308 with 309 digits).
//
// Threading: a pure function.
#pragma once

#include <cstdio>
#include <string>

namespace sb::modeling {

inline std::string shown(double v) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.6g", v);
  return buf;
}

}  // namespace sb::modeling
