// Numeric checks for the command line's options. CLI11's Range, PositiveNumber and
// NonNegativeNumber let NaN through (every comparison with it is false) and print their bounds
// with std::to_string (309 digits for the largest double); these refuse NaN and infinities and
// print bounds as %g.
//
// Threading: the main thread (command-line set-up).
#pragma once

#include <string>

#include <CLI/CLI.hpp>

namespace sb::app {

// A finite number within [lo, hi].
CLI::Validator finite_range(double lo, double hi);
// A finite number > 0, >= 0.
CLI::Validator finite_positive();
CLI::Validator finite_non_negative();

// Refuses a value that is, or whose items separated by ',', ';' or ':' are, a number that is not
// finite ("nan", "inf", "1e999"); anything else passes (paths, names, lists of finite numbers).
// main() adds it to every option of every subcommand, so that no option takes NaN for "not
// given" or carries an infinity into a computation.
CLI::Validator no_non_finite_numbers();

// An output file's path, checked before any work: its folder must exist and the path must not be
// a folder. Throws UsageError (exit code 2) naming the option and the path otherwise, so that a
// command neither computes for minutes to fail at the end nor writes one of its outputs and then
// fails on the next.
void require_output_path(const std::string& option, const std::string& path);

// Throws UsageError unless path ends in ".png" (any case): an image named .jpg or .bmp would
// still be a PNG, under a name that says otherwise.
void require_png_name(const std::string& option, const std::string& path);

}  // namespace sb::app
