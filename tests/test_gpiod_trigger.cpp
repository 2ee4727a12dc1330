// The light barrier backend (hal/gpiod) against an emulated libgpiod (tests/emul/fake_gpiod.cpp):
// edges go in with chosen timestamps and levels, and the events that come out must follow from
// them (debounce, polarity, speed from the timestamps, the camera pulse the fake saw). Also the
// software trigger, which must deliver the same events.
#include "palvol/hal/gpiod_trigger.hpp"
#include "palvol/hal/trigger.hpp"
#include "palvol/platform/clock.hpp"

#include "fake_gpiod.h"
#include "gpiod_support.hpp"

#include <dlfcn.h>
#include <poll.h>

#include <gtest/gtest.h>

#include <array>
#include <atomic>
#include <chrono>
#include <cmath>
#include <cstdlib>
#include <string>
#include <thread>
#include <vector>

#include "alloc_counter.hpp"

namespace palvol {
namespace {

using namespace gpiod_test;

bool readable(int fd, int timeout_ms) {
  pollfd p{fd, POLLIN, 0};
  return ::poll(&p, 1, timeout_ms) == 1 && (p.revents & POLLIN) != 0;
}

TEST_F(GpiodTriggerTest, TheBackendsGpiodCallsBindToTheEmulation) {
  for (const char* name :
       {"gpiod_chip_open_lookup", "gpiod_chip_close", "gpiod_chip_name", "gpiod_chip_label", "gpiod_chip_num_lines",
        "gpiod_chip_get_line", "gpiod_line_request_both_edges_events_flags", "gpiod_line_request_output_flags",
        "gpiod_line_release", "gpiod_line_consumer", "gpiod_line_event_get_fd", "gpiod_line_event_read_multiple",
        "gpiod_line_get_value", "gpiod_line_set_value", "gpiod_chip_iter_new", "gpiod_chip_iter_next", "gpiod_chip_iter_free"}) {
    void* sym = dlsym(RTLD_DEFAULT, name);
    ASSERT_NE(sym, nullptr) << name;
    Dl_info info{};
    ASSERT_NE(dladdr(sym, &info), 0) << name;
    EXPECT_NE(std::string(info.dli_fname).find("palvol_fake_gpiod"), std::string::npos)
        << name << " resolves to " << info.dli_fname;
  }
}

TEST_F(GpiodTriggerTest, ChatterInsideTheDebounceTimeIsOnePresentStampedAtTheFirstEdge) {
  GpiodTrigger trig(barrier_only());
  ASSERT_TRUE(trig.start());
  EXPECT_FALSE(trig.pallet_present());
  const std::int64_t t0 = now_ns() - 100 * kMs;
  edge(kBarrier, 1, t0);
  edge(kBarrier, 0, t0 + 1 * kMs);
  edge(kBarrier, 1, t0 + 2 * kMs);
  edge(kBarrier, 0, t0 + 2 * kMs + 500'000);
  edge(kBarrier, 1, t0 + 3 * kMs);  // then holds
  const auto got = drain(trig);
  ASSERT_EQ(got.size(), 1u);
  EXPECT_EQ(got[0].kind, Kind::PalletPresent);
  EXPECT_EQ(got[0].timestamp_ns, t0);
  EXPECT_EQ(got[0].source, TriggerEvent::Source::Barrier);
  EXPECT_TRUE(std::isnan(got[0].speed_mps));
  EXPECT_TRUE(trig.pallet_present());
}

TEST_F(GpiodTriggerTest, APulseShorterThanTheDebounceTimeGivesNoEvent) {
  GpiodTrigger trig(barrier_only());
  ASSERT_TRUE(trig.start());
  const std::int64_t t0 = now_ns() - 100 * kMs;
  edge(kBarrier, 1, t0);
  edge(kBarrier, 0, t0 + 4 * kMs);  // 4 ms < 5 ms
  EXPECT_TRUE(drain(trig).empty());
  EXPECT_FALSE(trig.pallet_present());
  // The glitch left nothing behind: the next real edge is reported at its own time.
  edge(kBarrier, 1, t0 + 20 * kMs);
  const auto got = drain(trig);
  ASSERT_EQ(got.size(), 1u);
  EXPECT_EQ(got[0].timestamp_ns, t0 + 20 * kMs);
}

TEST_F(GpiodTriggerTest, PresentThenGoneAtTheirEdges) {
  GpiodTrigger trig(barrier_only());
  ASSERT_TRUE(trig.start());
  const std::int64_t t0 = now_ns() - 300 * kMs;
  edge(kBarrier, 1, t0);
  edge(kBarrier, 0, t0 + 180 * kMs);
  edge(kBarrier, 1, t0 + 181 * kMs);  // chatter as the pallet leaves
  edge(kBarrier, 0, t0 + 182 * kMs);
  const auto got = drain(trig);
  ASSERT_EQ(got.size(), 2u);
  EXPECT_EQ(got[0].kind, Kind::PalletPresent);
  EXPECT_EQ(got[0].timestamp_ns, t0);
  EXPECT_EQ(got[1].kind, Kind::PalletGone);
  EXPECT_EQ(got[1].timestamp_ns, t0 + 180 * kMs);
  EXPECT_FALSE(trig.pallet_present());
}

TEST_F(GpiodTriggerTest, ALiveEdgeIsConfirmedWhenTheDebounceTimeHasPassedNotAtTheTimeout) {
  auto s = barrier_only();
  s.debounce = 20ms;
  GpiodTrigger trig(s);
  ASSERT_TRUE(trig.start());
  const std::int64_t t0 = now_ns();
  edge(kBarrier, 1, t0);
  TriggerEvent e;
  ASSERT_EQ(trig.wait(e, 2000ms), TriggerWait::Event);
  const std::int64_t back = now_ns();
  EXPECT_EQ(e.timestamp_ns, t0);
  EXPECT_GE(back - t0, 20 * kMs);
  EXPECT_LT(back - t0, 100 * kMs);  // confirmed on time, not when the 2 s ran out
}

TEST_F(GpiodTriggerTest, ActiveLowTurnsAFallingLineIntoPalletPresent) {
  ASSERT_EQ(fake_gpiod_set_line(0, kBarrier, 1, 0), 0);  // the barrier's idle level is high
  GpiodTrigger trig(barrier_only(/*active_low=*/true));
  ASSERT_TRUE(trig.start());
  EXPECT_FALSE(trig.pallet_present());
  const std::int64_t t0 = now_ns() - 200 * kMs;
  edge(kBarrier, 0, t0);              // physically falling
  edge(kBarrier, 1, t0 + 100 * kMs);  // physically rising
  const auto got = drain(trig);
  ASSERT_EQ(got.size(), 2u);
  EXPECT_EQ(got[0].kind, Kind::PalletPresent);
  EXPECT_EQ(got[0].timestamp_ns, t0);
  EXPECT_EQ(got[1].kind, Kind::PalletGone);
  EXPECT_EQ(got[1].timestamp_ns, t0 + 100 * kMs);
}

TEST_F(GpiodTriggerTest, APalletInTheBarrierAtStartIsPresentWithoutAnEvent) {
  ASSERT_EQ(fake_gpiod_set_line(0, kBarrier, 1, 0), 0);
  GpiodTrigger trig(barrier_only());
  ASSERT_TRUE(trig.start());
  EXPECT_TRUE(trig.pallet_present());
  TriggerEvent e;
  EXPECT_EQ(trig.wait(e, 20ms), TriggerWait::Timeout);
  const std::int64_t t0 = now_ns() - 50 * kMs;
  edge(kBarrier, 0, t0);
  const auto got = drain(trig);
  ASSERT_EQ(got.size(), 1u);
  EXPECT_EQ(got[0].kind, Kind::PalletGone);
  EXPECT_EQ(got[0].timestamp_ns, t0);
}

TEST_F(GpiodTriggerTest, AChipThatDoesNotExistFailsAtStartNamingItAndWhatExists) {
  ASSERT_EQ(fake_gpiod_add_chip("gpio-expander", 16), 1);
  auto s = barrier_only();
  s.barrier.chip = "gpiochip7";
  GpiodTrigger trig(s);
  const auto r = trig.start();
  ASSERT_FALSE(r);
  const std::string& m = r.error().message;
  EXPECT_NE(m.find("gpiochip7: no such GPIO chip"), std::string::npos) << m;
  EXPECT_NE(m.find("gpiochip0 [pinctrl-bcm2711, 58 lines]"), std::string::npos) << m;
  EXPECT_NE(m.find("gpiochip1 [gpio-expander, 16 lines]"), std::string::npos) << m;
  EXPECT_EQ(trig.poll_fd(), -1);
  TriggerEvent e;
  EXPECT_EQ(trig.wait(e, 0ms), TriggerWait::Error);
}

TEST_F(GpiodTriggerTest, AnOffsetBeyondTheChipsLinesFailsAtStart) {
  auto s = barrier_only();
  s.barrier.offset = 60;
  GpiodTrigger trig(s);
  const auto r = trig.start();
  ASSERT_FALSE(r);
  const std::string& m = r.error().message;
  EXPECT_NE(m.find("offset 60 is out of range"), std::string::npos) << m;
  EXPECT_NE(m.find("gpiochip0 [pinctrl-bcm2711] has 58 lines (offsets 0..57)"), std::string::npos) << m;
  // The same chip by its label, and a line in range, starts.
  s.barrier = {"pinctrl-bcm2711", 57, false};
  GpiodTrigger by_label(s);
  EXPECT_TRUE(by_label.start());
  EXPECT_EQ(fake_gpiod_line_requested(0, 57), 1);
}

TEST_F(GpiodTriggerTest, ALineInUseIsRefusedNamingItsUserAndStopReleasesIt) {
  GpiodTrigger first(barrier_only());
  ASSERT_TRUE(first.start());
  GpiodTrigger second(barrier_only());
  const auto r = second.start();
  ASSERT_FALSE(r);
  EXPECT_NE(r.error().message.find("gpiochip0:17 is busy: requested by 'palvol-barrier'"), std::string::npos)
      << r.error().message;
  first.stop();
  EXPECT_EQ(fake_gpiod_line_requested(0, kBarrier), 0);
  EXPECT_TRUE(second.start());
}

TEST_F(GpiodTriggerTest, ASecondBarrierGivesTheSpeedFromTheTwoEdges) {
  auto s = barrier_only();
  s.second_barrier = GpioLineSettings{"gpiochip0", kSecond, false};
  s.barrier_spacing_m = 0.45;
  GpiodTrigger trig(s);
  ASSERT_TRUE(trig.start());
  const std::int64_t t1 = now_ns() - 800 * kMs;
  const std::int64_t t2 = t1 + 312'500'000;  // 0.3125 s later: 0.45 m / 0.3125 s = 1.44 m/s
  edge(kBarrier, 1, t1);
  edge(kBarrier, 0, t1 + 1 * kMs);
  edge(kBarrier, 1, t1 + 2 * kMs);
  edge(kSecond, 1, t2);
  edge(kSecond, 0, t2 + 2 * kMs);
  edge(kSecond, 1, t2 + 3 * kMs);
  edge(kBarrier, 0, t2 + 100 * kMs);  // the pallet has left the first barrier, all read in one go
  const auto got = drain(trig);
  ASSERT_EQ(got.size(), 2u);
  EXPECT_EQ(got[0].kind, Kind::PalletPresent);
  EXPECT_EQ(got[0].timestamp_ns, t1);
  EXPECT_NEAR(got[0].speed_mps, 0.45 / 0.3125, 1e-4);
  EXPECT_EQ(got[1].kind, Kind::PalletGone);
  EXPECT_EQ(got[1].timestamp_ns, t2 + 100 * kMs);
  EXPECT_TRUE(std::isnan(got[1].speed_mps));
}

TEST_F(GpiodTriggerTest, APalletThatLeavesBeforeTheSecondBarrierSeesItComesInOrderWithoutSpeed) {
  auto s = barrier_only();
  s.second_barrier = GpioLineSettings{"gpiochip0", kSecond, false};
  s.barrier_spacing_m = 0.5;
  GpiodTrigger trig(s);
  ASSERT_TRUE(trig.start());
  const std::int64_t t1 = now_ns() - 800 * kMs;
  edge(kBarrier, 1, t1);
  edge(kBarrier, 0, t1 + 100 * kMs);
  edge(kSecond, 1, t1 + 300 * kMs);  // too late for that pass: no speed from it
  const auto got = drain(trig);
  ASSERT_EQ(got.size(), 2u);
  EXPECT_EQ(got[0].kind, Kind::PalletPresent);
  EXPECT_EQ(got[0].timestamp_ns, t1);
  EXPECT_TRUE(std::isnan(got[0].speed_mps));
  EXPECT_EQ(got[1].kind, Kind::PalletGone);
  EXPECT_EQ(got[1].timestamp_ns, t1 + 100 * kMs);
}

TEST_F(GpiodTriggerTest, WithoutTheSecondBarrierThePresentComesAfterItsTimeoutWithoutSpeed) {
  auto s = barrier_only();
  s.second_barrier = GpioLineSettings{"gpiochip0", kSecond, false};
  s.barrier_spacing_m = 0.5;
  s.second_barrier_timeout = 80ms;
  GpiodTrigger trig(s);
  ASSERT_TRUE(trig.start());
  const std::int64_t t1 = now_ns();
  edge(kBarrier, 1, t1);
  TriggerEvent e;
  ASSERT_EQ(trig.wait(e, 2000ms), TriggerWait::Event);
  const std::int64_t back = now_ns();
  EXPECT_EQ(e.kind, Kind::PalletPresent);
  EXPECT_EQ(e.timestamp_ns, t1);
  EXPECT_TRUE(std::isnan(e.speed_mps));
  EXPECT_GE(back - t1, 80 * kMs);
  EXPECT_LT(back - t1, 180 * kMs);
}

TEST_F(GpiodTriggerTest, ThePalletPresentPulsesTheCameraOutputForTheConfiguredWidth) {
  for (const auto width : {2000us, 12000us}) {
    auto s = barrier_only();
    s.camera_output = GpioLineSettings{"gpiochip0", kCamera, false};
    s.output_pulse = width;
    GpiodTrigger trig(s);
    ASSERT_TRUE(trig.start());
    const std::int64_t t0 = now_ns() - 100 * kMs;
    edge(kBarrier, 1, t0);
    TriggerEvent e;
    ASSERT_EQ(trig.wait(e, 100ms), TriggerWait::Event);
    const std::int64_t back = now_ns();
    ASSERT_EQ(e.kind, Kind::PalletPresent);
    std::int64_t t[8];
    int v[8];
    ASSERT_EQ(fake_gpiod_output_history(0, kCamera, t, v, 8), 3);  // requested low, high, low
    EXPECT_EQ(v[0], 0);
    EXPECT_EQ(v[1], 1);
    EXPECT_EQ(v[2], 0);
    const std::int64_t w = std::chrono::nanoseconds(width).count();
    EXPECT_GE(t[2] - t[1], w);
    EXPECT_LT(t[2] - t[1], w + 20 * kMs);
    EXPECT_LE(t[2], back);  // the pulse is over when the event is handed out
    // PalletGone pulses nothing.
    edge(kBarrier, 0, t0 + 50 * kMs);
    ASSERT_EQ(trig.wait(e, 100ms), TriggerWait::Event);
    EXPECT_EQ(e.kind, Kind::PalletGone);
    EXPECT_EQ(fake_gpiod_output_history(0, kCamera, t, v, 8), 3);
  }
}

TEST_F(GpiodTriggerTest, WaitReturnsTimeoutWithinItsTimeout) {
  GpiodTrigger trig(barrier_only());
  ASSERT_TRUE(trig.start());
  TriggerEvent e;
  std::int64_t t = now_ns();
  EXPECT_EQ(trig.wait(e, 0ms), TriggerWait::Timeout);
  EXPECT_LT(now_ns() - t, 10 * kMs);
  t = now_ns();
  EXPECT_EQ(trig.wait(e, 40ms), TriggerWait::Timeout);
  const std::int64_t took = now_ns() - t;
  EXPECT_GE(took, 40 * kMs);
  EXPECT_LT(took, 80 * kMs);
  // Also while an edge is pending: it is confirmed or not, but the wait still ends on time.
  auto s = barrier_only();
  s.debounce = 500ms;
  s.barrier.offset = kBarrier + 1;
  GpiodTrigger slow(s);
  ASSERT_TRUE(slow.start());
  edge(kBarrier + 1, 1, now_ns());
  t = now_ns();
  EXPECT_EQ(slow.wait(e, 40ms), TriggerWait::Timeout);
  EXPECT_LT(now_ns() - t, 80 * kMs);
}

TEST_F(GpiodTriggerTest, PollFdIsReadableOnAnEdgeAndWhenItsDebounceTimeRunsOut) {
  auto s = barrier_only();
  s.debounce = 50ms;
  GpiodTrigger trig(s);
  ASSERT_TRUE(trig.start());
  const int fd = trig.poll_fd();
  ASSERT_GE(fd, 0);
  EXPECT_FALSE(readable(fd, 0));
  const std::int64_t t0 = now_ns();
  edge(kBarrier, 1, t0);
  EXPECT_TRUE(readable(fd, 0));  // the edge
  TriggerEvent e;
  EXPECT_EQ(trig.wait(e, 0ms), TriggerWait::Timeout);  // read, not yet confirmed
  EXPECT_FALSE(readable(fd, 0));
  EXPECT_TRUE(readable(fd, 1000));  // the debounce time ran out
  EXPECT_GE(now_ns() - t0, 50 * kMs);
  ASSERT_EQ(trig.wait(e, 0ms), TriggerWait::Event);
  EXPECT_EQ(e.timestamp_ns, t0);
}

TEST_F(GpiodTriggerTest, RealtimeStampedEventsFromAnOldKernelAreBroughtOntoTheMonotonicClock) {
  GpiodTrigger trig(barrier_only());
  ASSERT_TRUE(trig.start());
  const std::int64_t mono = now_ns(), real = realtime_ns();
  edge(kBarrier, 1, real - 100 * kMs);
  edge(kBarrier, 0, real - 40 * kMs);
  const auto got = drain(trig);
  ASSERT_EQ(got.size(), 2u);
  EXPECT_NEAR(static_cast<double>(got[0].timestamp_ns), static_cast<double>(mono - 100 * kMs), 5e6);
  EXPECT_EQ(got[1].timestamp_ns - got[0].timestamp_ns, 60 * kMs);
}

TEST_F(GpiodTriggerTest, SettingsThatCannotWorkAreRefusedAtStart) {
  auto s = barrier_only();
  s.second_barrier = GpioLineSettings{"gpiochip0", kSecond, false};
  s.barrier_spacing_m = 0;
  auto r = GpiodTrigger(s).start();
  ASSERT_FALSE(r);
  EXPECT_NE(r.error().message.find("barrier_spacing_m"), std::string::npos) << r.error().message;
  s = barrier_only();
  s.camera_output = GpioLineSettings{"gpiochip0", kCamera, false};
  s.output_pulse = 200ms;
  r = GpiodTrigger(s).start();
  ASSERT_FALSE(r);
  EXPECT_NE(r.error().message.find("output_pulse"), std::string::npos) << r.error().message;
}

TEST_F(GpiodTriggerTest, WaitDoesNotAllocateAfterStart) {
  // The counter sees allocations (or this test could not fail).
  void* (*volatile do_malloc)(std::size_t) = std::malloc;
  {
    const testing::AllocationCounter probe;
    std::free(do_malloc(64));
    ASSERT_EQ(probe.count(), 1);
  }

  auto s = barrier_only();
  s.second_barrier = GpioLineSettings{"gpiochip0", kSecond, false};
  s.barrier_spacing_m = 0.5;
  s.second_barrier_timeout = 250ms;
  s.camera_output = GpioLineSettings{"gpiochip0", kCamera, false};
  GpiodTrigger trig(s);
  ASSERT_TRUE(trig.start());
  std::size_t allocations = 0;
  std::size_t events = 0;
  std::array<float, 8> speeds{};
  TriggerEvent e;
  auto wait_counted = [&](std::chrono::milliseconds timeout) {
    const testing::AllocationCounter count;
    const TriggerWait w = trig.wait(e, timeout);
    allocations += static_cast<std::size_t>(count.count());
    if (w == TriggerWait::Event) speeds[events++] = e.speed_mps;
    return w;
  };
  // A pass with speed, chatter on the way in and out.
  std::int64_t t = now_ns() - 500 * kMs;
  edge(kBarrier, 1, t);
  edge(kBarrier, 0, t + 1 * kMs);
  edge(kBarrier, 1, t + 2 * kMs);
  edge(kSecond, 1, t + 200 * kMs);
  edge(kBarrier, 0, t + 300 * kMs);
  edge(kBarrier, 1, t + 301 * kMs);
  edge(kBarrier, 0, t + 302 * kMs);
  while (wait_counted(20ms) == TriggerWait::Event) {}
  // A pass the second barrier misses (the held event's timeout and its warning), live.
  edge(kSecond, 0, now_ns());
  edge(kBarrier, 1, now_ns());
  while (wait_counted(400ms) == TriggerWait::Event) {}
  ASSERT_EQ(events, 3u);
  EXPECT_NEAR(speeds[0], 0.5 / 0.2, 1e-4);  // present with speed, gone, present without
  EXPECT_TRUE(std::isnan(speeds[1]));
  EXPECT_TRUE(std::isnan(speeds[2]));
  EXPECT_EQ(allocations, 0u);
}

TEST(SoftwareTrigger, DeliversTheSameEventsAndItsPollFdBecomesReadable) {
  SoftwareTrigger trig;
  TriggerEvent e;
  EXPECT_FALSE(trig.fire(Kind::PalletPresent));  // not started
  EXPECT_EQ(trig.wait(e, 0ms), TriggerWait::Error);
  ASSERT_TRUE(trig.start());
  const int fd = trig.poll_fd();
  ASSERT_GE(fd, 0);
  EXPECT_FALSE(readable(fd, 0));
  const std::int64_t before = now_ns();
  std::thread plc([&] { EXPECT_TRUE(trig.fire(Kind::PalletPresent)); });
  EXPECT_TRUE(readable(fd, 1000));
  plc.join();
  const std::int64_t after = now_ns();
  {
    const testing::AllocationCounter count;
    ASSERT_EQ(trig.wait(e, 0ms), TriggerWait::Event);
    EXPECT_EQ(count.count(), 0);
  }
  EXPECT_EQ(e.kind, Kind::PalletPresent);
  EXPECT_EQ(e.source, TriggerEvent::Source::Software);
  EXPECT_GE(e.timestamp_ns, before);
  EXPECT_LE(e.timestamp_ns, after);
  EXPECT_TRUE(std::isnan(e.speed_mps));
  EXPECT_TRUE(trig.pallet_present());

  ASSERT_TRUE(trig.fire(Kind::PalletGone, 1234));
  ASSERT_EQ(trig.wait(e, 100ms), TriggerWait::Event);
  EXPECT_EQ(e.kind, Kind::PalletGone);
  EXPECT_EQ(e.timestamp_ns, 1234);
  EXPECT_FALSE(trig.pallet_present());

  const std::int64_t t = now_ns();
  EXPECT_EQ(trig.wait(e, 30ms), TriggerWait::Timeout);
  EXPECT_GE(now_ns() - t, 30 * kMs);
  EXPECT_LT(now_ns() - t, 70 * kMs);
  trig.stop();
  EXPECT_FALSE(trig.fire(Kind::PalletPresent));
  EXPECT_EQ(trig.poll_fd(), -1);
}

}  // namespace
}  // namespace palvol
