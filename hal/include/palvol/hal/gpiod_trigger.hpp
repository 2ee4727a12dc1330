// The light barrier on a GPIO line, through libgpiod's v1 API (Debian 12 ships libgpiod 1.6).
// Debounce, the optional second barrier (speed) and the optional camera trigger output are ours;
// docs/hardware.md "Light barrier (GPIO)" has the wiring and the semantics.
#pragma once

#include "palvol/hal/trigger.hpp"

#include <chrono>
#include <memory>
#include <optional>
#include <string>

namespace palvol {

struct GpioLineSettings {
  std::string chip;         // "gpiochip0", "/dev/gpiochip0", "0" or the chip's label ("pinctrl-bcm2711")
  unsigned offset = 0;      // line offset on that chip
  bool active_low = false;  // true when the line reads low while the barrier is interrupted
};

struct GpiodTriggerSettings {
  GpioLineSettings barrier;
  // A level change counts only once the line has held it this long; chatter within it is one edge.
  std::chrono::microseconds debounce{5000};
  // A second barrier `barrier_spacing_m` behind the first, in the direction of travel: the
  // PalletPresent event then carries the speed and is delivered when the second barrier confirms,
  // or without speed `second_barrier_timeout` after the first barrier's edge.
  std::optional<GpioLineSettings> second_barrier;
  double barrier_spacing_m = 0;
  std::chrono::milliseconds second_barrier_timeout{2000};
  // An output line pulsed (active for `output_pulse`, at most 100 ms) on every PalletPresent, for
  // cameras triggered in hardware.
  std::optional<GpioLineSettings> camera_output;
  std::chrono::microseconds output_pulse{1000};
  // A barrier interrupted longer than this (a pallet left in it, a blocked beam: no further pallet
  // can be seen) is logged once as a warning, and once more when it clears; 0 = never.
  std::chrono::milliseconds stuck_after{60000};
};

class GpiodTrigger final : public Trigger {
 public:
  explicit GpiodTrigger(GpiodTriggerSettings settings);
  ~GpiodTrigger() override;
  GpiodTrigger(const GpiodTrigger&) = delete;
  GpiodTrigger& operator=(const GpiodTrigger&) = delete;

  Result<> start() override;
  void stop() override;
  int poll_fd() const override;
  TriggerWait wait(TriggerEvent& out, std::chrono::milliseconds timeout) override;
  bool pallet_present() const override;

  struct State;  // the libgpiod handles and the debounce state (hal/gpiod/gpiod_trigger.cpp)

 private:
  GpiodTriggerSettings settings_;
  std::unique_ptr<State> state_;
};

// The factory the daemon's configuration calls; nothing is opened before start().
[[nodiscard]] std::unique_ptr<Trigger> make_gpiod_trigger(GpiodTriggerSettings settings);

}  // namespace palvol
