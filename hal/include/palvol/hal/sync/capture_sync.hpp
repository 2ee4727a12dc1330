// Picks, for a trigger time, one frame per camera from the cameras' rings: per camera the frame
// nearest to the trigger within ±window (docs/hardware.md "Synchronised capture"). A camera with
// no frame in the window makes the capture incomplete; the result names which.
#pragma once

#include "palvol/hal/sync/camera_stream.hpp"
#include "palvol/pipeline/types.hpp"

#include <array>
#include <chrono>
#include <cstdint>
#include <span>

namespace palvol {

struct SyncResult {
  bool complete = false;
  std::uint32_t missing_mask = 0;  // bit i: camera i had no frame within the window
  std::int64_t skew_ns = 0;        // max − min of the chosen timestamps (0 with fewer than two)
  int camera_count = 0;
  std::array<std::int64_t, kMaxCameras> chosen_ns{};  // per camera; 0 when missing
};

struct CaptureSyncSettings {
  // When a camera's newest frame is older than the trigger, a frame nearer to the trigger may still
  // be on its way: wait for one up to this long (all cameras together), then decide with what is
  // there. 0 = never wait (the trigger lies well in the past, e.g. replayed).
  std::chrono::milliseconds max_wait{0};
};

class CaptureSync {
 public:
  // The streams, in the order of the frames select() writes (at most kMaxCameras; the rest are
  // ignored). Borrowed: they outlive this object.
  CaptureSync(std::span<CameraStream* const> streams, CaptureSyncSettings settings = {});

  // For each camera the frame nearest to `trigger_ns` with |t − trigger| ≤ window_ns, copied into
  // out[i] (from make_frame_buffer() of that camera's model). No allocation; waits at most
  // settings.max_wait. A camera whose out[i] is missing or of the wrong size counts as missing.
  [[nodiscard]] SyncResult select(std::int64_t trigger_ns, std::int64_t window_ns, std::span<FrameBuffer> out) const;

  // "left, top" for the cameras in `mask`, into `buf` (cut to fit, always NUL-terminated).
  const char* missing_names(std::uint32_t mask, std::span<char> buf) const;
  [[nodiscard]] int camera_count() const { return count_; }

 private:
  std::array<CameraStream*, kMaxCameras> streams_{};
  int count_ = 0;
  CaptureSyncSettings s_;
};

}  // namespace palvol
