// A depth camera that streams 16-bit depth over V4L2 (UVC depth cameras: Z16 or Y16), behind
// the DepthCamera interface. Raw ioctls on the node, mmap'ed buffers. Not libv4l2: it converts
// nothing we need, and it calls syscall() directly, past the libc boundary the tests emulate.
// docs/hardware.md, "V4L2 depth cameras".
#pragma once

#include "palvol/hal/depth_camera.hpp"
#include "palvol/hal/device_locator.hpp"
#include "palvol/platform/unique_fd.hpp"

#include <array>
#include <atomic>
#include <chrono>
#include <cstddef>
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

namespace palvol {

// Buffers are mmaps of the driver's memory; their table is fixed so that a reopen after a
// hot-plug allocates nothing.
inline constexpr int kV4l2MaxBuffers = 8;

struct V4l2CameraSettings {
  // Name, technology, pose; the intrinsics (and so the width x height asked of the driver) come
  // from the arch config or the calibration file.
  CameraModel model;
  // Depth formats in order of preference, by FourCC name: "Z16" (mm) and "Y16" (depth_units_mm).
  std::vector<std::string> formats = {"Z16", "Y16"};
  int fps = 30;                                     // asked with VIDIOC_S_PARM; a driver that refuses keeps its own
  int buffers = 4;                                  // driver buffers, 1..kV4l2MaxBuffers
  double depth_units_mm = 1.0;                      // a Y16 value times this = mm (Z16 is mm as it is)
  std::chrono::milliseconds reopen_interval{1000};  // at most one reopen attempt per interval
  int stalls_before_reset = 5;                      // consecutive timeouts while streaming before a device reset
};

class V4l2DepthCamera final : public DepthCamera {
 public:
  // `locator` is borrowed; it is asked for the node at start() and at each reopen.
  V4l2DepthCamera(V4l2CameraSettings settings, DeviceLocator& locator);
  ~V4l2DepthCamera() override;
  V4l2DepthCamera(const V4l2DepthCamera&) = delete;
  V4l2DepthCamera& operator=(const V4l2DepthCamera&) = delete;

  [[nodiscard]] const CameraModel& model() const override { return settings_.model; }
  // Checks the settings, finds the node, negotiates (capabilities, format, size, rate, buffers)
  // and starts streaming. The error names the node and what it offers or returned.
  [[nodiscard]] Result<> start() override;
  void stop() override;
  // Ok, Timeout (nothing within `timeout`), Disconnected (gone; reopened later, at most once per
  // reopen_interval, waiting at most `timeout` meanwhile), Error (a bad buffer or `out` not sized
  // for model()). Never allocates, never throws.
  [[nodiscard]] CameraStatus grab(FrameBuffer& out, std::chrono::milliseconds timeout) override;
  [[nodiscard]] CameraHealth health() const override;

  // What was negotiated (0 / "" when not streaming): for logs and `palvol devices`.
  [[nodiscard]] std::uint32_t pixel_format() const { return fd_ ? pixel_format_ : 0; }
  [[nodiscard]] const char* node() const { return fd_ ? node_ : ""; }

 private:
  enum class Open : std::uint8_t { Ok, NotAttached, Failed };
  struct Mapping {
    void* data = nullptr;
    std::size_t length = 0;
  };

  Open open_device();  // fills why_ on failure; allocation-free
  void close_device();
  void lose_device(const char* what, int err);  // disconnect: close, count, log once
  bool try_reopen(std::int64_t now_ns);
  void copy_frame(const std::uint8_t* src, FrameBuffer& out) const;

  V4l2CameraSettings settings_;
  DeviceLocator& locator_;
  std::array<std::uint32_t, 8> wanted_{};  // settings_.formats as FourCCs
  int wanted_count_ = 0;

  bool started_ = false;
  UniqueFd fd_;
  char node_[128]{};
  char why_[384]{};  // the last open failure, for start()'s error and the reopen log
  std::uint32_t pixel_format_ = 0;
  std::uint32_t bytes_per_line_ = 0;
  std::array<Mapping, kV4l2MaxBuffers> mappings_{};
  int buffer_count_ = 0;

  std::int64_t next_reopen_ns_ = 0;
  int consecutive_stalls_ = 0;
  bool logged_reopen_failure_ = false;
  bool logged_grab_error_ = false;

  std::atomic<std::uint32_t> frames_{0}, timeouts_{0}, disconnects_{0}, reconnects_{0}, resets_{0}, errors_{0};
};

[[nodiscard]] std::unique_ptr<DepthCamera> make_v4l2_camera(V4l2CameraSettings settings, DeviceLocator& locator);

// "Z16" -> V4L2_PIX_FMT_Z16, "Y16" -> V4L2_PIX_FMT_Y16; 0 for a name this backend cannot read.
[[nodiscard]] std::uint32_t v4l2_depth_format(const std::string& name);

}  // namespace palvol
