#include "palvol/hal/sync/clock_mapper.hpp"

#include "palvol/platform/clock.hpp"

#include <algorithm>
#include <cmath>

namespace palvol {

ClockMapper::ClockMapper(ClockMapperSettings settings) : s_(settings) {
  s_.buckets = std::clamp<std::size_t>(s_.buckets, 1, kMaxBuckets);
  if (s_.bucket_ns <= 0) s_.bucket_ns = 1'000'000'000;
}

void ClockMapper::reset() {
  head_ = 0;
  count_ = 0;
  last_device_ns_ = 0;
  ref_ns_ = 0;
  base_ = 0.0;
  slope_ = 0.0;
}

std::int64_t ClockMapper::map(std::int64_t device_ns, std::int64_t arrival_monotonic_ns) {
  switch (s_.clock) {
    case DeviceClock::Monotonic: return device_ns;
    case DeviceClock::Realtime: return device_ns + (monotonic_ns() - realtime_ns());
    case DeviceClock::Device: break;
  }
  if (count_ > 0 && device_ns < last_device_ns_) reset();  // the device restarted its clock
  last_device_ns_ = device_ns;
  const std::int64_t offset = arrival_monotonic_ns - device_ns;
  Bucket* newest = count_ > 0 ? &ring_[head_] : nullptr;
  if (newest != nullptr && device_ns < newest->start_ns + s_.bucket_ns) {
    if (offset < newest->offset_ns) {
      newest->offset_ns = offset;
      newest->device_ns = device_ns;
    }
  } else {
    head_ = count_ == 0 ? 0 : (head_ + 1) % s_.buckets;
    count_ = std::min(count_ + 1, s_.buckets);
    ring_[head_] = Bucket{device_ns, device_ns, offset};
  }
  refit();
  return to_monotonic(device_ns);
}

void ClockMapper::refit() {
  const std::size_t oldest = (head_ + s_.buckets - (count_ - 1)) % s_.buckets;
  if (!s_.drift || count_ < 3) {
    std::int64_t best = ring_[head_].offset_ns;
    for (std::size_t k = 0; k < count_; ++k) best = std::min(best, ring_[(oldest + k) % s_.buckets].offset_ns);
    ref_ns_ = ring_[head_].device_ns;
    base_ = static_cast<double>(best);
    slope_ = 0.0;
    return;
  }
  // Least squares through the minima of the completed buckets (the newest is still filling: its
  // minimum is of few samples and would sit high). Coordinates relative to the oldest bucket's
  // sample and its offset keep the sums well inside a double's precision.
  const std::size_t n = count_ - 1;
  const Bucket& first = ring_[oldest];
  double sx = 0, sy = 0, sxx = 0, sxy = 0;
  for (std::size_t k = 0; k < n; ++k) {
    const Bucket& b = ring_[(oldest + k) % s_.buckets];
    const double x = static_cast<double>(b.device_ns - first.device_ns);
    const double y = static_cast<double>(b.offset_ns - first.offset_ns);
    sx += x;
    sy += y;
    sxx += x * x;
    sxy += x * y;
  }
  const double dn = static_cast<double>(n);
  const double den = dn * sxx - sx * sx;
  const double slope = den > 0 ? (dn * sxy - sx * sy) / den : 0.0;
  ref_ns_ = first.device_ns;
  base_ = static_cast<double>(first.offset_ns) + (sy - slope * sx) / dn;
  slope_ = slope;
}

std::int64_t ClockMapper::offset_ns(std::int64_t device_ns) const {
  if (s_.clock == DeviceClock::Monotonic) return 0;
  if (s_.clock == DeviceClock::Realtime) return monotonic_ns() - realtime_ns();
  const double off = base_ + slope_ * static_cast<double>(device_ns - ref_ns_);
  return static_cast<std::int64_t>(std::llround(off)) - s_.transport_latency_ns;
}

std::int64_t ClockMapper::to_monotonic(std::int64_t device_ns) const { return device_ns + offset_ns(device_ns); }

}  // namespace palvol
