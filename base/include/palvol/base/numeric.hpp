// Small numeric vocabulary shared by every floor: the one NaN, the one median, the one way a
// number is written into a message or a file. Header-only, no OS call, no allocation.
#pragma once

#include <algorithm>
#include <cstdio>
#include <limits>
#include <span>
#include <string>

namespace palvol {

// "No value" for a float measurement (a cell without a point, a speed not measured).
inline constexpr float kNaN = std::numeric_limits<float>::quiet_NaN();

// The median of `v`, reordering it in place (nth_element); the mean of the two middle values for
// an even count; 0 for an empty span.
template <typename T>
[[nodiscard]] T median_inplace(std::span<T> v) {
  if (v.empty()) return T{};
  const std::size_t n = v.size() / 2;
  std::nth_element(v.begin(), v.begin() + static_cast<std::ptrdiff_t>(n), v.end());
  if (v.size() % 2) return v[n];
  const T upper = v[n];
  const T lower = *std::max_element(v.begin(), v.begin() + static_cast<std::ptrdiff_t>(n));
  return static_cast<T>((lower + upper) / 2);
}

// A number as text: `decimals` < 0 gives the shortest form that reads back to within 10
// significant digits ("%.10g"); otherwise fixed-point with that many decimals. Non-finite values
// are "nan", "inf", "-inf".
[[nodiscard]] inline std::string format_number(double v, int decimals = -1) {
  if (v != v) return "nan";
  if (v == std::numeric_limits<double>::infinity()) return "inf";
  if (v == -std::numeric_limits<double>::infinity()) return "-inf";
  char buf[64];
  if (decimals < 0)
    std::snprintf(buf, sizeof buf, "%.10g", v);
  else
    std::snprintf(buf, sizeof buf, "%.*f", std::min(decimals, 17), v);
  return buf;
}

}  // namespace palvol
