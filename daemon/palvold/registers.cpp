#include "registers.hpp"

#include "palvol/platform/log.hpp"

#include <algorithm>

namespace palvol::daemon {

namespace {
std::uint16_t hi(std::uint32_t v) { return static_cast<std::uint16_t>(v >> 16); }
std::uint16_t lo(std::uint32_t v) { return static_cast<std::uint16_t>(v & 0xFFFFu); }
}  // namespace

void CycleRegisters::fill_input(std::span<std::uint16_t, reg::kInputCount> r) {
  std::fill(r.begin(), r.end(), std::uint16_t{0});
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
}

std::uint8_t CycleRegisters::command(std::uint16_t value) {
  if (value == reg::kCommandTrigger) {
    // The software trigger: measured like a barrier's edge, through the same event path.
    if (!software_.fire(TriggerEvent::Kind::PalletPresent))
      log(LogCategory::Modbus, LogLevel::Warning,
          "the trigger command was not taken (the software trigger is stopped or its queue is full)");
    return 0;
  }
  if (value == reg::kCommandClearFault) {
    cycle_.clear_fault(Cycle::Clock::now());
    return 0;
  }
  return kExIllegalValue;
}

std::uint8_t CycleRegisters::acknowledge(std::uint32_t sequence) {
  return cycle_.ack(sequence) == AckResult::NotPublished ? kExIllegalValue : 0;
}

}  // namespace palvol::daemon
