#include "cycle.hpp"

#include "palvol/platform/log.hpp"

#include <algorithm>
#include <cmath>
#include <numbers>

namespace palvol::daemon {

const char* state_name(CycleState s) {
  switch (s) {
    case CycleState::Idle: return "idle";
    case CycleState::PalletPresent: return "pallet-present";
    case CycleState::Capture: return "capture";
    case CycleState::Compute: return "compute";
    case CycleState::Published: return "published";
    case CycleState::WaitingAck: return "waiting-ack";
    case CycleState::Fault: return "fault";
  }
  return "?";
}

const char* fault_name(FaultCode f) {
  switch (f) {
    case FaultCode::None: return "none";
    case FaultCode::CameraMissing: return "camera-missing";
    case FaultCode::CaptureIncomplete: return "capture-incomplete";
    case FaultCode::CalibrationMissing: return "calibration-missing";
    case FaultCode::JournalFailed: return "journal-failed";
    case FaultCode::ComputeOverrun: return "compute-overrun";
    case FaultCode::CalibrationDrift: return "calibration-drift";
  }
  return "?";
}

Cycle::Cycle(Pipeline& pipeline, FrameSource& source, Journal& journal, const CycleOptions& options, JournalState restored,
             Clock::time_point now)
    : pipeline_(pipeline), source_(source), journal_(journal), options_(options) {
  last_sequence_ = restored.last_sequence;
  last_acked_ = restored.last_acked;
  // Results the PLC had not taken before a restart come back first, with their numbers.
  queue_.reserve(std::max<std::size_t>(static_cast<std::size_t>(options.queue_depth), restored.unacked.size()));
  for (const auto& r : restored.unacked) queue_.push_back(r);
  frames_.resize(static_cast<std::size_t>(pipeline.geometry().camera_count));
  calibration_ok_ = source.check() != FaultCode::CalibrationMissing;
  next_pass_ = now + options.pass_interval;
  state_ = queue_.empty() ? CycleState::Idle : CycleState::WaitingAck;
}

void Cycle::set_options(const CycleOptions& o) {
  options_ = o;
  // reserve() only allocates when the depth grows; this runs on SIGHUP, not per cycle.
  queue_.reserve(static_cast<std::size_t>(o.queue_depth));
}

std::uint16_t Cycle::status_word() const {
  std::uint16_t w = 0;
  const bool room = queue_.size() < static_cast<std::size_t>(options_.queue_depth);
  if ((state_ == CycleState::Idle || state_ == CycleState::WaitingAck) && room) w |= kStatusReady;
  if (state_ == CycleState::Capture || state_ == CycleState::Compute) w |= kStatusMeasuring;
  if (state_ == CycleState::PalletPresent || state_ == CycleState::Capture || state_ == CycleState::Compute)
    w |= kStatusPalletPresent;
  if (state_ == CycleState::Fault) w |= kStatusFault;
  if (calibration_ok_) w |= kStatusCalibrationOk;
  if (!queue_.empty()) {
    w |= kStatusResultAvailable;
    if (queue_.front().valid) w |= kStatusResultValid;
  }
  if (overrun_) w |= kStatusOverrun;
  if (refused_ != TriggerRefusal::None) w |= kStatusTriggerRefused;
  if (!queue_.empty() && queue_.front().legal) w |= kStatusLegal;
  return w;
}

bool Cycle::busy() const {
  return state_ == CycleState::PalletPresent || state_ == CycleState::Capture || state_ == CycleState::Compute ||
         state_ == CycleState::Published ||
         (trigger_pending_ && (state_ == CycleState::Idle || state_ == CycleState::WaitingAck));
}

TriggerRefusal Cycle::trigger(std::int64_t timestamp_ns, const LoadId& load_id) {
  ++triggers_;
  if (state_ == CycleState::Fault) return refuse(TriggerRefusal::Fault, load_id, triggers_);
  if (trigger_pending_ || (state_ != CycleState::Idle && state_ != CycleState::WaitingAck))
    return refuse(TriggerRefusal::Measuring, load_id, triggers_);
  if (queue_.size() >= static_cast<std::size_t>(options_.queue_depth))
    return refuse(TriggerRefusal::QueueFull, load_id, triggers_);
  trigger_pending_ = true;
  trigger_ns_ = timestamp_ns;
  pallet_trigger_ = triggers_;
  pallet_load_id_ = load_id;
  refused_ = TriggerRefusal::None;
  return TriggerRefusal::None;
}

void Cycle::close_refusal_window(Clock::time_point now) {
  if (now - refusal_window_ < kRefusalWindow) return;
  if (refusals_unlogged_ > 0)
    log(LogCategory::Cycle, LogLevel::Warning, "%u more refused triggers neither logged nor journaled in %lld s",
        refusals_unlogged_,
        static_cast<long long>(std::chrono::duration_cast<std::chrono::seconds>(now - refusal_window_).count()));
  refusal_window_ = now;
  refusal_lines_ = 0;
  refusals_unlogged_ = 0;
}

TriggerRefusal Cycle::refuse(TriggerRefusal why, const LoadId& load_id, std::uint32_t trigger) {
  refused_ = why;
  if (why == TriggerRefusal::QueueFull) {
    // The pallet passes unmeasured: the PLC has not taken the queued results.
    overrun_ = true;
    ++overruns_;
  }
  close_refusal_window(Clock::now());
  // A flood (a client repeating the trigger command during a fault) costs one line and one
  // fsync'ed event each for the first kRefusalLines of a window, then a count.
  if (refusal_lines_ >= kRefusalLines) {
    ++refusals_unlogged_;
    return why;
  }
  ++refusal_lines_;
  char id[kLoadIdChars + 1];
  load_id_text(load_id, id);
  if (why == TriggerRefusal::QueueFull)
    log(LogCategory::Cycle, LogLevel::Warning,
        "overrun %u: trigger %u refused (queue-full), load ID \"%s\": a pallet passed unmeasured, %zu results wait for "
        "the PLC's acknowledgement",
        overruns_, trigger, id, queue_.size());
  else if (why == TriggerRefusal::Fault)
    log(LogCategory::Cycle, LogLevel::Warning,
        "trigger %u refused (fault), load ID \"%s\": fault %u (%s); the pallet is not measured", trigger, id,
        static_cast<unsigned>(fault_), fault_name(fault_));
  else
    log(LogCategory::Cycle, LogLevel::Warning, "trigger %u refused (%s), load ID \"%s\": %s%s", trigger, refusal_name(why), id,
        trigger_pending_ ? "a trigger waits to be taken" : "the cycle is in ", trigger_pending_ ? "" : state_name(state_));
  JournalRecord e;
  e.kind = RecordKind::Event;
  e.sequence = last_sequence_;
  e.time_ns = std::chrono::duration_cast<std::chrono::nanoseconds>(std::chrono::system_clock::now().time_since_epoch()).count();
  e.trigger_count = trigger;
  e.refusal = why;
  e.fault_code = static_cast<std::uint16_t>(fault_);
  e.load_id = load_id;
  e.last_acked = last_acked_;
  // Like an acknowledgement's, an event that does not reach the disk costs no result: not a fault
  // (the journal logs its failure).
  (void)journal_.append(e, queue_, last_sequence_, last_acked_);
  return why;
}

void Cycle::fault_pallet(FaultCode f, Clock::time_point now) {
  enter_fault(f, now);
  (void)refuse(TriggerRefusal::Fault, pallet_load_id_, pallet_trigger_);
}

void Cycle::enter_fault(FaultCode f, Clock::time_point now) {
  fault_ = f;
  state_ = CycleState::Fault;
  trigger_pending_ = false;  // a pallet taken but not yet measured is gone by the time the fault clears
  next_retry_ = now + options_.fault_retry;
  if (f == FaultCode::CalibrationMissing) calibration_ok_ = false;
}

CycleEvent Cycle::monitor(Clock::time_point now) {
  close_refusal_window(now);
  if (state_ != CycleState::Idle && state_ != CycleState::WaitingAck) return CycleEvent::None;
  const FaultCode f = source_.check();
  calibration_ok_ = f != FaultCode::CalibrationMissing;
  if (f == FaultCode::None) return CycleEvent::None;
  enter_fault(f, now);
  return CycleEvent::FaultRaised;
}

bool Cycle::count_drift(const Measurement& m, bool is_result, Clock::time_point now) {
  if (m.reasons & kCalibrationDrift)
    ++drifted_;
  else if (is_result)
    drifted_ = 0;
  if (options_.drift_fault_after <= 0 || drifted_ < options_.drift_fault_after) return false;
  log(LogCategory::Cycle, LogLevel::Error, "%d in a row with calibration-drift (camera %d, %.1f mm): a camera has moved",
      drifted_, m.drift_camera, static_cast<double>(m.drift_mm));
  drift_latched_ = true;
  drift_calibration_ = source_.calibration_id();
  drift_cleared_ = false;
  enter_fault(FaultCode::CalibrationDrift, now);
  return true;
}

CycleEvent Cycle::check_drift(Clock::time_point now) {
  if (options_.drift_check_interval.count() <= 0 || state_ != CycleState::Idle || trigger_pending_ || now < next_drift_check_)
    return CycleEvent::None;
  next_drift_check_ = now + options_.drift_check_interval;
  // A frame set of the arch as it is now. A capture that fails is the cameras' business (check());
  // the pose check tries again in a few seconds (at start the cameras may not stream yet).
  if (source_.capture(frames_, std::chrono::duration_cast<std::chrono::nanoseconds>(now.time_since_epoch()).count()) !=
      FaultCode::None) {
    next_drift_check_ = now + std::min<std::chrono::nanoseconds>(options_.drift_check_interval, std::chrono::seconds(5));
    return CycleEvent::None;
  }
  pipeline_.measure(frames_, 0, idle_);
  if (idle_.reasons & kCalibrationDrift)
    log(LogCategory::Cycle, LogLevel::Warning, "between pallets: camera %d is out of its calibrated pose (%.1f mm on the load)",
        idle_.drift_camera, static_cast<double>(idle_.drift_mm));
  return count_drift(idle_, false, now) ? CycleEvent::FaultRaised : CycleEvent::None;
}

void Cycle::clear_fault(Clock::time_point now) {
  overrun_ = false;
  refused_ = TriggerRefusal::None;
  if (state_ == CycleState::Fault) next_retry_ = now;  // re-check the cause at the next step
  drift_cleared_ = drift_latched_;
}

AckResult Cycle::ack(std::uint32_t sequence) {
  if (!queue_.empty() && queue_.front().sequence == sequence) {
    JournalRecord a;
    a.kind = RecordKind::Ack;
    a.sequence = sequence;
    a.time_ns = std::chrono::duration_cast<std::chrono::nanoseconds>(std::chrono::system_clock::now().time_since_epoch()).count();
    // An ack that does not reach the disk only means the result is published again after a
    // restart (same sequence number, which the PLC recognises), so it is not a fault by itself.
    const auto s = journal_.append(a, std::span(queue_).subspan(1), last_sequence_, sequence);
    (void)s;
    last_acked_ = sequence;
    queue_.erase(queue_.begin());  // N <= 64 records: shifting them is cheaper than a ring's bookkeeping
    return AckResult::Taken;
  }
  // A PLC that repeats its write (its reply was lost) must not get an error for it.
  if (sequence != 0 && sequence <= last_acked_) return AckResult::AlreadyTaken;
  return AckResult::NotPublished;
}

// The result's extension: the load ID latched at its trigger, the load's placement on the pallet,
// its legal-for-trade verdict.
void Cycle::fill_extension() {
  JournalRecord& p = pending_;
  p.extended = true;
  p.load_id = pallet_load_id_;
  p.trigger_count = pallet_trigger_;
  p.speed_mm_s = kNotKnown;  // the pallet stands under the arch: no speed is measured
  const auto i16 = [](double v) { return static_cast<std::int16_t>(std::clamp(std::lround(v), -32767L, 32767L)); };
  const Measurement::Placement& pl = measurement_.placement;
  for (int i = 0; i < 2; ++i) p.offset_mm[i] = pl.known ? i16(pl.offset_m[i] * 1000.0) : kNotKnown;
  p.rotation_01deg = pl.known ? i16(pl.rotation_rad * 1800.0 / std::numbers::pi) : kNotKnown;
  for (int i = 0; i < 4; ++i) p.overhang_mm[i] = pl.known ? i16(pl.overhang_m[static_cast<std::size_t>(i)] * 1000.0) : kNotKnown;
  const LegalVerdict v = legal_for_trade(measurement_, options_.reported, options_.legal, p.calibration_id);
  p.legal = v.legal ? 1 : 0;
  p.legal_why_not = v.why_not;
  std::copy(std::begin(v.rounded_mm), std::end(v.rounded_mm), p.rounded_mm);
}

void Cycle::after_result() { state_ = queue_.empty() ? CycleState::Idle : CycleState::WaitingAck; }

CycleEvent Cycle::step(Clock::time_point now) {
  fault_published_ = false;
  if (options_.pass_interval.count() > 0 && now >= next_pass_) {
    next_pass_ = now + options_.pass_interval;
    if (!trigger_pending_) (void)trigger();  // a pending barrier edge is this pass
  }
  switch (state_) {
    case CycleState::Idle:
    case CycleState::WaitingAck: {
      if (queue_.empty()) state_ = CycleState::Idle;
      if (!trigger_pending_) return CycleEvent::None;
      trigger_pending_ = false;
      // steady_clock is CLOCK_MONOTONIC, the clock every device timestamp is brought onto.
      capture_ns_ =
          trigger_ns_ != 0 ? trigger_ns_ : std::chrono::duration_cast<std::chrono::nanoseconds>(now.time_since_epoch()).count();
      // Checked when the trigger came; again here since a SIGHUP may have made the queue shorter.
      if (queue_.size() >= static_cast<std::size_t>(options_.queue_depth)) {
        (void)refuse(TriggerRefusal::QueueFull, pallet_load_id_, pallet_trigger_);
        return CycleEvent::None;
      }
      const FaultCode f = source_.check();
      calibration_ok_ = f != FaultCode::CalibrationMissing;
      if (f != FaultCode::None) {
        fault_pallet(f, now);
        return CycleEvent::FaultRaised;
      }
      state_ = CycleState::PalletPresent;
      log(LogCategory::Cycle, LogLevel::Debug, "trigger at %lld ns (monotonic): measuring", static_cast<long long>(capture_ns_));
      return CycleEvent::None;
    }
    case CycleState::PalletPresent:
      // With a light curtain this state lasts until the pallet stands still; the simulated
      // pallet is in place at once.
      state_ = CycleState::Capture;
      return CycleEvent::None;
    case CycleState::Capture: {
      const FaultCode f = source_.capture(frames_, capture_ns_);
      if (f != FaultCode::None) {
        fault_pallet(f, now);
        return CycleEvent::FaultRaised;
      }
      pending_ = JournalRecord{};
      pending_.time_ns =
          std::chrono::duration_cast<std::chrono::nanoseconds>(std::chrono::system_clock::now().time_since_epoch()).count();
      state_ = CycleState::Compute;
      return CycleEvent::None;
    }
    case CycleState::Compute: {
      const auto t0 = Clock::now();
      pipeline_.measure(frames_, options_.methods, measurement_);
      const auto took = Clock::now() - t0;
      const MethodResult& r = measurement_.result(options_.reported);
      pending_.kind = RecordKind::Result;
      pending_.sequence = last_sequence_ + 1;
      pending_.volume_cm3 = static_cast<std::uint32_t>(std::clamp(std::lround(r.volume_m3 * 1e6), 0L, 4'000'000'000L));
      // To the millimetre as the legal-for-trade block rounds to its interval, so that with d = 1
      // both give the same number.
      const auto mm = [](float m) {
        return static_cast<std::uint16_t>(std::clamp(round_to_interval(static_cast<double>(m) * 1000.0, 1), 0.0, 65535.0));
      };
      pending_.length_mm = mm(r.dims.length_m);
      pending_.width_mm = mm(r.dims.width_m);
      pending_.height_mm = mm(r.dims.height_m);
      pending_.valid = measurement_.valid() && r.computed ? 1 : 0;
      pending_.method = static_cast<std::uint8_t>(options_.reported);
      pending_.reasons = measurement_.reasons;
      pending_.compute_time_100us =
          static_cast<std::uint16_t>(std::clamp(std::lround(measurement_.times.total_ms * 10.0f), 0L, 65535L));
      pending_.calibration_id = source_.calibration_id();
      pending_.drift_camera = static_cast<std::uint8_t>(measurement_.drift_camera + 1);
      pending_.drift_100um = static_cast<std::uint16_t>(std::clamp(std::lround(measurement_.drift_mm * 10.0f), 0L, 65535L));
      fill_extension();
      // Journaled and fsync'ed before anyone can read it: a published result is never lost.
      if (journal_.append(pending_, queue_, last_sequence_, last_acked_) != JournalStatus::Ok) {
        enter_fault(FaultCode::JournalFailed, now);
        return CycleEvent::FaultRaised;
      }
      last_sequence_ = pending_.sequence;
      if (count_drift(measurement_, true, now)) {
        queue_.push_back(pending_);  // published all the same, flagged
        fault_published_ = true;
        return CycleEvent::FaultRaised;
      }
      if (took > options_.compute_budget) {
        queue_.push_back(pending_);
        enter_fault(FaultCode::ComputeOverrun, now);
        fault_published_ = true;
        return CycleEvent::FaultRaised;
      }
      state_ = CycleState::Published;
      return CycleEvent::None;
    }
    case CycleState::Published:
      queue_.push_back(pending_);  // capacity reserved: checked against queue_depth before capture
      state_ = CycleState::WaitingAck;
      return CycleEvent::Published;
    case CycleState::Fault: {
      if (now < next_retry_) return CycleEvent::None;
      const FaultCode f = source_.check();
      calibration_ok_ = f != FaultCode::CalibrationMissing;
      if (f != FaultCode::None) {
        fault_ = f;
        next_retry_ = now + options_.fault_retry;
        return CycleEvent::None;
      }
      // A drift stays until a new calibration is in force or a person clears it, also when
      // another fault came and went meanwhile.
      if (drift_latched_ && !drift_cleared_ && source_.calibration_id() == drift_calibration_) {
        fault_ = FaultCode::CalibrationDrift;
        next_retry_ = now + options_.fault_retry;
        return CycleEvent::None;
      }
      if (drift_latched_) drift_latched_ = false, drifted_ = 0;
      // Journal and compute faults have no standing cause to check: the next cycle tries again.
      fault_ = FaultCode::None;
      after_result();
      return CycleEvent::Recovered;
    }
  }
  return CycleEvent::None;
}

}  // namespace palvol::daemon
