// The V4L2 depth camera backend (hal/v4l2) against fake devices at the libc boundary
// (tests/emul/fake_v4l2.cpp, linked ahead of libc): the backend's own open/ioctl/mmap/poll code
// runs; the fake answers like a videobuf2 capture driver and reports what it was asked.

#include "palvol/hal/v4l2_camera.hpp"
#include "palvol/platform/clock.hpp"

#include "fake_v4l2.h"

#include <gtest/gtest.h>
#include <linux/videodev2.h>

#include <atomic>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <new>
#include <thread>
#include <vector>

#include "alloc_counter.hpp"

namespace palvol {
namespace {

using namespace std::chrono_literals;

// Where the camera is now, as the test says; counts the backend's questions.
class TestLocator final : public DeviceLocator {
 public:
  explicit TestLocator(const char* node) { set(node); }
  void set(const char* node) { std::snprintf(node_, sizeof node_, "%s", node); }
  bool find(std::span<char> out) override {
    finds.fetch_add(1);
    if (!attached.load()) return false;
    std::snprintf(out.data(), out.size(), "%s", node_);
    return true;
  }
  bool reset() override {
    resets.fetch_add(1);
    return true;
  }
  const char* describe() const override { return "test locator"; }

  std::atomic<bool> attached{true};
  std::atomic<int> finds{0}, resets{0};

