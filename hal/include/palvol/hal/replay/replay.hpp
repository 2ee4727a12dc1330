// Recorded captures played back behind the camera interface (docs/hardware.md "Replay"), so the
// daemon and the tools can run a recorded day without the arch. ReplayArch opens a capture
// directory, or a directory of capture directories (played in the order of their names), checks
// that every capture has the same cameras, and hands out one DepthCamera per camera name; the
// cameras advance together: frames of the same time slot come from the same capture.
#pragma once

#include "palvol/base/result.hpp"
#include "palvol/hal/capture.hpp"
#include "palvol/hal/depth_camera.hpp"

#include <atomic>
#include <chrono>
#include <condition_variable>
#include <cstdint>
#include <filesystem>
#include <memory>
#include <mutex>
#include <thread>
#include <vector>

namespace palvol::replay {

struct ReplaySettings {
  std::filesystem::path path;  // a capture directory, or a directory of capture directories
  double rate_fps = 0.0;       // captures per second; 0: the next capture on every grab
  bool loop = true;            // after the last capture start again; false: stop (see finished())
  // Sets whose decoded frames fit in this many bytes are decoded at open; larger ones are
  // decoded one capture ahead by a loader thread into a fixed double buffer.
  std::size_t preload_limit_bytes = std::size_t{256} << 20;
};

class ReplayCamera;

class ReplayArch {
 public:
  // Start-up: lists and checks the captures; errors name the directory or file and the camera.
  [[nodiscard]] static Result<std::unique_ptr<ReplayArch>> open(const ReplaySettings& settings);
  ~ReplayArch();
  ReplayArch(const ReplayArch&) = delete;
  ReplayArch& operator=(const ReplayArch&) = delete;

  // The first capture's cameras and floor (z = 0 when it has no ground_plane): the arch file
  // the daemon would otherwise need.
  [[nodiscard]] const ArchGeometry& geometry() const { return geometry_; }
  [[nodiscard]] std::size_t capture_count() const { return dirs_.size(); }
  [[nodiscard]] bool preloaded() const { return preloaded_; }
  // Bytes of decoded frames held (all captures when preloaded, two when streamed).
  [[nodiscard]] std::size_t frame_bytes() const;
  // One camera per camera name, in the first capture's order; they borrow this ReplayArch.
  [[nodiscard]] std::vector<std::unique_ptr<DepthCamera>> cameras();
  // With loop off: every camera started so far has passed the last capture.
  [[nodiscard]] bool finished() const;

 private:
  friend class ReplayCamera;
  static constexpr std::uint64_t kNone = ~0ull;
  struct Set {
    std::uint64_t slot = kNone;          // streamed: which slot it holds (kNone: free or loading)
    std::uint64_t stamped_slot = kNone;  // rate 0: the slot base_ns belongs to
    std::int64_t base_ns = 0;
    bool failed = false;                  // the capture could not be read (logged)
    std::vector<FrameBuffer> frames;      // per camera
    std::vector<std::int64_t> offset_ns;  // per camera: its timestamp − the capture's
  };

  explicit ReplayArch(const ReplaySettings& s);
  Result<> fill(Set& set, std::size_t capture_index);
  void loader();
  [[nodiscard]] std::uint64_t min_next_locked() const;
  [[nodiscard]] std::uint64_t time_slot(std::int64_t now_ns) const;
  [[nodiscard]] Set* find_locked(std::uint64_t slot);
  [[nodiscard]] bool past_end(std::uint64_t slot) const { return !s_.loop && slot >= dirs_.size(); }
  void camera_started(int index);
  void camera_stopped(int index);
  [[nodiscard]] CameraStatus grab(int index, FrameBuffer& out, std::chrono::milliseconds timeout);

  ReplaySettings s_;
  std::vector<std::filesystem::path> dirs_;
  std::vector<CameraModel> models_;
  ArchGeometry geometry_;
  bool preloaded_ = false;
  std::int64_t period_ns_ = 0;

  mutable std::mutex m_;
  std::condition_variable cv_;
  std::vector<Set> sets_;            // preloaded: one per capture; streamed: two
  std::vector<std::uint64_t> next_;  // per camera: the next slot it will deliver
  std::vector<bool> started_;
  std::int64_t t0_ns_ = 0;  // slot 0 starts here (first camera start)
  bool clock_started_ = false;
  std::int64_t last_base_ns_ = 0;
  bool quit_ = false;
  std::thread loader_;
};

class ReplayCamera final : public DepthCamera {
 public:
  ReplayCamera(ReplayArch& arch, int index) : arch_(arch), index_(index) {}
  ~ReplayCamera() override { stop(); }
  [[nodiscard]] const CameraModel& model() const override { return arch_.models_[static_cast<std::size_t>(index_)]; }
  [[nodiscard]] Result<> start() override;
  void stop() override;
  // The frame of the current slot (rate > 0) or of the next capture (rate 0), timestamped on the
  // monotonic clock. Timeout when the slot's frame is not there within `timeout`, after the end
  // (loop off), or while this camera is a capture ahead of another started one (rate 0).
  // Error when that capture could not be read (logged by the loader; the camera moves on).
  [[nodiscard]] CameraStatus grab(FrameBuffer& out, std::chrono::milliseconds timeout) override;
  [[nodiscard]] CameraHealth health() const override;

 private:
  ReplayArch& arch_;
  int index_;
  bool started_ = false;
  std::atomic<std::uint32_t> frames_{0}, timeouts_{0}, errors_{0};
};

}  // namespace palvol::replay
