// The one clock every timestamp in palvol is brought onto: CLOCK_MONOTONIC in nanoseconds (the
// clock V4L2 stamps buffers with, and the one libgpiod v1 line events use since Linux 5.7).
#pragma once

#include <cstdint>
#include <ctime>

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

}  // namespace palvol
