// The light-barrier tests' fixture (test_gpiod_trigger.cpp, test_gpiod_faults.cpp): one emulated
// chip (tests/emul/fake_gpiod.cpp), edges set at chosen timestamps, events drained.
#pragma once

#include "palvol/hal/gpiod_trigger.hpp"
#include "palvol/hal/trigger.hpp"
#include "palvol/platform/clock.hpp"

#include "fake_gpiod.h"

#include <gtest/gtest.h>

#include <chrono>
#include <cstdint>
#include <vector>

namespace palvol::gpiod_test {

using namespace std::chrono_literals;
using Kind = TriggerEvent::Kind;

inline constexpr std::int64_t kMs = 1'000'000;
inline constexpr unsigned kBarrier = 17, kSecond = 27, kCamera = 22;

inline std::int64_t now_ns() { return monotonic_ns(); }

class GpiodTriggerTest : public ::testing::Test {
 protected:
  void SetUp() override {
    fake_gpiod_reset();
    ASSERT_EQ(fake_gpiod_add_chip("pinctrl-bcm2711", 58), 0);
  }
  void TearDown() override { fake_gpiod_reset(); }

  static GpiodTriggerSettings barrier_only(bool active_low = false) {
    GpiodTriggerSettings s;
    s.barrier = {"gpiochip0", kBarrier, active_low};
    s.debounce = 5ms;
    return s;
  }
  static void edge(unsigned offset, int level, std::int64_t t) {
    ASSERT_EQ(fake_gpiod_set_line(0, offset, level, t), 1) << "offset " << offset << " level " << level;
  }
  // Every event until a wait of `quiet` finds nothing.
  static std::vector<TriggerEvent> drain(Trigger& trig, std::chrono::milliseconds quiet = 30ms) {
    std::vector<TriggerEvent> got;
    TriggerEvent e;
    while (trig.wait(e, quiet) == TriggerWait::Event) got.push_back(e);
    return got;
  }
};

}  // namespace palvol::gpiod_test
