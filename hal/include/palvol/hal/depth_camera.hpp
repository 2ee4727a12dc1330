// The interface every depth camera backend implements: the simulated camera (hal/sim), V4L2
// (hal/v4l2), OpenNI2 (hal/openni2) and replayed captures (hal/replay). Two phases: start() may
// allocate and fail loudly; grab() then copies a frame into a buffer sized at start-up, waits at
// most its timeout, never allocates or throws.
#pragma once

#include "palvol/base/result.hpp"
#include "palvol/hal/capture.hpp"
#include "palvol/hal/device_locator.hpp"
#include "palvol/pipeline/types.hpp"

#include <chrono>
#include <cstdint>
#include <vector>

namespace palvol {

enum class CameraStatus : std::uint8_t {
  Ok,
  Timeout,       // no new frame within the timeout
  Disconnected,  // the device went away; the backend tries to reopen it
  Error,         // anything else; the backend logged why, once
};
[[nodiscard]] const char* camera_status_name(CameraStatus s);

// One camera's frame, owned. Sized for a camera model by make_frame_buffer(); grab() fills it.
struct FrameBuffer {
  int width = 0, height = 0;
  std::vector<std::uint16_t> depth;      // mm along the optical axis, 0 = no data
  std::vector<Rgb8> color;               // empty when the camera has none
  std::vector<std::uint16_t> intensity;  // empty when the camera has none
  std::int64_t timestamp_ns = 0;         // monotonic clock, nanoseconds
  [[nodiscard]] FrameView view() const;
};
[[nodiscard]] FrameBuffer make_frame_buffer(const CameraModel& model);

// The truth a measurement of a simulated pass is compared with (the scene's load, capture format).
struct GroundTruth {
  Truth truth;
  char scene[96] = {};  // the scene's name or file
};

class DepthCamera {
 public:
  virtual ~DepthCamera() = default;
  // Name, technology, intrinsics, pose and which images the camera delivers.
  [[nodiscard]] virtual const CameraModel& model() const = 0;
  // Opens and starts streaming. Start-up only: may allocate; the error says what failed.
  [[nodiscard]] virtual Result<> start() = 0;
  virtual void stop() = 0;
  // The next frame, copied into `out` (from make_frame_buffer(model())), waiting at most `timeout`.
  [[nodiscard]] virtual CameraStatus grab(FrameBuffer& out, std::chrono::milliseconds timeout) = 0;
  // Frames, timeouts, disconnects, reconnects, resets since start (a snapshot; any thread).
  [[nodiscard]] virtual CameraHealth health() const { return {}; }
  // What stood under the arch when the frame stamped `timestamp_ns` was taken, where the backend
  // knows it (the simulated arch); real cameras know nothing: false.
  [[nodiscard]] virtual bool truth_at(std::int64_t /*timestamp_ns*/, GroundTruth& /*out*/) const { return false; }
};

}  // namespace palvol
