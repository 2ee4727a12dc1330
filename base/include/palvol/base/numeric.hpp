// Small numeric vocabulary shared by every floor: the one NaN, the one median (and quantile), the
// one way a number is written into a message or a file. Header-only, no OS call; nothing here
// allocates except median(), which works on the copy its caller hands it.
#pragma once

#include <algorithm>
#include <cstdio>
#include <limits>
#include <span>
#include <string>
#include <vector>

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

// The same for samples the caller keeps in their order: median_inplace() on a copy.
template <typename T>
[[nodiscard]] T median(std::vector<T> v) {
  return median_inplace(std::span<T>(v));
}

// The sample of 0-based rank floor(q · n), at most n - 1, reordering `v` in place: for q = 0.01
// and 0.99 the ends of a display range that ignores the extreme 1 % on each side. (For q = 0.5
// and an even count that is the upper middle value; median_inplace() averages the two.) 0 for an
// empty span; q is clamped to [0, 1].
template <typename T>
[[nodiscard]] T quantile_inplace(std::span<T> v, double q) {
  if (v.empty()) return T{};
  const double rank = std::clamp(q, 0.0, 1.0) * static_cast<double>(v.size());
  const std::size_t k = std::min(v.size() - 1, static_cast<std::size_t>(rank));
  std::nth_element(v.begin(), v.begin() + static_cast<std::ptrdiff_t>(k), v.end());
  return v[k];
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
