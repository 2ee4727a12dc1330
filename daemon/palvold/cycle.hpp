// The measuring cycle as an explicit state machine (docs/modbus.md has the PLC's view of it):
//
//   Idle -> PalletPresent -> Capture -> Compute -> Published -> WaitingAck -> Idle
//   Idle, Capture, Compute -> Fault (a code) -> Idle or WaitingAck, by itself once the cause is gone
//
// step() makes at most one transition, never blocks, never allocates and never throws; the main
// loop calls it whenever it wakes. Results wait in a fixed-capacity queue until the PLC
// acknowledges them; a pallet that comes while the queue is full is an overrun.
#pragma once

#include "journal.hpp"
#include "legal.hpp"

#include "palvol/pipeline/pipeline.hpp"

#include <chrono>
#include <cstdint>
#include <span>
#include <vector>

namespace palvol::daemon {

enum class CycleState : std::uint8_t {
  Idle = 0,
  PalletPresent = 1,
  Capture = 2,
  Compute = 3,
  Published = 4,
  WaitingAck = 5,
  Fault = 6
};
[[nodiscard]] const char* state_name(CycleState s);

// Published on Modbus (input register 1); docs/modbus.md lists them.
enum class FaultCode : std::uint16_t {
  None = 0,
  CameraMissing = 1,       // a camera does not answer
  CaptureIncomplete = 2,   // a frame set came back without every camera's frame
  CalibrationMissing = 3,  // the calibration file is gone or unreadable
  JournalFailed = 4,       // a record could not be written and fsync'ed: nothing is published unjournaled
  ComputeOverrun = 5,      // the pipeline took longer than cycle.compute_budget_s
  CalibrationDrift = 6,    // cycle.drift_fault_after results (or checks between pallets) in a row said calibration-drift
};
[[nodiscard]] const char* fault_name(FaultCode f);

// Where frames come from: the arch's cameras, whatever their backend (arch_source.hpp), or a
// test's stand-in.
class FrameSource {
 public:
  virtual ~FrameSource() = default;
  // Is everything needed to measure in place (cameras, calibration)? Cheap; called before every
  // capture and while a fault waits for its cause to go.
  [[nodiscard]] virtual FaultCode check() = 0;
  // One frame per camera into `frames` (the arch's camera order): the frame set nearest to
  // `trigger_ns` (CLOCK_MONOTONIC, when the pallet was seen). Bounded in time.
  [[nodiscard]] virtual FaultCode capture(std::span<FrameView> frames, std::int64_t trigger_ns) = 0;
  [[nodiscard]] virtual std::uint32_t calibration_id() const = 0;
};

// Status word bits (input register 0).
enum StatusBit : std::uint16_t {
  kStatusReady = 1u << 0,        // a trigger now starts a measurement
  kStatusMeasuring = 1u << 1,    // capture or compute in progress
  kStatusResultValid = 1u << 2,  // the published result is valid (quality)
  kStatusFault = 1u << 3,
  kStatusCalibrationOk = 1u << 4,
  kStatusPalletPresent = 1u << 5,
  kStatusResultAvailable = 1u << 6,  // a result is published and waits for its acknowledgement
  kStatusOverrun = 1u << 7,          // a pallet came while the queue was full (latched; clear fault)
  kStatusTriggerRefused = 1u << 8,   // the last trigger was refused (reason in register 24; latched)
  kStatusLegal = 1u << 9,            // the published result is legal for trade
};

enum class CycleEvent : std::uint8_t { None, Published, FaultRaised, Recovered };
enum class AckResult : std::uint8_t { Taken, AlreadyTaken, NotPublished };

struct CycleOptions {
  int queue_depth = 4;
  MethodMask methods = kAllMethods;
  VolumeMethod reported = VolumeMethod::HeightMap;
  std::chrono::nanoseconds compute_budget = std::chrono::seconds(2);
  std::chrono::nanoseconds fault_retry = std::chrono::seconds(1);
  std::chrono::nanoseconds pass_interval{0};  // a measurement this often without a trigger; 0 = none
  // Results with kCalibrationDrift in a row (checks between pallets count too) that raise the
  // fault; 0 = never.
  int drift_fault_after = 3;
  std::chrono::nanoseconds drift_check_interval = std::chrono::seconds(60);  // the pose check between pallets; 0 = none
  LegalSettings legal;                                                       // [legal]: each result's legal-for-trade verdict
};

class Cycle {
 public:
  using Clock = std::chrono::steady_clock;

  // `restored` carries the journal's sequence numbers and unacknowledged results (restart).
  Cycle(Pipeline& pipeline, FrameSource& source, Journal& journal, const CycleOptions& options, JournalState restored,
        Clock::time_point now);

  // A pallet is there (light barrier, Modbus command, automatic pass). `timestamp_ns`: when it was
  // seen, CLOCK_MONOTONIC; 0 = now (when step() takes the trigger). `load_id`: the PLC's, latched
  // for this pallet. Counted, then taken, or refused: during a fault, while a pallet is measured
  // (or a trigger waits), or with the queue full (an overrun); a trigger taken whose capture then
  // faults is refused after the fact (fault). A refusal is flagged until the next trigger taken
  // or clear_fault(), and logged and journaled as an event, at most kRefusalLines a
  // kRefusalWindow (the rest counted in one line). Never blocks but for the event's write, never
  // allocates.
  TriggerRefusal trigger(std::int64_t timestamp_ns = 0, const LoadId& load_id = {});
  // Leaves a fault at once if its cause is gone; clears the overrun flag. A calibration-drift
  // fault goes only with a new calibration in force, or with this (a person has looked).
  void clear_fault(Clock::time_point now);
  [[nodiscard]] AckResult ack(std::uint32_t sequence);

