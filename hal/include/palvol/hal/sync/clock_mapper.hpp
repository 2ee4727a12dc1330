// Brings a camera's own timestamps onto CLOCK_MONOTONIC (docs/hardware.md "Synchronised capture").
//
// A frame's arrival time on the monotonic clock is its exposure time plus a transport latency that
// is never negative and jitters (USB scheduling, the driver, our thread waking up). So for each
// frame arrival − device_ts = offset + latency ≥ offset, and the smallest value over a window is
// the best estimate of the offset: it is off by the window's smallest latency only. That floor is
// not observable from timestamps; a known fixed part of it (the frame's transfer time) can be
// given as `transport_latency_ns` and is subtracted.
//
// The window is kept as buckets of `bucket_ns` of device time, each holding its smallest sample:
// fixed memory, and a window of minutes costs a few dozen numbers. Without drift the offset is
// the smallest bucket minimum. With drift on, a line is fitted (least squares) through the bucket
// minima, each a point near the lower envelope, so a device crystal that runs some ppm fast or
// slow is followed instead of smeared into the minimum. A device clock that steps backwards (the
// device restarted) empties the window.
#pragma once

#include <array>
#include <cstddef>
#include <cstdint>

namespace palvol {

enum class DeviceClock : std::uint8_t {
  Monotonic,  // already CLOCK_MONOTONIC (V4L2 with V4L2_BUF_FLAG_TIMESTAMP_MONOTONIC): passed through
  Realtime,   // CLOCK_REALTIME: converted exactly with the current difference of the two clocks
  Device,     // a free-running device clock (µs or ns since the device started): estimated
};

struct ClockMapperSettings {
  DeviceClock clock = DeviceClock::Device;
  std::int64_t bucket_ns = 1'000'000'000;  // device time per bucket of the minimum filter
  std::size_t buckets = 32;                // window = buckets × bucket_ns (1 ... kMaxBuckets)
  bool drift = false;                      // fit offset + drift instead of a constant offset
  std::int64_t transport_latency_ns = 0;   // known fixed part of the arrival latency
};

class ClockMapper {
 public:
  static constexpr std::size_t kMaxBuckets = 256;

  explicit ClockMapper(ClockMapperSettings settings = {});

  // One frame: its device timestamp (ns) and the monotonic time it arrived at; returns the
  // frame's time on the monotonic clock. No allocation, O(buckets).
  [[nodiscard]] std::int64_t map(std::int64_t device_ns, std::int64_t arrival_monotonic_ns);
  // The current estimate applied to a device time (without adding a sample).
  [[nodiscard]] std::int64_t to_monotonic(std::int64_t device_ns) const;

  // monotonic − device at `device_ns`, as estimated now.
  [[nodiscard]] std::int64_t offset_ns(std::int64_t device_ns) const;
  // How fast the device clock runs against the monotonic one, in ppm (> 0: it gains); 0 with
  // drift off or before two buckets are filled.
  [[nodiscard]] double device_drift_ppm() const { return -slope_ * 1e6; }
  void reset();

 private:
  struct Bucket {
    std::int64_t start_ns;   // device time the bucket begins at
    std::int64_t device_ns;  // device time of its smallest sample
    std::int64_t offset_ns;  // arrival − device of that sample
  };
  void refit();

  ClockMapperSettings s_;
  std::array<Bucket, kMaxBuckets> ring_{};
  std::size_t head_ = 0;  // index of the newest bucket
  std::size_t count_ = 0;
  std::int64_t last_device_ns_ = 0;
  // Estimate: offset(d) = base_ + slope_ × (d − ref_ns_).
  std::int64_t ref_ns_ = 0;
  double base_ = 0.0;
  double slope_ = 0.0;
};

}  // namespace palvol
