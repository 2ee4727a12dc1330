#include "palvol/hal/sync/camera_stream.hpp"

#include "palvol/platform/clock.hpp"
#include "palvol/platform/log.hpp"

#include <pthread.h>
#include <sched.h>

#include <cstring>

namespace palvol {

CameraStream::CameraStream(DepthCamera& camera, CameraStreamSettings settings)
    : camera_(camera), s_(settings), mapper_(settings.clock) {}

CameraStream::~CameraStream() { stop(); }

Result<> CameraStream::start() {
  if (thread_.joinable()) return fail("camera stream '" + camera_.model().name + "': already started");
  PALVOL_CHECK(ring_.configure(camera_.model(), s_.ring_slots));
  if (s_.grab_timeout <= std::chrono::milliseconds(0))
    return fail("camera stream '" + camera_.model().name + "': grab_timeout must be > 0 ms (it bounds stop())");
  auto started = camera_.start();
  if (!started) return fail("camera '" + camera_.model().name + "': " + started.error().message);
  mapper_.reset();
  stop_.store(false);
  exited_.store(false);
  status_.store(CameraStatus::Timeout);
  thread_ = std::thread([this] { run(); });
  return {};
}

void CameraStream::stop() {
  if (!thread_.joinable()) return;
  {
    std::lock_guard lock(wake_mutex_);
    stop_.store(true);
  }
  wake_.notify_all();
  // The thread leaves after its current grab, which waits at most grab_timeout. A backend that
  // overstays its timeout is reported; we still join, since the thread uses this object.
  const auto deadline = std::chrono::steady_clock::now() + s_.stop_timeout;
  while (!exited_.load() && std::chrono::steady_clock::now() < deadline)
    std::this_thread::sleep_for(std::chrono::milliseconds(1));
  if (!exited_.load())
    log(LogCategory::Camera, LogLevel::Error, "%s: streaming thread did not stop within %lld ms (grab overstays its timeout)",
        camera_.model().name.c_str(), static_cast<long long>(s_.stop_timeout.count()));
  thread_.join();
  camera_.stop();
}

CameraStreamCounters CameraStream::counters() const {
  CameraStreamCounters c;
  c.frames = frames_.load(std::memory_order_relaxed);
  c.timeouts = timeouts_.load(std::memory_order_relaxed);
  c.disconnects = disconnects_.load(std::memory_order_relaxed);
  c.errors = errors_.load(std::memory_order_relaxed);
  c.last_timestamp_ns = last_ts_.load(std::memory_order_relaxed);
  return c;
}

void CameraStream::apply_realtime() {
  const char* name = camera_.model().name.c_str();
  if (s_.sched_fifo_priority > 0) {
    sched_param p{};
    p.sched_priority = s_.sched_fifo_priority;
    if (const int rc = pthread_setschedparam(pthread_self(), SCHED_FIFO, &p); rc != 0) {
      realtime_ok_.store(false);
      log(LogCategory::Camera, LogLevel::Warning,
          "%s: SCHED_FIFO priority %d not set: %s (rtprio limit too low; under systemd: the realtime.conf drop-in)", name,
          s_.sched_fifo_priority, std::strerror(rc));
    }
  }
  if (s_.cpu >= 0) {
    cpu_set_t set;
    CPU_ZERO(&set);
    CPU_SET(static_cast<std::size_t>(s_.cpu), &set);
    if (const int rc = pthread_setaffinity_np(pthread_self(), sizeof set, &set); rc != 0) {
      realtime_ok_.store(false);
      log(LogCategory::Camera, LogLevel::Warning, "%s: affinity to CPU %d not set: %s", name, s_.cpu, std::strerror(rc));
    }
  }
}

void CameraStream::idle(std::chrono::milliseconds d) {
  std::unique_lock lock(wake_mutex_);
  wake_.wait_for(lock, d, [this] { return stop_.load(); });
}

void CameraStream::run() {
  apply_realtime();
  const char* name = camera_.model().name.c_str();
  CameraStatus previous = CameraStatus::Ok;
  while (!stop_.load(std::memory_order_relaxed)) {
    FrameBuffer& buf = ring_.write_buffer();
    const CameraStatus st = camera_.grab(buf, s_.grab_timeout);
    const std::int64_t arrival = monotonic_ns();
    switch (st) {
      case CameraStatus::Ok:
        buf.timestamp_ns = mapper_.map(buf.timestamp_ns, arrival);
        last_ts_.store(buf.timestamp_ns, std::memory_order_relaxed);
        ring_.publish();
        frames_.fetch_add(1, std::memory_order_relaxed);
        break;
      case CameraStatus::Timeout: timeouts_.fetch_add(1, std::memory_order_relaxed); break;
      case CameraStatus::Disconnected: disconnects_.fetch_add(1, std::memory_order_relaxed); break;
      case CameraStatus::Error: errors_.fetch_add(1, std::memory_order_relaxed); break;
    }
    status_.store(st, std::memory_order_relaxed);
    // Log state changes only. A timeout after frames is worth a line; repeated ones are counted.
    if (st != previous && st != CameraStatus::Ok)
      log(LogCategory::Camera, LogLevel::Warning, "%s: %s", name, camera_status_name(st));
    else if (st == CameraStatus::Ok && previous != CameraStatus::Ok && frames_.load() > 1)
      log(LogCategory::Camera, LogLevel::Info, "%s: frames again", name);
    previous = st;
    // A backend that fails at once must not make this a busy loop: wait a timeout's length
    // (the backend reopens the device on its own), still stoppable at once.
    if (st == CameraStatus::Disconnected || st == CameraStatus::Error) idle(s_.grab_timeout);
  }
  exited_.store(true);
}

}  // namespace palvol