 private:
  char node_[64]{};
};

constexpr std::uint32_t kYuyv = V4L2_PIX_FMT_YUYV, kMjpg = V4L2_PIX_FMT_MJPEG, kZ16 = V4L2_PIX_FMT_Z16, kY16 = V4L2_PIX_FMT_Y16,
                        kGrey = V4L2_PIX_FMT_GREY;

void add_device(const char* path, std::vector<std::uint32_t> formats, std::uint32_t width, std::uint32_t height,
                std::uint32_t bytesperline = 0, int monotonic = 1, std::uint32_t caps = 0, std::uint32_t device_caps = 0) {
  fake_v4l2_device_config c{};
  c.path = path;
  c.formats = formats.data();
  c.format_count = static_cast<int>(formats.size());
  c.width = width;
  c.height = height;
  c.bytesperline = bytesperline;
  c.monotonic_timestamps = monotonic;
  c.capabilities = caps;
  c.device_caps = device_caps;
  ASSERT_EQ(fake_v4l2_add_device(&c), 0) << path;
}

fake_v4l2_stats stats(const char* path) {
  fake_v4l2_stats s{};
  EXPECT_EQ(fake_v4l2_get_stats(path, &s), 0) << path;
  return s;
}

V4l2CameraSettings settings(int width, int height) {
  V4l2CameraSettings s;
  s.model.name = "top";
  s.model.technology = Technology::TimeOfFlight;
  s.model.intrinsics = {width, height, 100.0, 100.0, width / 2.0, height / 2.0};
  s.stalls_before_reset = 1000;  // only the stall test wants resets
  return s;
}

// A frame no two calls share: k picks the frame.
std::vector<std::uint16_t> pattern(int width, int height, int k) {
  std::vector<std::uint16_t> px(static_cast<std::size_t>(width) * height);
  for (int y = 0; y < height; ++y)
    for (int x = 0; x < width; ++x)
      px[static_cast<std::size_t>(y) * width + x] = static_cast<std::uint16_t>((x * 7 + y * 131 + k * 1009) % 60000 + 1);
  return px;
}

class V4l2Camera : public ::testing::Test {
 protected:
  void SetUp() override { fake_v4l2_clear(); }
  void TearDown() override { fake_v4l2_clear(); }
};

TEST_F(V4l2Camera, NegotiatesThePreferredDepthFormatSizeRateAndBuffers) {
  // The driver lists Y16 before Z16; the settings prefer Z16, so Z16 it is.
  add_device("/dev/video2", {kYuyv, kY16, kZ16}, 64, 48);
  TestLocator locator("/dev/video2");
  V4l2CameraSettings s = settings(64, 48);
  s.buffers = 3;
  s.fps = 15;
  V4l2DepthCamera cam(s, locator);
  ASSERT_TRUE(cam.start()) << cam.start().error().message;
  const fake_v4l2_stats st = stats("/dev/video2");
  EXPECT_EQ(st.s_fmt_pixelformat, kZ16);
  EXPECT_EQ(st.s_fmt_width, 64u);
  EXPECT_EQ(st.s_fmt_height, 48u);
  EXPECT_EQ(st.parm_numerator, 1u);
  EXPECT_EQ(st.parm_denominator, 15u);
  EXPECT_EQ(st.reqbufs_count, 3u);
  EXPECT_EQ(st.buffers, 3u);
  EXPECT_EQ(st.mapped, 3);
  EXPECT_EQ(st.queued, 3);
  EXPECT_EQ(st.streaming, 1);
  EXPECT_EQ(cam.pixel_format(), kZ16);
  EXPECT_STREQ(cam.node(), "/dev/video2");

  cam.stop();
  const fake_v4l2_stats after = stats("/dev/video2");
  EXPECT_EQ(after.mapped, 0);
  EXPECT_EQ(after.open_handles, 0);
  EXPECT_EQ(after.streaming, 0);

  // Preference order is the settings' order.
  s.formats = {"Y16", "Z16"};
  V4l2DepthCamera y16(s, locator);
  ASSERT_TRUE(y16.start());
  EXPECT_EQ(stats("/dev/video2").s_fmt_pixelformat, kY16);
  EXPECT_EQ(y16.pixel_format(), kY16);
}

TEST_F(V4l2Camera, StreamsKnownPixelsThroughPaddedRows) {
  // 37 pixels = 74 bytes of a 90-byte line: a copy that ignores bytesperline shears the image
  // and picks up the fake's 0xA5 padding.
  constexpr int kW = 37, kH = 23;
  add_device("/dev/video2", {kZ16}, kW, kH, 90);
  TestLocator locator("/dev/video2");
  V4l2CameraSettings s = settings(kW, kH);
  s.buffers = 2;
  V4l2DepthCamera cam(s, locator);
  ASSERT_TRUE(cam.start());
  FrameBuffer out = make_frame_buffer(cam.model());
  for (int k = 0; k < 6; ++k) {  // three times round the two buffers
    const std::vector<std::uint16_t> in = pattern(kW, kH, k);
    ASSERT_EQ(fake_v4l2_push_frame("/dev/video2", in.data(), 1'000'000'000LL + k * 33'000'000LL), 1);
    ASSERT_EQ(cam.grab(out, 200ms), CameraStatus::Ok) << "frame " << k;
    EXPECT_EQ(out.depth, in) << "frame " << k;
  }
  EXPECT_EQ(cam.health().frames, 6u);
  EXPECT_EQ(stats("/dev/video2").dropped, 0u);
}

TEST_F(V4l2Camera, Y16IsScaledByDepthUnits) {
  constexpr int kW = 16, kH = 8;
  add_device("/dev/video2", {kY16}, kW, kH, 40);
  TestLocator locator("/dev/video2");
  V4l2CameraSettings s = settings(kW, kH);
  s.depth_units_mm = 0.125;  // eighths of a millimetre
  std::vector<std::uint16_t> in(kW * kH);
  for (std::size_t i = 0; i < in.size(); ++i) in[i] = static_cast<std::uint16_t>(i * 509 + 3);
  in.back() = 65535;
  {
    V4l2DepthCamera cam(s, locator);
    ASSERT_TRUE(cam.start());
    FrameBuffer out = make_frame_buffer(cam.model());
    ASSERT_EQ(fake_v4l2_push_frame("/dev/video2", in.data(), 5'000'000), 1);
    ASSERT_EQ(cam.grab(out, 200ms), CameraStatus::Ok);
    for (std::size_t i = 0; i < in.size(); ++i) ASSERT_EQ(out.depth[i], (in[i] + 4) / 8) << "pixel " << i << " raw " << in[i];
  }
  // Units above 1 saturate at the largest depth instead of wrapping.
  s.depth_units_mm = 4.0;
  V4l2DepthCamera cam(s, locator);
  ASSERT_TRUE(cam.start());
  FrameBuffer out = make_frame_buffer(cam.model());
  ASSERT_EQ(fake_v4l2_push_frame("/dev/video2", in.data(), 6'000'000), 1);
  ASSERT_EQ(cam.grab(out, 200ms), CameraStatus::Ok);
  for (std::size_t i = 0; i < in.size(); ++i)
    ASSERT_EQ(out.depth[i], std::min<unsigned>(in[i] * 4u, 65535u)) << "pixel " << i << " raw " << in[i];
}

TEST_F(V4l2Camera, KeepsTheDriversMonotonicTimestampOrStampsOnDequeue) {
  add_device("/dev/video2", {kZ16}, 8, 4);
  add_device("/dev/video3", {kZ16}, 8, 4, 0, /*monotonic=*/0);
  const std::vector<std::uint16_t> in = pattern(8, 4, 1);
  {
    TestLocator locator("/dev/video2");
    V4l2DepthCamera cam(settings(8, 4), locator);
    ASSERT_TRUE(cam.start());
    FrameBuffer out = make_frame_buffer(cam.model());
    constexpr std::int64_t kCaptured = 987'654'321'123'000;  // a timeval holds microseconds
    ASSERT_EQ(fake_v4l2_push_frame("/dev/video2", in.data(), kCaptured), 1);
    ASSERT_EQ(cam.grab(out, 200ms), CameraStatus::Ok);
    EXPECT_EQ(out.timestamp_ns, kCaptured);
  }
  TestLocator locator("/dev/video3");
  V4l2DepthCamera cam(settings(8, 4), locator);
  ASSERT_TRUE(cam.start());
  FrameBuffer out = make_frame_buffer(cam.model());
  ASSERT_EQ(fake_v4l2_push_frame("/dev/video3", in.data(), 42'000), 1);  // a stamp on another clock
  const std::int64_t before = monotonic_ns();
  ASSERT_EQ(cam.grab(out, 200ms), CameraStatus::Ok);
  const std::int64_t after = monotonic_ns();
  EXPECT_GE(out.timestamp_ns, before);
  EXPECT_LE(out.timestamp_ns, after);
}

TEST_F(V4l2Camera, RefusesADeviceWithoutADepthFormatNamingWhatItOffers) {
  add_device("/dev/video3", {kYuyv, kMjpg}, 64, 48);
  TestLocator locator("/dev/video3");
  V4l2DepthCamera cam(settings(64, 48), locator);
  const Result<> r = cam.start();
  ASSERT_FALSE(r);
  EXPECT_NE(r.error().message.find("/dev/video3 offers YUYV, MJPG; expected Z16 or Y16"), std::string::npos) << r.error().message;
  const fake_v4l2_stats st = stats("/dev/video3");
  EXPECT_EQ(st.opens, 1);
  EXPECT_EQ(st.open_handles, 0);  // closed again
  EXPECT_EQ(st.reqbufs_count, 0u);
  FrameBuffer out = make_frame_buffer(cam.model());
  EXPECT_EQ(cam.grab(out, 10ms), CameraStatus::Error);  // not started

  // An intensity-only node (GREY) is no depth camera either.
  add_device("/dev/video5", {kGrey}, 64, 48);
  locator.set("/dev/video5");
  const Result<> grey = cam.start();
  ASSERT_FALSE(grey);
  EXPECT_NE(grey.error().message.find("/dev/video5 offers GREY; expected Z16 or Y16"), std::string::npos) << grey.error().message;
}

TEST_F(V4l2Camera, RefusesASizeTheDriverChangedNamingBoth) {
  add_device("/dev/video4", {kZ16}, 320, 240);
  TestLocator locator("/dev/video4");
  V4l2DepthCamera cam(settings(640, 480), locator);
  const Result<> r = cam.start();
  ASSERT_FALSE(r);
  const std::string& m = r.error().message;
  EXPECT_NE(m.find("/dev/video4"), std::string::npos) << m;
  EXPECT_NE(m.find("Z16 640x480"), std::string::npos) << m;
  EXPECT_NE(m.find("Z16 320x240"), std::string::npos) << m;
  EXPECT_EQ(stats("/dev/video4").s_fmt_width, 640u);  // it did ask for the model's size
  EXPECT_EQ(stats("/dev/video4").open_handles, 0);
}

TEST_F(V4l2Camera, JudgesTheNodeByItsDeviceCaps) {
  // The device as a whole captures video; this node only carries metadata.
  add_device("/dev/video6", {kZ16}, 8, 4, 0, 1,
             V4L2_CAP_VIDEO_CAPTURE | V4L2_CAP_STREAMING | V4L2_CAP_META_CAPTURE | V4L2_CAP_DEVICE_CAPS,
             V4L2_CAP_META_CAPTURE | V4L2_CAP_STREAMING);
  TestLocator locator("/dev/video6");
  V4l2DepthCamera cam(settings(8, 4), locator);
  const Result<> r = cam.start();
  ASSERT_FALSE(r);
  EXPECT_NE(r.error().message.find("/dev/video6 (Fake depth camera, driver fake_v4l2) is not a streaming video capture node"),
            std::string::npos)
      << r.error().message;

  TestLocator nowhere("/dev/video9");  // no such node
  V4l2DepthCamera absent(settings(8, 4), nowhere);
  const Result<> gone = absent.start();
  ASSERT_FALSE(gone);
  EXPECT_NE(gone.error().message.find("/dev/video9: cannot open"), std::string::npos) << gone.error().message;
}

TEST_F(V4l2Camera, ATimeoutWaitsItsBoundAndNoLonger) {
  add_device("/dev/video2", {kZ16}, 8, 4);
  TestLocator locator("/dev/video2");
  V4l2DepthCamera cam(settings(8, 4), locator);
  ASSERT_TRUE(cam.start());
  FrameBuffer out = make_frame_buffer(cam.model());
  for (const auto timeout : {80ms, 5ms}) {
    const auto t0 = std::chrono::steady_clock::now();
    EXPECT_EQ(cam.grab(out, timeout), CameraStatus::Timeout);
    const auto elapsed = std::chrono::steady_clock::now() - t0;
    EXPECT_GE(elapsed, timeout);
    EXPECT_LT(elapsed, timeout + 150ms);  // margin for a loaded two-core build machine
  }
  EXPECT_EQ(cam.health().timeouts, 2u);
  EXPECT_EQ(cam.health().frames, 0u);
}

TEST_F(V4l2Camera, ADeviceThatVanishesIsReopenedWhereTheLocatorFindsItNext) {
  constexpr int kW = 12, kH = 6;
  add_device("/dev/video2", {kZ16}, kW, kH, 32);
  TestLocator locator("/dev/video2");
  V4l2CameraSettings s = settings(kW, kH);
  s.reopen_interval = 100ms;
  V4l2DepthCamera cam(s, locator);
  ASSERT_TRUE(cam.start());
  FrameBuffer out = make_frame_buffer(cam.model());
  const std::vector<std::uint16_t> first = pattern(kW, kH, 1);
  ASSERT_EQ(fake_v4l2_push_frame("/dev/video2", first.data(), 1'000'000), 1);
  ASSERT_EQ(cam.grab(out, 200ms), CameraStatus::Ok);

  ASSERT_EQ(fake_v4l2_unplug("/dev/video2"), 0);
  locator.attached = false;
  const auto t0 = std::chrono::steady_clock::now();
  EXPECT_EQ(cam.grab(out, 500ms), CameraStatus::Disconnected);
  EXPECT_LT(std::chrono::steady_clock::now() - t0, 100ms);  // seen at once, not after the timeout
  EXPECT_EQ(cam.health().disconnects, 1u);
  EXPECT_EQ(stats("/dev/video2").mapped, 0);  // unmapped and closed: nothing held on a dead node
  EXPECT_EQ(stats("/dev/video2").open_handles, 0);

  // Away: Disconnected, and the locator asked at most once per reopen_interval.
  const int finds_before = locator.finds.load();
  const auto away0 = std::chrono::steady_clock::now();
  while (std::chrono::steady_clock::now() - away0 < 350ms) EXPECT_EQ(cam.grab(out, 30ms), CameraStatus::Disconnected);
  const auto away_ms = std::chrono::duration_cast<std::chrono::milliseconds>(std::chrono::steady_clock::now() - away0).count();
  EXPECT_GE(locator.finds.load() - finds_before, 2);
  EXPECT_LE(locator.finds.load() - finds_before, away_ms / 100 + 1);

  // Back, under another node.
  ASSERT_EQ(fake_v4l2_replug("/dev/video2", "/dev/video7"), 0);
  locator.set("/dev/video7");
  locator.attached = true;
  CameraStatus status = CameraStatus::Disconnected;
  for (int i = 0; i < 40 && status == CameraStatus::Disconnected; ++i) status = cam.grab(out, 50ms);
  EXPECT_EQ(status, CameraStatus::Timeout);  // streaming again, no frame yet
  EXPECT_STREQ(cam.node(), "/dev/video7");
  EXPECT_EQ(stats("/dev/video7").streaming, 1);
  const std::vector<std::uint16_t> second = pattern(kW, kH, 2);
  ASSERT_EQ(fake_v4l2_push_frame("/dev/video7", second.data(), 2'000'000), 1);
  ASSERT_EQ(cam.grab(out, 200ms), CameraStatus::Ok);
  EXPECT_EQ(out.depth, second);
  EXPECT_EQ(out.timestamp_ns, 2'000'000);
  EXPECT_EQ(cam.health().reconnects, 1u);
  EXPECT_EQ(cam.health().disconnects, 1u);
  EXPECT_EQ(cam.health().frames, 2u);
}

TEST_F(V4l2Camera, AnUnplugWakesAWaitingGrab) {
  add_device("/dev/video2", {kZ16}, 8, 4);
  TestLocator locator("/dev/video2");
  V4l2DepthCamera cam(settings(8, 4), locator);
  ASSERT_TRUE(cam.start());
  FrameBuffer out = make_frame_buffer(cam.model());
  std::thread unplugger([] {
    std::this_thread::sleep_for(50ms);
    fake_v4l2_unplug("/dev/video2");
  });
  const auto t0 = std::chrono::steady_clock::now();
  const CameraStatus status = cam.grab(out, 3000ms);
  const auto elapsed = std::chrono::steady_clock::now() - t0;
  unplugger.join();
  EXPECT_EQ(status, CameraStatus::Disconnected);
  EXPECT_GE(elapsed, 40ms);
  EXPECT_LT(elapsed, 1000ms);
  EXPECT_EQ(cam.health().disconnects, 1u);
  EXPECT_EQ(cam.health().timeouts, 0u);
}

TEST_F(V4l2Camera, RepeatedStallsResetTheDeviceAndReopenIt) {
  add_device("/dev/video2", {kZ16}, 8, 4);
  TestLocator locator("/dev/video2");
  V4l2CameraSettings s = settings(8, 4);
  s.stalls_before_reset = 3;
  V4l2DepthCamera cam(s, locator);
  ASSERT_TRUE(cam.start());
  FrameBuffer out = make_frame_buffer(cam.model());
  const std::vector<std::uint16_t> in = pattern(8, 4, 3);
  // Two stalls, a frame, two stalls: never three in a row.
  EXPECT_EQ(cam.grab(out, 10ms), CameraStatus::Timeout);
  EXPECT_EQ(cam.grab(out, 10ms), CameraStatus::Timeout);
  ASSERT_EQ(fake_v4l2_push_frame("/dev/video2", in.data(), 1'000), 1);
  EXPECT_EQ(cam.grab(out, 100ms), CameraStatus::Ok);
  EXPECT_EQ(cam.grab(out, 10ms), CameraStatus::Timeout);
  EXPECT_EQ(cam.grab(out, 10ms), CameraStatus::Timeout);
  EXPECT_EQ(locator.resets.load(), 0);
  EXPECT_EQ(stats("/dev/video2").opens, 1);
  // The third in a row.
  EXPECT_EQ(cam.grab(out, 10ms), CameraStatus::Timeout);
  EXPECT_EQ(locator.resets.load(), 1);
  EXPECT_EQ(cam.health().resets, 1u);
  EXPECT_EQ(cam.health().timeouts, 5u);
  const fake_v4l2_stats st = stats("/dev/video2");
  EXPECT_EQ(st.opens, 2);  // reopened
  EXPECT_EQ(st.streamons, 2);
  EXPECT_EQ(st.open_handles, 1);
  ASSERT_EQ(fake_v4l2_push_frame("/dev/video2", in.data(), 2'000), 1);
  EXPECT_EQ(cam.grab(out, 100ms), CameraStatus::Ok);
  EXPECT_EQ(out.depth, in);
}

// A frame the driver flags as damaged, or one of the wrong size (the driver filled less than the
// format's image), is never measured: skipped, counted, its buffer given back.
TEST_F(V4l2Camera, ADamagedOrShortFrameIsSkippedAndCounted) {
  const std::pair<const char*, int (*)()> bad[] = {
      {"flagged damaged", [] { return fake_v4l2_corrupt_next("/dev/video2"); }},
      {"three rows of four", [] { return fake_v4l2_short_next("/dev/video2", 8 * 2 * 3); }},
  };
  for (const auto& [what, inject] : bad) {
    SCOPED_TRACE(what);
    fake_v4l2_clear();
    add_device("/dev/video2", {kZ16}, 8, 4);
    TestLocator locator("/dev/video2");
    V4l2DepthCamera cam(settings(8, 4), locator);
    ASSERT_TRUE(cam.start());
    FrameBuffer out = make_frame_buffer(cam.model());
    const std::vector<std::uint16_t> damaged = pattern(8, 4, 4), good = pattern(8, 4, 5);
    ASSERT_EQ(inject(), 0);
    ASSERT_EQ(fake_v4l2_push_frame("/dev/video2", damaged.data(), 1'000), 1);
    ASSERT_EQ(fake_v4l2_push_frame("/dev/video2", good.data(), 2'000), 1);
    ASSERT_EQ(cam.grab(out, 100ms), CameraStatus::Ok);
    EXPECT_EQ(out.depth, good);
    EXPECT_EQ(out.timestamp_ns, 2'000);
    EXPECT_EQ(cam.health().errors, 1u);
    EXPECT_EQ(stats("/dev/video2").queued, 4);  // both buffers given back
  }
}

// A camera that comes back from an unplug with another image size (another device on its USB
// identity, a firmware reset to its default mode) is not streamed into buffers of the old size.
TEST_F(V4l2Camera, ACameraBackWithAnotherSizeStaysAwayUntilItHasTheRightOne) {
  constexpr int kW = 12, kH = 6;
  add_device("/dev/video2", {kZ16}, kW, kH);
  TestLocator locator("/dev/video2");
  V4l2CameraSettings s = settings(kW, kH);
  s.reopen_interval = 50ms;
  V4l2DepthCamera cam(s, locator);
  ASSERT_TRUE(cam.start());
  FrameBuffer out = make_frame_buffer(cam.model());
  ASSERT_EQ(fake_v4l2_unplug("/dev/video2"), 0);
  EXPECT_EQ(cam.grab(out, 100ms), CameraStatus::Disconnected);
  add_device("/dev/video7", {kZ16}, 2 * kW, 2 * kH);
  locator.set("/dev/video7");
  const auto t0 = std::chrono::steady_clock::now();
  while (std::chrono::steady_clock::now() - t0 < 300ms) ASSERT_EQ(cam.grab(out, 30ms), CameraStatus::Disconnected);
  EXPECT_EQ(stats("/dev/video7").streaming, 0);
  EXPECT_EQ(stats("/dev/video7").open_handles, 0);
  // The right camera back: streaming again.
  add_device("/dev/video8", {kZ16}, kW, kH);
  locator.set("/dev/video8");
  CameraStatus status = CameraStatus::Disconnected;
  for (int i = 0; i < 40 && status == CameraStatus::Disconnected; ++i) status = cam.grab(out, 50ms);
  EXPECT_EQ(status, CameraStatus::Timeout);
  const std::vector<std::uint16_t> px = pattern(kW, kH, 3);
  ASSERT_EQ(fake_v4l2_push_frame("/dev/video8", px.data(), 3'000), 1);
  ASSERT_EQ(cam.grab(out, 200ms), CameraStatus::Ok);
  EXPECT_EQ(out.depth, px);
}

TEST_F(V4l2Camera, GrabAndReopenAfterStartDoNotAllocate) {
  // The counter itself counts.
  {
    palvol::testing::AllocationCounter probe_count;
    int* probe = new int(7);
    EXPECT_EQ(probe_count.count(), 1);
    delete probe;
  }

  constexpr int kW = 32, kH = 16;
  add_device("/dev/video2", {kZ16}, kW, kH, 80);
  TestLocator locator("/dev/video2");
  V4l2CameraSettings s = settings(kW, kH);
  s.reopen_interval = 20ms;
  s.stalls_before_reset = 2;
  V4l2DepthCamera cam(s, locator);
  ASSERT_TRUE(cam.start());
  FrameBuffer out = make_frame_buffer(cam.model());
  const std::vector<std::uint16_t> in = pattern(kW, kH, 6);
  int ok = 0, reopened = 0;

  long allocations = 0;
  {
    palvol::testing::AllocationCounter count;
    for (int i = 0; i < 10; ++i) {
      if (fake_v4l2_push_frame("/dev/video2", in.data(), 1'000 + i) == 1 && cam.grab(out, 100ms) == CameraStatus::Ok) ++ok;
    }
    (void)cam.grab(out, 2ms);  // two stalls: reset and reopen
    (void)cam.grab(out, 2ms);
    fake_v4l2_unplug("/dev/video2");
    (void)cam.grab(out, 10ms);  // the disconnect
    fake_v4l2_replug("/dev/video2", nullptr);
    for (int i = 0; i < 50 && cam.grab(out, 10ms) == CameraStatus::Disconnected; ++i) {}
    if (fake_v4l2_push_frame("/dev/video2", in.data(), 5'000) == 1 && cam.grab(out, 100ms) == CameraStatus::Ok) ++reopened;
    allocations = count.count();
  }

  EXPECT_EQ(allocations, 0);
  EXPECT_EQ(ok, 10);
  EXPECT_EQ(reopened, 1);
  EXPECT_EQ(out.depth, in);
  EXPECT_EQ(cam.health().resets, 1u);
  EXPECT_EQ(cam.health().reconnects, 1u);
}

TEST_F(V4l2Camera, RefusesSettingsItCannotHonour) {
  add_device("/dev/video2", {kZ16}, 8, 4);
  TestLocator locator("/dev/video2");
  V4l2CameraSettings s = settings(8, 4);
  s.formats = {"Z16", "RGB3"};
  V4l2DepthCamera bad_format(s, locator);
  const Result<> r1 = bad_format.start();
  ASSERT_FALSE(r1);
  EXPECT_NE(r1.error().message.find("'RGB3' is not a depth format"), std::string::npos) << r1.error().message;
  s = settings(8, 4);
  s.buffers = kV4l2MaxBuffers + 1;
  V4l2DepthCamera bad_buffers(s, locator);
  const Result<> r2 = bad_buffers.start();
  ASSERT_FALSE(r2);
  EXPECT_NE(r2.error().message.find("buffers: expected 1 to 8, found 9"), std::string::npos) << r2.error().message;
  EXPECT_EQ(stats("/dev/video2").opens, 0);  // refused before touching the device
}

}  // namespace
}  // namespace palvol