  CycleEvent step(Clock::time_point now);
  // Between pallets (Idle, WaitingAck): checks the frame source, so a camera that went away or a
  // calibration that vanished shows on Modbus at once, not only when the next pallet comes. The
  // daemon calls it once a second and at start. Never blocks, never allocates.
  CycleEvent monitor(Clock::time_point now);
  // Between pallets (Idle, no trigger waiting), every drift_check_interval and at start: the
  // cameras' poses checked on a frame set of the arch as it stands (the pipeline's pose check,
  // without the volume), so a knocked camera is found before the next pallet. A finding counts
  // towards drift_fault_after like a flagged result; a check without one does not reset the count
  // (an empty arch shows no load, so none of what only the overlap sees). The daemon calls it
  // after monitor(), once a calibration that check() found new is applied, and not while a
  // barrier's trigger waits for its delay. Blocks for a capture at most, never allocates.
  CycleEvent check_drift(Clock::time_point now);
  // True while step() has work to do without waiting for anything.
  [[nodiscard]] bool busy() const;

  [[nodiscard]] CycleState state() const { return state_; }
  [[nodiscard]] FaultCode fault() const { return fault_; }
  [[nodiscard]] std::uint16_t status_word() const;
  [[nodiscard]] const JournalRecord* published() const { return queue_.empty() ? nullptr : &queue_.front(); }
  [[nodiscard]] std::size_t queued() const { return queue_.size(); }
  [[nodiscard]] std::uint32_t overruns() const { return overruns_; }
  [[nodiscard]] std::uint32_t triggers() const { return triggers_; }  // received, taken or not
  [[nodiscard]] TriggerRefusal refused() const { return refused_; }   // latched; None after a trigger taken
  [[nodiscard]] std::uint32_t last_sequence() const { return last_sequence_; }
  [[nodiscard]] std::uint32_t last_acked() const { return last_acked_; }
  [[nodiscard]] const Measurement& last_measurement() const { return measurement_; }
  [[nodiscard]] const Measurement& last_drift_check() const { return idle_; }  // between pallets
  // The fault the last step() raised came with a result, published all the same (a compute
  // overrun, the result that made a calibration drift).
  [[nodiscard]] bool fault_published_result() const { return fault_published_; }
  [[nodiscard]] const JournalRecord& last_result() const { return pending_; }  // the newest result
  [[nodiscard]] float last_compute_ms() const { return measurement_.times.total_ms; }

  void set_options(const CycleOptions& o);  // SIGHUP: queue depth can only grow (fixed memory)

 private:
  static constexpr int kRefusalLines = 10;
  static constexpr auto kRefusalWindow = std::chrono::seconds(10);

  void enter_fault(FaultCode f, Clock::time_point now);
  // `trigger`: the count of the trigger refused (the latest, or the pallet's taken earlier).
  TriggerRefusal refuse(TriggerRefusal why, const LoadId& load_id, std::uint32_t trigger);
  // The window's count of refusals neither logged nor journaled, said once the window is over.
  void close_refusal_window(Clock::time_point now);
  // A fault that ends a pallet taken but not measured: the fault, and the pallet's refusal.
  void fault_pallet(FaultCode f, Clock::time_point now);
  void fill_extension();
  void after_result();
  // One more flagged result or check (`flagged`), or a result without (a reset); true when that
  // makes the fault.
  [[nodiscard]] bool count_drift(const Measurement& m, bool is_result, Clock::time_point now);

  Pipeline& pipeline_;
  FrameSource& source_;
  Journal& journal_;
  CycleOptions options_;
  CycleState state_ = CycleState::Idle;
  FaultCode fault_ = FaultCode::None;
  bool calibration_ok_ = false;
  bool trigger_pending_ = false;
  std::int64_t trigger_ns_ = 0;  // of the pending trigger; 0 = when step() takes it
  std::int64_t capture_ns_ = 0;  // of the pallet being measured
  bool overrun_ = false;
  std::uint32_t overruns_ = 0;
  std::uint32_t triggers_ = 0;        // received
  std::uint32_t pallet_trigger_ = 0;  // the count at the trigger of the pallet measured
  LoadId pallet_load_id_{};           // ... its load ID
  TriggerRefusal refused_ = TriggerRefusal::None;
  int refusal_lines_ = 0;  // logged in this window
  std::uint32_t refusals_unlogged_ = 0;
  Clock::time_point refusal_window_{};
  int drifted_ = 0;                      // results in a row with kCalibrationDrift
  bool drift_latched_ = false;           // the drift fault came and has not been cleared
  std::uint32_t drift_calibration_ = 0;  // ... the calibration in force when it came
  bool drift_cleared_ = false;           // ... clear_fault() during it
  bool fault_published_ = false;         // see fault_published_result()
  Clock::time_point next_drift_check_{};
  Measurement idle_;  // the last check between pallets
  std::uint32_t last_sequence_ = 0;
  std::uint32_t last_acked_ = 0;
  Clock::time_point next_retry_{};
  Clock::time_point next_pass_{};
  std::vector<JournalRecord> queue_;  // capacity reserved once; oldest first
  std::vector<FrameView> frames_;
  Measurement measurement_{};
  JournalRecord pending_{};
};

}  // namespace palvol::daemon
