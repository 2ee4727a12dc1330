#include "palvol/hal/sync/capture_sync.hpp"

#include <algorithm>
#include <cstdio>
#include <cstring>
#include <limits>
#include <thread>

namespace palvol {

namespace {

// The newest published frame's timestamp; false when the ring is empty.
bool newest_timestamp(const FrameRing& ring, std::int64_t& ts) {
  for (int attempt = 0; attempt < 3; ++attempt) {
    const std::uint64_t n = ring.published();
    if (n == 0) return false;
    if (ring.timestamp(n - 1, ts)) return true;  // else overwritten meanwhile: look again
  }
  return false;
}

// The frame of `ring` nearest to the trigger within the window; kNoFrame when none.
std::uint64_t nearest(const FrameRing& ring, std::int64_t trigger_ns, std::int64_t window_ns, std::int64_t& ts_out) {
  const std::uint64_t end = ring.published();
  const std::uint64_t cap = ring.capacity();
  const std::uint64_t begin = end > cap ? end - cap : 0;
  std::uint64_t best = FrameRing::kNoFrame;
  std::int64_t best_d = std::numeric_limits<std::int64_t>::max();
  for (std::uint64_t seq = begin; seq < end; ++seq) {
    std::int64_t ts = 0;
    if (!ring.timestamp(seq, ts)) continue;  // overwritten while we look: it was the oldest
    const std::int64_t d = ts >= trigger_ns ? ts - trigger_ns : trigger_ns - ts;
    if (d <= window_ns && d < best_d) {
      best_d = d;
      best = seq;
      ts_out = ts;
    }
  }
  return best;
}

}  // namespace

CaptureSync::CaptureSync(std::span<CameraStream* const> streams, CaptureSyncSettings settings) : s_(settings) {
  count_ = static_cast<int>(std::min<std::size_t>(streams.size(), kMaxCameras));
  for (int i = 0; i < count_; ++i) streams_[static_cast<std::size_t>(i)] = streams[static_cast<std::size_t>(i)];
}

SyncResult CaptureSync::select(std::int64_t trigger_ns, std::int64_t window_ns, std::span<FrameBuffer> out) const {
  SyncResult r;
  r.camera_count = count_;
  // Frames carry increasing timestamps, so once a camera has a frame at or after the trigger no
  // later frame can be nearer: that is the moment its choice is known. Until then (and until the
  // deadline) wait, polling the rings every millisecond.
  if (s_.max_wait.count() > 0) {
    const auto deadline = std::chrono::steady_clock::now() + s_.max_wait;
    for (;;) {
      bool settled = true;
      for (int i = 0; i < count_ && settled; ++i) {
        std::int64_t ts = 0;
        if (!newest_timestamp(streams_[static_cast<std::size_t>(i)]->ring(), ts) || ts < trigger_ns) settled = false;
      }
      if (settled || std::chrono::steady_clock::now() >= deadline) break;
      std::this_thread::sleep_for(std::chrono::milliseconds(1));
    }
  }
  std::int64_t lo = std::numeric_limits<std::int64_t>::max(), hi = std::numeric_limits<std::int64_t>::min();
  int chosen = 0;
  for (int i = 0; i < count_; ++i) {
    const auto ui = static_cast<std::size_t>(i);
    const FrameRing& ring = streams_[ui]->ring();
    bool got = false;
    // The chosen frame can be overwritten between the scan and the copy when the ring is small
    // and the camera fast; scan again then, a bounded number of times.
    for (int attempt = 0; attempt < 3 && !got && ui < out.size(); ++attempt) {
      std::int64_t ts = 0;
      const std::uint64_t seq = nearest(ring, trigger_ns, window_ns, ts);
      if (seq == FrameRing::kNoFrame) break;
      if (ring.copy(seq, out[ui])) {
        got = true;
        r.chosen_ns[ui] = ts;
        lo = std::min(lo, ts);
        hi = std::max(hi, ts);
        ++chosen;
      }
    }
    if (!got) r.missing_mask |= 1u << ui;
  }
  r.complete = count_ > 0 && r.missing_mask == 0;
  r.skew_ns = chosen >= 2 ? hi - lo : 0;
  return r;
}

const char* CaptureSync::missing_names(std::uint32_t mask, std::span<char> buf) const {
  if (buf.empty()) return "";
  buf[0] = '\0';
  std::size_t used = 0;
  for (int i = 0; i < count_; ++i) {
    if ((mask & (1u << static_cast<unsigned>(i))) == 0) continue;
    const char* name = streams_[static_cast<std::size_t>(i)]->model().name.c_str();
    const int n = std::snprintf(buf.data() + used, buf.size() - used, "%s%s", used == 0 ? "" : ", ", name);
    if (n < 0) break;
    used = std::min(buf.size() - 1, used + static_cast<std::size_t>(n));
    if (used == buf.size() - 1) break;
  }
  return buf.data();
}

}  // namespace palvol
