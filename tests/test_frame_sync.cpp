// Synchronised capture (hal/sync): the frame ring keeps the newest N and never hands out a torn
// frame, the clock mapper recovers a known offset and drift from jittered arrivals, the streams
// follow their camera, and CaptureSync picks per camera the frame a test computes independently
// from the timestamps it emitted, without allocating.
#include "palvol/hal/frame_ring.hpp"
#include "palvol/hal/sync/camera_stream.hpp"
#include "palvol/hal/sync/capture_sync.hpp"
#include "palvol/hal/sync/clock_mapper.hpp"
#include "palvol/platform/clock.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <atomic>
#include <cmath>
#include <cstdlib>
#include <cstring>
#include <mutex>
#include <new>
#include <random>
#include <thread>
#include <vector>

#include "alloc_counter.hpp"

namespace palvol {
namespace {

using namespace std::chrono_literals;

CameraModel small_model(const char* name, int w = 16, int h = 12, bool color = false, bool intensity = false) {
  CameraModel m;
  m.name = name;
  m.intrinsics = {w, h, 20.0, 20.0, w / 2.0, h / 2.0};
  m.has_color = color;
  m.has_intensity = intensity;
  return m;
}

void fill(FrameBuffer& f, std::uint16_t v) {
  std::fill(f.depth.begin(), f.depth.end(), v);
  std::fill(f.intensity.begin(), f.intensity.end(), v);
  const auto b = static_cast<std::uint8_t>(v & 0xff);
  std::fill(f.color.begin(), f.color.end(), Rgb8{b, b, b});
}

// A camera that delivers a fixed list of frames, each filled with its index + `base_value`, as
// fast as it is grabbed, then reports `after` (a Timeout waits its timeout, as the interface says).
class ScriptedCamera final : public DepthCamera {
 public:
  ScriptedCamera(CameraModel m, std::vector<std::int64_t> timestamps, std::uint16_t base_value,
                 CameraStatus after = CameraStatus::Timeout)
      : model_(std::move(m)), ts_(std::move(timestamps)), base_(base_value), after_(after) {}
  const CameraModel& model() const override { return model_; }
  Result<> start() override { return {}; }
  void stop() override {}
  CameraStatus grab(FrameBuffer& out, std::chrono::milliseconds timeout) override {
    if (next_ >= ts_.size()) {
      if (after_ == CameraStatus::Timeout) std::this_thread::sleep_for(std::min(timeout, 5ms));
      return after_;
    }
    fill(out, static_cast<std::uint16_t>(base_ + next_));
    out.timestamp_ns = ts_[next_++];
    return CameraStatus::Ok;
  }

 private:
  CameraModel model_;
  std::vector<std::int64_t> ts_;
  std::uint16_t base_;
  CameraStatus after_;
  std::size_t next_ = 0;
};

// A live camera at `period`: each frame stamped with the monotonic time it is delivered, filled
// with its index; the timestamps it delivered are kept for the test to check against.
class PacedCamera final : public DepthCamera {
 public:
  PacedCamera(CameraModel m, std::chrono::nanoseconds period) : model_(std::move(m)), period_(period) {}
  const CameraModel& model() const override { return model_; }
  Result<> start() override {
    next_at_ = monotonic_ns();
    return {};
  }
  void stop() override {}
  CameraStatus grab(FrameBuffer& out, std::chrono::milliseconds timeout) override {
    const std::int64_t now = monotonic_ns();
    const std::int64_t wait = next_at_ - now;
    if (wait > std::chrono::nanoseconds(timeout).count()) {
      std::this_thread::sleep_for(timeout);
      return CameraStatus::Timeout;
    }
    if (wait > 0) std::this_thread::sleep_for(std::chrono::nanoseconds(wait));
    next_at_ += period_.count();
    std::lock_guard lock(m_);
    if (count_ >= delivered_.size()) return CameraStatus::Timeout;
    fill(out, static_cast<std::uint16_t>(count_));
    out.timestamp_ns = monotonic_ns();
    delivered_[count_++] = out.timestamp_ns;
    return CameraStatus::Ok;
  }
  std::vector<std::int64_t> delivered() const {
    std::lock_guard lock(m_);
    return {delivered_.begin(), delivered_.begin() + static_cast<std::ptrdiff_t>(count_)};
  }

