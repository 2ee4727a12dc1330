// One thread per camera that grabs continuously into a FrameRing, so that frames are there to be
// matched with a trigger afterwards (docs/hardware.md "Synchronised capture"). The thread calls
// DepthCamera::grab with a bounded timeout, maps the frame's timestamp onto the monotonic clock
// and publishes it; it keeps the camera's last status and counters for the daemon's health view.
#pragma once

#include "palvol/base/result.hpp"
#include "palvol/hal/depth_camera.hpp"
#include "palvol/hal/frame_ring.hpp"
#include "palvol/hal/sync/clock_mapper.hpp"

#include <atomic>
#include <chrono>
#include <condition_variable>
#include <cstdint>
#include <mutex>
#include <thread>

namespace palvol {

struct CameraStreamSettings {
  std::size_t ring_slots = 8;                    // frames kept (2 ... FrameRing::kMaxSlots)
  std::chrono::milliseconds grab_timeout{100};   // each grab waits at most this; also stop()'s step
  std::chrono::milliseconds stop_timeout{1000};  // stop() reports a thread slower than this
  ClockMapperSettings clock{DeviceClock::Monotonic};
  int sched_fifo_priority = 0;  // 1 ... 99: SCHED_FIFO at this priority; 0: leave the default policy
  int cpu = -1;                 // pin the thread to this CPU; -1: any
};

struct CameraStreamCounters {
  std::uint64_t frames = 0;
  std::uint64_t timeouts = 0;
  std::uint64_t disconnects = 0;  // grabs that reported Disconnected
  std::uint64_t errors = 0;
  std::int64_t last_timestamp_ns = 0;
};

class CameraStream {
 public:
  CameraStream(DepthCamera& camera, CameraStreamSettings settings);
  ~CameraStream();
  CameraStream(const CameraStream&) = delete;
  CameraStream& operator=(const CameraStream&) = delete;

  // Sizes the ring, starts the camera and the thread. The real-time knobs are applied by the
  // thread; a failure to apply them is logged and kept (realtime_applied()), not fatal.
  [[nodiscard]] Result<> start();
  // Stops the thread (it notices within one grab timeout), joins it, stops the camera.
  void stop();

  [[nodiscard]] const FrameRing& ring() const { return ring_; }
  [[nodiscard]] const CameraModel& model() const { return camera_.model(); }
  [[nodiscard]] CameraStatus status() const { return status_.load(std::memory_order_relaxed); }
  [[nodiscard]] CameraStreamCounters counters() const;
  // False when SCHED_FIFO or the CPU affinity was asked for and could not be set.
  [[nodiscard]] bool realtime_applied() const { return realtime_ok_.load(); }
  [[nodiscard]] bool running() const { return thread_.joinable(); }

 private:
  void run();
  void apply_realtime();
  void idle(std::chrono::milliseconds d);

  DepthCamera& camera_;
  CameraStreamSettings s_;
  FrameRing ring_;
  ClockMapper mapper_;
  std::thread thread_;
  std::atomic<bool> stop_{false};
  std::atomic<bool> exited_{false};
  std::mutex wake_mutex_;
  std::condition_variable wake_;
  std::atomic<CameraStatus> status_{CameraStatus::Timeout};
  std::atomic<bool> realtime_ok_{true};
  std::atomic<std::uint64_t> frames_{0}, timeouts_{0}, disconnects_{0}, errors_{0};
  std::atomic<std::int64_t> last_ts_{0};
};

}  // namespace palvol
