// The pallet-present trigger: a light barrier across the arch's entrance (hal/gpiod) or a software
// trigger (CLI, Modbus command). Both deliver the same events, so the measuring cycle does not
// know which one started it. Two phases like the cameras: start() may allocate and fail loudly;
// wait() then never allocates, never throws and waits at most its timeout.
#pragma once

#include "palvol/base/result.hpp"
#include "palvol/platform/unique_fd.hpp"

#include <atomic>
#include <chrono>
#include <cstdint>
#include <limits>

namespace palvol {

struct TriggerEvent {
  enum class Kind : std::uint8_t { PalletPresent, PalletGone };
  enum class Source : std::uint8_t { Barrier, Software };
  Kind kind = Kind::PalletPresent;
  // CLOCK_MONOTONIC ns of the real edge (the first edge of a debounced burst), not of the moment
  // the debounce confirmed it; for a software trigger, the moment fire() was called.
  std::int64_t timestamp_ns = 0;
  Source source = Source::Barrier;
  // Measured by a second barrier (PalletPresent only); NaN when there is none or it did not see
  // the pallet in time.
  float speed_mps = std::numeric_limits<float>::quiet_NaN();
};

enum class TriggerWait : std::uint8_t {
  Event,    // `out` holds the next event
  Timeout,  // nothing within the timeout
  Error,    // not started, or the device failed (logged once, where it happened)
};
[[nodiscard]] const char* trigger_kind_name(TriggerEvent::Kind k);

class Trigger {
 public:
  virtual ~Trigger() = default;
  // Opens the device. Start-up only: may allocate; the error names what failed and what exists.
  [[nodiscard]] virtual Result<> start() = 0;
  // Releases the device. Not concurrently with wait() (the thread that waits stops it).
  virtual void stop() = 0;
  // Readable when wait() may have something (an edge arrived, or a debounce period ran out);
  // -1 when not started. For a caller that multiplexes the trigger with other descriptors.
  [[nodiscard]] virtual int poll_fd() const = 0;
  // The next event, waiting at most `timeout` (0: only what is already there). One thread calls it.
  [[nodiscard]] virtual TriggerWait wait(TriggerEvent& out, std::chrono::milliseconds timeout) = 0;
  // Whether a pallet is in the barrier: the debounced state as of the last wait() (any thread).
  [[nodiscard]] virtual bool pallet_present() const = 0;
};

// A trigger fired by software: `palvol` commands and the PLC's Modbus command. fire() may be
// called from any thread, and from a signal handler: it is one write(2) of a small record into a
// non-blocking pipe (atomic below PIPE_BUF), whose read end is poll_fd().
class SoftwareTrigger : public Trigger {
 public:
  SoftwareTrigger();
  ~SoftwareTrigger() override;
  SoftwareTrigger(const SoftwareTrigger&) = delete;
  SoftwareTrigger& operator=(const SoftwareTrigger&) = delete;

  Result<> start() override;
  void stop() override;
  int poll_fd() const override;
  TriggerWait wait(TriggerEvent& out, std::chrono::milliseconds timeout) override;
  bool pallet_present() const override { return present_.load(std::memory_order_relaxed); }

  // Stamps the event with the monotonic clock now. False when stopped or when the pipe is full
  // (the reader has not drained it for a long time).
  bool fire(TriggerEvent::Kind kind);
  // The same with a timestamp the caller measured (CLOCK_MONOTONIC ns). The simulated arch's
  // barrier (hal/sim) overrides it: there a software trigger brings the next pallet.
  virtual bool fire(TriggerEvent::Kind kind, std::int64_t timestamp_ns);

 private:
  UniqueFd read_fd_;
  UniqueFd write_fd_;
  int pipe_errno_ = 0;
  std::atomic<bool> running_{false};
  std::atomic<bool> present_{false};
};

}  // namespace palvol
