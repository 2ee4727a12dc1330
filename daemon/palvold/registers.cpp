#include "registers.hpp"

#include "palvol/platform/clock.hpp"
#include "palvol/platform/log.hpp"

#include <sys/eventfd.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cstring>
#include <mutex>

namespace palvol::daemon {

namespace {
std::uint16_t hi(std::uint32_t v) { return static_cast<std::uint16_t>(v >> 16); }
std::uint16_t lo(std::uint32_t v) { return static_cast<std::uint16_t>(v & 0xFFFFu); }
std::uint32_t u32(const InputImage& r, int at) { return (static_cast<std::uint32_t>(r[at]) << 16) | r[at + 1]; }
}  // namespace

Result<> RegisterBoard::open() {
  event_.reset(::eventfd(0, EFD_CLOEXEC | EFD_NONBLOCK));
  if (!event_) return fail(std::string("modbus: eventfd: ") + std::strerror(errno));
  return {};
}

void RegisterBoard::publish(const InputImage& image) {
  std::lock_guard lock(mutex_);
  image_ = image;
}

bool RegisterBoard::take(RegisterWrite& w) {
  std::lock_guard lock(mutex_);
  if (count_ == 0) {
    std::uint64_t n = 0;
    (void)!::read(event_.get(), &n, sizeof n);  // emptied: the next post wakes the loop again
    return false;
  }
  w = mailbox_[head_];
  head_ = (head_ + 1) % mailbox_.size();
  --count_;
  return true;
}

void RegisterBoard::fill_input(std::span<std::uint16_t, reg::kInputCount> regs) {
  std::lock_guard lock(mutex_);
  std::copy(image_.begin(), image_.end(), regs.begin());
}

std::uint8_t RegisterBoard::post(const RegisterWrite& w) {
  {
    std::lock_guard lock(mutex_);
    if (count_ == mailbox_.size()) return kExServerBusy;
    mailbox_[(head_ + count_++) % mailbox_.size()] = w;
  }
  const std::uint64_t one = 1;
  (void)!::write(event_.get(), &one, sizeof one);
  return 0;
}

std::uint8_t RegisterBoard::command(std::uint16_t value) {
  if (value == reg::kCommandTrigger) return post({RegisterWrite::Kind::Trigger, 0, monotonic_ns()});
  if (value == reg::kCommandClearFault) return post({RegisterWrite::Kind::ClearFault, 0, monotonic_ns()});
  return kExIllegalValue;
}

std::uint8_t RegisterBoard::acknowledge(std::uint32_t sequence) {
  bool published = false;
  {
    std::lock_guard lock(mutex_);
    const bool available = (image_[reg::kStatus] & kStatusResultAvailable) != 0;
    // The published result, or one taken already (a PLC that repeats its write because its reply
    // was lost must not get an error for it).
    published =
        (available && sequence == u32(image_, reg::kSequenceHi)) || (sequence != 0 && sequence <= u32(image_, reg::kLastAckedHi));
  }
  return published ? post({RegisterWrite::Kind::Ack, sequence, monotonic_ns()}) : kExIllegalValue;
}

void CycleRegisters::publish() {
  InputImage r{};
  r[reg::kStatus] = cycle_.status_word();
  r[reg::kFaultCode] = static_cast<std::uint16_t>(cycle_.fault());
  r[reg::kHeartbeat] = heartbeat;
  r[reg::kState] = static_cast<std::uint16_t>(cycle_.state());
  r[reg::kQueued] = static_cast<std::uint16_t>(cycle_.queued());
  r[reg::kOverruns] = static_cast<std::uint16_t>(std::min<std::uint32_t>(cycle_.overruns(), 65535));
  r[reg::kLastAckedHi] = hi(cycle_.last_acked());
  r[reg::kLastAckedLo] = lo(cycle_.last_acked());
  if (const JournalRecord* p = cycle_.published()) {
    r[reg::kSequenceHi] = hi(p->sequence);
    r[reg::kSequenceLo] = lo(p->sequence);
    r[reg::kVolumeHi] = hi(p->volume_cm3);
    r[reg::kVolumeLo] = lo(p->volume_cm3);
    r[reg::kLength] = p->length_mm;
    r[reg::kWidth] = p->width_mm;
    r[reg::kHeight] = p->height_mm;
    r[reg::kValidity] = p->valid;
    r[reg::kReason] = static_cast<std::uint16_t>(p->reasons & 0xFFFFu);
    r[reg::kMethod] = p->method;
    r[reg::kComputeTime] = p->compute_time_100us;
    const auto secs = static_cast<std::uint32_t>(p->time_ns / 1'000'000'000);
    r[reg::kTimeHi] = hi(secs);
    r[reg::kTimeLo] = lo(secs);
    r[reg::kCalibrationHi] = hi(p->calibration_id);
    r[reg::kCalibrationLo] = lo(p->calibration_id);
  }
  board_.publish(r);
}

void CycleRegisters::apply_writes() {
  bool any = false;
  for (RegisterWrite w; board_.take(w); any = true) {
    switch (w.kind) {
      case RegisterWrite::Kind::Trigger:
        // The software trigger: measured like a barrier's edge, through the same event path.
        if (!software_.fire(TriggerEvent::Kind::PalletPresent, w.at_ns))
          log(LogCategory::Modbus, LogLevel::Warning,
              "the trigger command was not taken (the software trigger is stopped or its queue is full)");
        break;
      case RegisterWrite::Kind::ClearFault: cycle_.clear_fault(Cycle::Clock::now()); break;
      case RegisterWrite::Kind::Ack:
        (void)cycle_.ack(w.sequence);  // checked against the image it was answered from; a repeat is AlreadyTaken
        break;
    }
  }
  if (any) publish();
}

}  // namespace palvol::daemon
