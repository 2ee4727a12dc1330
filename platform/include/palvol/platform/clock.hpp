// The one clock every timestamp in palvol is brought onto: CLOCK_MONOTONIC in nanoseconds (the
// clock V4L2 stamps buffers with, and the one libgpiod v1 line events use since Linux 5.7).
#pragma once

#include <cstdint>
#include <ctime>
#include <string>

namespace palvol {

[[nodiscard]] inline std::int64_t monotonic_ns() {
  timespec ts{};
  clock_gettime(CLOCK_MONOTONIC, &ts);
  return static_cast<std::int64_t>(ts.tv_sec) * 1'000'000'000 + ts.tv_nsec;
}

[[nodiscard]] inline std::int64_t realtime_ns() {
  timespec ts{};
  clock_gettime(CLOCK_REALTIME, &ts);
  return static_cast<std::int64_t>(ts.tv_sec) * 1'000'000'000 + ts.tv_nsec;
}

// Unix time in nanoseconds as ISO 8601 UTC to the second ("2026-12-17T18:37:30Z"), for files
// people read.
[[nodiscard]] inline std::string utc_iso8601(std::int64_t unix_ns) {
  const std::time_t t = static_cast<std::time_t>(unix_ns / 1'000'000'000);
  std::tm tm{};
  gmtime_r(&t, &tm);
  char b[32];
  std::strftime(b, sizeof b, "%Y-%m-%dT%H:%M:%SZ", &tm);
  return b;
}

// The wall clock now, as utc_iso8601().
[[nodiscard]] inline std::string utc_now_iso8601() { return utc_iso8601(realtime_ns()); }

}  // namespace palvol
