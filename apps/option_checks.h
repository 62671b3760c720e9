#pragma once
// CLI11 validators for numeric options: the value must parse completely, be finite and lie in
// the range the next stage can represent. CLI11's own Range lets NaN through and lets
// unsigned options wrap ("-1" as 2^64 - 1), so these parse the text themselves.

#include <charconv>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <string>

#include <CLI/CLI.hpp>

#include "treekit/tree/errors.h"

namespace treekit::cli {

inline std::string check_number_text(double v) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.9g", v);
  return buf;
}

// A finite number in [lo, hi]; with `open_low`, in (lo, hi].
inline CLI::Validator finite_in(double lo, double hi, bool open_low = false) {
  const std::string range = (open_low ? "(" : "[") + check_number_text(lo) + ", " + check_number_text(hi) + "]";
  return CLI::Validator(
      [lo, hi, open_low, range](std::string& input) -> std::string {
        double v = 0.0;
        const char* begin = input.data();
        const char* end = input.data() + input.size();
        if (begin != end && *begin == '+') ++begin;
        const auto [stop, ec] = std::from_chars(begin, end, v);
        if (ec != std::errc() || stop != end || begin == end || !std::isfinite(v))
          return "'" + printable(input, 40) + "' is not a finite number";
        if (v < lo || v > hi || (open_low && v == lo)) return "'" + printable(input, 40) + "' is outside " + range;
        return {};
      },
      "in " + range);
}

// A whole number of type T in [lo, hi]: no wrap-around ("-1" for an unsigned option is
// refused, not wrapped), no silent truncation.
template <class T>
CLI::Validator whole_number_in(T lo, T hi) {
  const std::string range = "[" + std::to_string(lo) + ", " + std::to_string(hi) + "]";
  return CLI::Validator(
      [lo, hi, range](std::string& input) -> std::string {
        T v = 0;
        const char* begin = input.data();
        const char* end = input.data() + input.size();
        if (begin != end && *begin == '+') ++begin;
        const auto [stop, ec] = std::from_chars(begin, end, v);
        if (ec == std::errc::result_out_of_range) return "'" + printable(input, 40) + "' is outside " + range;
        if (ec != std::errc() || stop != end || begin == end)
          return "'" + printable(input, 40) + "' is not a whole number " + range;
        if (v < lo || v > hi) return "'" + printable(input, 40) + "' is outside " + range;
        return {};
      },
      "integer in " + range);
}

inline CLI::Validator integer_in(std::int64_t lo, std::int64_t hi) { return whole_number_in<std::int64_t>(lo, hi); }
inline CLI::Validator unsigned_in(std::uint64_t hi) { return whole_number_in<std::uint64_t>(0, hi); }

}  // namespace treekit::cli