 private:
  CameraModel model_;
  std::chrono::nanoseconds period_;
  std::int64_t next_at_ = 0;
  mutable std::mutex m_;
  std::array<std::int64_t, 4096> delivered_{};
  std::size_t count_ = 0;
};

bool wait_for_frames(const CameraStream& s, std::uint64_t n, std::chrono::milliseconds limit = 3000ms) {
  const auto deadline = std::chrono::steady_clock::now() + limit;
  while (s.ring().published() < n) {
    if (std::chrono::steady_clock::now() > deadline) return false;
    std::this_thread::sleep_for(1ms);
  }
  return true;
}

// The test's own answer: index of the timestamp nearest to the trigger within the window, or -1.
int nearest_index(const std::vector<std::int64_t>& ts, std::int64_t trigger, std::int64_t window) {
  int best = -1;
  std::int64_t best_d = 0;
  for (std::size_t i = 0; i < ts.size(); ++i) {
    const std::int64_t d = std::llabs(ts[i] - trigger);
    if (d <= window && (best < 0 || d < best_d)) {
      best = static_cast<int>(i);
      best_d = d;
    }
  }
  return best;
}

constexpr std::int64_t kMs = 1'000'000;
constexpr std::int64_t kFramePeriod = 33'333'333;  // 30 fps

// ---------------------------------------------------------------------------------------------
// FrameRing

TEST(FrameRing, WrapsKeepingTheNewestFrames) {
  FrameRing ring;
  const CameraModel m = small_model("left", 8, 4, true, true);
  ASSERT_TRUE(ring.configure(m, 5));
  for (std::uint16_t k = 0; k < 13; ++k) {
    fill(ring.write_buffer(), k);
    ring.write_buffer().timestamp_ns = 1000 * k;
    ring.publish();
  }
  EXPECT_EQ(ring.published(), 13u);
  FrameBuffer out = make_frame_buffer(m);
  for (std::uint64_t seq = 0; seq < 13; ++seq) {
    std::int64_t ts = -1;
    const bool kept = seq >= 8;
    EXPECT_EQ(ring.timestamp(seq, ts), kept) << seq;
    EXPECT_EQ(ring.copy(seq, out), kept) << seq;
    if (!kept) continue;
    EXPECT_EQ(ts, static_cast<std::int64_t>(1000 * seq));
    EXPECT_EQ(out.timestamp_ns, static_cast<std::int64_t>(1000 * seq));
    EXPECT_TRUE(std::all_of(out.depth.begin(), out.depth.end(), [&](std::uint16_t v) { return v == seq; }));
    EXPECT_TRUE(std::all_of(out.intensity.begin(), out.intensity.end(), [&](std::uint16_t v) { return v == seq; }));
    EXPECT_EQ(out.color[5].g, seq);
  }
  FrameBuffer wrong = make_frame_buffer(small_model("x", 4, 4));
  EXPECT_FALSE(ring.copy(12, wrong));
  EXPECT_FALSE(ring.configure(m, 1));
}

TEST(FrameRing, ReadersNeverSeeATornFrameWhileTheWriterWrites) {
  FrameRing ring;
  const CameraModel m = small_model("left", 320, 240, true, true);
  ASSERT_TRUE(ring.configure(m, 3));
  std::atomic<bool> done{false};
  std::thread writer([&] {
    std::uint64_t seq = 0;
    while (!done.load()) {
      FrameBuffer& b = ring.write_buffer();
      // Written pixel by pixel, slowly enough that an unprotected reader would catch it half-way.
      const auto v = static_cast<std::uint16_t>(seq & 0xffff);
      for (auto& p : b.depth) p = v;
      for (auto& p : b.intensity) p = v;
      for (auto& p : b.color) p = Rgb8{static_cast<std::uint8_t>(v), 0, 0};
      b.timestamp_ns = static_cast<std::int64_t>(seq);
      ring.publish();
      ++seq;
    }
  });
  std::atomic<long> copies{0}, torn{0};
  auto reader = [&] {
    FrameBuffer out = make_frame_buffer(m);
    while (!done.load()) {
      const std::uint64_t n = ring.published();
      if (n == 0) continue;
      // Alternate the newest and the oldest: the oldest is the slot the writer replaces next.
      const std::uint64_t seq = (copies.load() % 2 == 0 || n < ring.capacity()) ? n - 1 : n - ring.capacity();
      if (!ring.copy(seq, out)) continue;
      ++copies;
      const auto v = static_cast<std::uint16_t>(out.timestamp_ns & 0xffff);
      const bool whole =
          static_cast<std::uint64_t>(out.timestamp_ns) == seq &&
          std::all_of(out.depth.begin(), out.depth.end(), [&](std::uint16_t p) { return p == v; }) &&
          std::all_of(out.intensity.begin(), out.intensity.end(), [&](std::uint16_t p) { return p == v; }) &&
          std::all_of(out.color.begin(), out.color.end(), [&](Rgb8 p) { return p.r == static_cast<std::uint8_t>(v); });
      if (!whole) ++torn;
    }
  };
  std::thread r1(reader), r2(reader);
  std::this_thread::sleep_for(500ms);
  done.store(true);
  writer.join();
  r1.join();
  r2.join();
  EXPECT_GT(ring.published(), 20u);
  EXPECT_GT(copies.load(), 20);
  EXPECT_EQ(torn.load(), 0);
}

// ---------------------------------------------------------------------------------------------
// ClockMapper

// Frames at 30 fps on a device clock `device(mono)`, arriving 1-4 ms after their exposure.
template <typename DeviceOf>
void feed(ClockMapper& mapper, std::int64_t mono0, double seconds, DeviceOf device_of, std::mt19937_64& rng,
          std::int64_t& worst_late) {
  std::uniform_int_distribution<std::int64_t> latency(1 * kMs, 4 * kMs);
  worst_late = 0;
  const int frames = static_cast<int>(seconds * 30);
  for (int k = 0; k < frames; ++k) {
    const std::int64_t exposure = mono0 + k * kFramePeriod;
    const std::int64_t arrival = exposure + latency(rng);
    const std::int64_t mapped = mapper.map(device_of(exposure), arrival);
    worst_late = std::max(worst_late, mapped - arrival);  // a frame mapped after it arrived
  }
}

TEST(ClockMapper, RecoversAKnownOffsetFromJitteredArrivals) {
  const std::int64_t offset = 12'345'000'000;  // device clock = monotonic − 12.345 s
  auto device_of = [&](std::int64_t mono) { return mono - offset; };
  const std::int64_t mono0 = 20'000'000'000;
  std::mt19937_64 rng(7);
  std::int64_t late = 0;

  ClockMapper raw({DeviceClock::Device, 1'000'000'000, 32, false, 0});
  feed(raw, mono0, 60, device_of, rng, late);
  // The minimum filter finds offset + the smallest latency seen (1 ms is the floor here).
  const std::int64_t err = raw.offset_ns(0) - offset;
  EXPECT_GE(err, 1 * kMs);
  EXPECT_LT(err, 1 * kMs + 200'000);
  EXPECT_LE(late, 0) << "a frame mapped later than it arrived";

  // With the known fixed part of the latency given, the offset itself within 1 ms (here 0.2).
  ClockMapper known({DeviceClock::Device, 1'000'000'000, 32, false, 1 * kMs});
  feed(known, mono0, 60, device_of, rng, late);
  EXPECT_LT(std::llabs(known.offset_ns(0) - offset), 200'000);
  EXPECT_NEAR(known.device_drift_ppm(), 0.0, 1e-9);
}

TEST(ClockMapper, FollowsA50ppmDriftWhenDriftIsOn) {
  const std::int64_t mono0 = 50'000'000'000;
  for (const double ppm : {50.0, -50.0}) {
    SCOPED_TRACE(ppm);
    // µs-resolution device clock (OpenNI's), started 3 s before mono0, running `ppm` fast.
    auto device_of = [&](std::int64_t mono) {
      const double d = static_cast<double>(mono - mono0) * (1.0 + ppm * 1e-6) + 3e9;
      return static_cast<std::int64_t>(d / 1000.0) * 1000;
    };
    std::mt19937_64 rng(11);
    std::int64_t late = 0;
    ClockMapper drift({DeviceClock::Device, 1'000'000'000, 64, true, 1 * kMs});
    feed(drift, mono0, 180, device_of, rng, late);
    EXPECT_NEAR(drift.device_drift_ppm(), ppm, 3.0);
    // The last frame's exposure (monotonic) recovered from its device time.
    const std::int64_t last = mono0 + (180 * 30 - 1) * kFramePeriod;
    EXPECT_LT(std::llabs(drift.to_monotonic(device_of(last)) - last), 300'000);

    // Without the fit a window of 64 s smears the drift: 64 s × 50 ppm = 3.2 ms for a slow clock.
    ClockMapper flat({DeviceClock::Device, 1'000'000'000, 64, false, 1 * kMs});
    feed(flat, mono0, 180, device_of, rng, late);
    if (ppm < 0) {
      EXPECT_GT(std::llabs(flat.to_monotonic(device_of(last)) - last), 2 * kMs);
    }
  }
}

TEST(ClockMapper, MonotonicPassesThroughAndRealtimeIsConverted) {
  ClockMapper mono({DeviceClock::Monotonic});
  EXPECT_EQ(mono.map(123'456'789, 999'999'999'999), 123'456'789);
  ClockMapper real({DeviceClock::Realtime});
  const std::int64_t now_mono = monotonic_ns();
  EXPECT_LT(std::llabs(real.map(realtime_ns(), 0) - now_mono), 5 * kMs);
}

// ---------------------------------------------------------------------------------------------
// CameraStream

TEST(CameraStream, FollowsTheCameraAndReportsARealtimeFailureWithoutFailing) {
  ScriptedCamera cam(small_model("left"), {100, 200, 300, 400, 500}, 0, CameraStatus::Disconnected);
  CameraStreamSettings s;
  s.grab_timeout = 20ms;
  s.cpu = 100000;  // no such CPU: the affinity fails, the stream runs
  CameraStream stream(cam, s);
  ASSERT_TRUE(stream.start());
  ASSERT_TRUE(wait_for_frames(stream, 5));
  const auto deadline = std::chrono::steady_clock::now() + 2s;
  while (stream.counters().disconnects == 0 && std::chrono::steady_clock::now() < deadline) std::this_thread::sleep_for(1ms);
  EXPECT_EQ(stream.status(), CameraStatus::Disconnected);
  const CameraStreamCounters c = stream.counters();
  EXPECT_EQ(c.frames, 5u);
  EXPECT_GE(c.disconnects, 1u);
  EXPECT_EQ(c.last_timestamp_ns, 500);
  EXPECT_FALSE(stream.realtime_applied());
  const auto t0 = std::chrono::steady_clock::now();
  stream.stop();
  EXPECT_LT(std::chrono::steady_clock::now() - t0, 500ms);
  EXPECT_FALSE(stream.running());
}

// ---------------------------------------------------------------------------------------------
// CaptureSync

struct Rig {
  std::vector<std::vector<std::int64_t>> ts;
  std::vector<std::unique_ptr<ScriptedCamera>> cams;
  std::vector<std::unique_ptr<CameraStream>> streams;
  std::vector<CameraStream*> ptrs;
  std::vector<FrameBuffer> out;

  void add(const char* name, std::vector<std::int64_t> t) {
    ts.push_back(t);
    const auto base = static_cast<std::uint16_t>(1000 * cams.size());
    cams.push_back(std::make_unique<ScriptedCamera>(small_model(name), std::move(t), base));
    CameraStreamSettings s;
    s.ring_slots = 64;
    s.grab_timeout = 20ms;
    streams.push_back(std::make_unique<CameraStream>(*cams.back(), s));
    ptrs.push_back(streams.back().get());
    out.push_back(make_frame_buffer(cams.back()->model()));
  }
  void start() {
    for (std::size_t i = 0; i < streams.size(); ++i) {
      ASSERT_TRUE(streams[i]->start());
      ASSERT_TRUE(wait_for_frames(*streams[i], ts[i].size()));
    }
  }
};

// cam0 at 30 fps, cam1 the same 7 ms later, cam2 at 30 fps with ±3 ms jitter.
void three_cameras(Rig& rig, std::int64_t t0, int frames, std::int64_t cam2_shift = 0) {
  std::vector<std::int64_t> a, b, c;
  std::mt19937_64 rng(42);
  std::uniform_int_distribution<std::int64_t> jitter(-3 * kMs, 3 * kMs);
  for (int k = 0; k < frames; ++k) {
    a.push_back(t0 + k * kFramePeriod);
    b.push_back(t0 + k * kFramePeriod + 7 * kMs);
    c.push_back(t0 + k * kFramePeriod + jitter(rng) + cam2_shift);
  }
  rig.add("left", a);
  rig.add("right", b);
  rig.add("top", c);
}

TEST(CaptureSync, ChoosesPerCameraTheFrameNearestToTheTrigger) {
  Rig rig;
  const std::int64_t t0 = 1'000'000'000'000;
  three_cameras(rig, t0, 40);
  rig.start();
  CaptureSync sync(rig.ptrs);
  std::mt19937_64 rng(3);
  std::uniform_int_distribution<std::int64_t> when(t0 + 100 * kMs, t0 + 1200 * kMs);
  const std::int64_t window = 20 * kMs;  // half a period + the jitter: every camera has a frame inside
  for (int n = 0; n < 50; ++n) {
    const std::int64_t trigger = when(rng);
    const SyncResult r = sync.select(trigger, window, rig.out);
    std::int64_t lo = INT64_MAX, hi = INT64_MIN;
    for (std::size_t i = 0; i < 3; ++i) {
      const int k = nearest_index(rig.ts[i], trigger, window);
      ASSERT_GE(k, 0) << "the window should hold a frame of every camera";
      EXPECT_EQ(r.chosen_ns[i], rig.ts[i][static_cast<std::size_t>(k)]) << "camera " << i << " trigger " << trigger;
      EXPECT_EQ(rig.out[i].depth[7], 1000 * i + static_cast<std::size_t>(k));  // the frame's pixels, not only its time
      EXPECT_EQ(rig.out[i].timestamp_ns, r.chosen_ns[i]);
      lo = std::min(lo, rig.ts[i][static_cast<std::size_t>(k)]);
      hi = std::max(hi, rig.ts[i][static_cast<std::size_t>(k)]);
    }
    EXPECT_TRUE(r.complete);
    EXPECT_EQ(r.missing_mask, 0u);
    EXPECT_EQ(r.skew_ns, hi - lo);
  }
}

TEST(CaptureSync, ACameraWithNoFrameInTheWindowMakesTheCaptureIncompleteAndIsNamed) {
  Rig rig;
  const std::int64_t t0 = 1'000'000'000'000;
  three_cameras(rig, t0, 40, 10'000 * kMs);  // "top" runs 10 s behind: nothing near the triggers
  rig.start();
  CaptureSync sync(rig.ptrs);
  const std::int64_t trigger = t0 + 500 * kMs;
  const SyncResult r = sync.select(trigger, 17 * kMs, rig.out);
  EXPECT_FALSE(r.complete);
  EXPECT_EQ(r.missing_mask, 1u << 2);
  EXPECT_EQ(r.chosen_ns[0], rig.ts[0][static_cast<std::size_t>(nearest_index(rig.ts[0], trigger, 17 * kMs))]);
  char names[64];
  EXPECT_STREQ(sync.missing_names(r.missing_mask, names), "top");
  EXPECT_STREQ(sync.missing_names(0b101, names), "left, top");
  char tiny[6];
  EXPECT_STREQ(sync.missing_names(0b111, tiny), "left,");  // cut to fit, terminated
}

TEST(CaptureSync, SelectDoesNotAllocate) {
  Rig rig;
  const std::int64_t t0 = 1'000'000'000'000;
  three_cameras(rig, t0, 40, 500 * kMs);
  rig.start();
  CaptureSync sync(rig.ptrs);
  char names[64];
  int complete = 0;
  long allocations = 0;
  {
    // Any thread: select() must not allocate, and neither must the streaming threads meanwhile.
    const palvol::testing::AllocationCounter count(palvol::testing::AllocationCounter::Threads::All);
    for (int n = 0; n < 200; ++n) {
      const SyncResult r = sync.select(t0 + (n % 40) * 30 * kMs, 17 * kMs, rig.out);
      complete += r.complete ? 1 : 0;
      (void)sync.missing_names(r.missing_mask, names);
    }
    allocations = count.count();
  }
  EXPECT_EQ(allocations, 0);
  EXPECT_GT(complete, 0);
  EXPECT_LT(complete, 200);  // both paths taken: complete and incomplete
}

TEST(CaptureSync, WaitsForTheFirstFrameAfterATriggerThatIsStillAhead) {
  PacedCamera cam(small_model("left"), std::chrono::nanoseconds(kFramePeriod));
  CameraStreamSettings s;
  s.ring_slots = 16;
  s.grab_timeout = 50ms;
  CameraStream stream(cam, s);
  ASSERT_TRUE(stream.start());
  ASSERT_TRUE(wait_for_frames(stream, 3));
  CameraStream* ptrs[] = {&stream};
  CaptureSync sync(ptrs, CaptureSyncSettings{300ms});
  std::vector<FrameBuffer> out{make_frame_buffer(cam.model())};
  const std::int64_t trigger = monotonic_ns() + 10 * kMs;  // the frame nearest to it is not there yet
  const SyncResult r = sync.select(trigger, 50 * kMs, out);
  ASSERT_TRUE(r.complete);
  std::this_thread::sleep_for(100ms);  // frames after the choice, for the independent answer
  stream.stop();
  const std::vector<std::int64_t> all = cam.delivered();
  const int k = nearest_index(all, trigger, 50 * kMs);
  ASSERT_GE(k, 0);
  EXPECT_EQ(r.chosen_ns[0], all[static_cast<std::size_t>(k)]);
  EXPECT_EQ(out[0].depth[0], k);
}

}  // namespace
}  // namespace palvol
