// The measuring cycle's state machine with a scripted frame source: every transition, the ack
// handshake and the queue, faults with codes that clear by themselves, and no allocation per cycle.
#include "cycle.hpp"
#include "registers.hpp"

#include "palvol/hal/sim/random_scene.hpp"
#include "palvol/hal/sim/renderer.hpp"

#include <gtest/gtest.h>

#include <unistd.h>

#include <atomic>
#include <cmath>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <new>
#include <string>

#include "alloc_counter.hpp"

using namespace palvol;
using namespace palvol::daemon;
using namespace std::chrono_literals;

namespace {

class ScriptedSource final : public FrameSource {
 public:
  explicit ScriptedSource(const Capture& c) : capture_(&c) {}
  void use(const Capture& c) { capture_ = &c; }
  std::uint32_t calibration = 0x1234ABCD;
  FaultCode check_result = FaultCode::None;
  FaultCode capture_result = FaultCode::None;
  FaultCode check() override { return check_result; }
  std::int64_t last_trigger_ns = -1;
  FaultCode capture(std::span<FrameView> frames, std::int64_t trigger_ns) override {
    last_trigger_ns = trigger_ns;
    if (capture_result != FaultCode::None) return capture_result;
    for (std::size_t i = 0; i < frames.size(); ++i) frames[i] = capture_->cameras[i].view();
    return FaultCode::None;
  }
  std::uint32_t calibration_id() const override { return calibration; }

 private:
  const Capture* capture_;
};

struct CycleTest : ::testing::Test {
  static void SetUpTestSuite() {
    arch = new Arch(paper_arch());
    arch->effects = SensorEffects::none();
    auto scene = sim::load_scene(std::filesystem::path(PALVOL_SOURCE_DIR) / "etc/scenes/case09.json");
    ASSERT_TRUE(scene) << scene.error().message;
    capture = new Capture(sim::simulate(*arch, *scene, 1));
    // The same pallet with the left camera turned 2° in its bracket; the capture keeps the
    // calibrated poses (what the camera's calibration says).
    Arch physical = *arch;
    sim::Knock k;
    k.camera = 0;
    k.angle_deg = 2.0;
    physical.cameras[0].model.camera_to_world = sim::knocked_pose(physical.cameras[0].model.camera_to_world, k);
    knocked = new Capture(sim::simulate(physical, *scene, 1));
    for (std::size_t i = 0; i < knocked->cameras.size(); ++i) knocked->cameras[i].model = capture->cameras[i].model;
  }
  static inline Arch* arch = nullptr;
  static inline Capture* capture = nullptr;
  static inline Capture* knocked = nullptr;

  void SetUp() override {
    dir = std::filesystem::temp_directory_path() /
          ("palvol-cycle-" + std::to_string(::getpid()) + ::testing::UnitTest::GetInstance()->current_test_info()->name());
    std::filesystem::remove_all(dir);
    std::filesystem::create_directories(dir);
    auto geometry = capture->geometry();
    ASSERT_TRUE(geometry);
    PipelineConfig pc;
    pc.working_volume = arch->working_volume;
    auto p = Pipeline::create(*geometry, pc);
    ASSERT_TRUE(p) << p.error().message;
    pipeline.emplace(std::move(*p));
    source.emplace(*capture);
    auto j = Journal::open(dir / "j.bin", 1 << 20, 2, JournalScan{});
    ASSERT_TRUE(j) << j.error().message;
    journal.emplace(std::move(*j));
    options.queue_depth = 2;
    options.fault_retry = 100ms;
  }
  void TearDown() override {
    cycle.reset();
    journal.reset();
    std::filesystem::remove_all(dir);
  }
  void make_cycle(JournalState restored = {}) { cycle.emplace(*pipeline, *source, *journal, options, std::move(restored), now); }
  // Runs steps until the cycle is idle or waiting; returns the states it went through.
  std::vector<CycleState> run() {
    std::vector<CycleState> seen;
    seen.reserve(16);
    for (int i = 0; i < 10 && (cycle->busy() || seen.empty()); ++i) {
      cycle->step(now);
      seen.push_back(cycle->state());
    }
    return seen;
  }

  std::filesystem::path dir;
  std::optional<Pipeline> pipeline;
  std::optional<ScriptedSource> source;
  std::optional<Journal> journal;
  std::optional<Cycle> cycle;
  CycleOptions options;
  Cycle::Clock::time_point now{std::chrono::seconds(1000)};
};

}  // namespace

TEST_F(CycleTest, OnePassGoesThroughEveryState) {
  make_cycle();
  EXPECT_EQ(cycle->state(), CycleState::Idle);
  EXPECT_TRUE(cycle->status_word() & kStatusReady);
  cycle->trigger();
  const auto seen = run();
  const std::vector<CycleState> expected{CycleState::PalletPresent, CycleState::Capture, CycleState::Compute,
                                         CycleState::Published, CycleState::WaitingAck};
  EXPECT_EQ(seen, expected);
  ASSERT_NE(cycle->published(), nullptr);
  EXPECT_EQ(cycle->published()->sequence, 1u);
  EXPECT_EQ(cycle->published()->valid, 1);
  EXPECT_EQ(cycle->published()->calibration_id, 0x1234ABCDu);
  // The cycle carries the pipeline's figure; its accuracy is tested elsewhere (test_end_to_end).
  EXPECT_NEAR(cycle->published()->volume_cm3, 67'500.0, 67'500.0 * 0.10);
  EXPECT_TRUE(cycle->status_word() & kStatusResultAvailable);
  EXPECT_TRUE(cycle->status_word() & kStatusResultValid);
  EXPECT_EQ(cycle->ack(1), AckResult::Taken);
  cycle->step(now);
  EXPECT_EQ(cycle->state(), CycleState::Idle);
  EXPECT_EQ(cycle->ack(1), AckResult::AlreadyTaken);
  EXPECT_EQ(cycle->ack(2), AckResult::NotPublished);
}

// The capture asks for the frames nearest to when the pallet was seen: the light barrier's edge
// time, or the moment the cycle took the trigger when none was given.
TEST_F(CycleTest, CaptureAsksForTheTriggerTime) {
  make_cycle();
  cycle->trigger(123'456'789);
  now += 10ms;  // the cycle takes it later; the edge time still counts
  run();
  EXPECT_EQ(source->last_trigger_ns, 123'456'789);
  ASSERT_EQ(cycle->ack(1), AckResult::Taken);
  cycle->trigger();
  run();
  EXPECT_EQ(source->last_trigger_ns, std::chrono::duration_cast<std::chrono::nanoseconds>(now.time_since_epoch()).count());
}

// Between pallets the source is watched: its fault shows without a trigger and clears by itself.
TEST_F(CycleTest, MonitorRaisesASourceFaultWithoutATrigger) {
  make_cycle();
  EXPECT_EQ(cycle->monitor(now), CycleEvent::None);
  EXPECT_TRUE(cycle->status_word() & kStatusCalibrationOk);
  source->check_result = FaultCode::CameraMissing;
  EXPECT_EQ(cycle->monitor(now), CycleEvent::FaultRaised);
  EXPECT_EQ(cycle->fault(), FaultCode::CameraMissing);
  EXPECT_FALSE(cycle->status_word() & kStatusReady);
  EXPECT_EQ(cycle->monitor(now), CycleEvent::None);  // already in the fault: nothing new
  source->check_result = FaultCode::None;
  now += options.fault_retry;
  EXPECT_EQ(cycle->step(now), CycleEvent::Recovered);
  EXPECT_TRUE(cycle->status_word() & kStatusReady);
}

TEST_F(CycleTest, QueueThenOverrun) {
  make_cycle();
  for (int i = 0; i < 2; ++i) {
    cycle->trigger();
    run();
  }
  EXPECT_EQ(cycle->queued(), 2u);
  EXPECT_EQ(cycle->published()->sequence, 1u);
  EXPECT_FALSE(cycle->status_word() & kStatusReady);
  cycle->trigger();
  run();
  EXPECT_EQ(cycle->overruns(), 1u);
  EXPECT_TRUE(cycle->status_word() & kStatusOverrun);
  EXPECT_EQ(cycle->ack(2), AckResult::NotPublished);  // the PLC must take them in order
  EXPECT_EQ(cycle->ack(1), AckResult::Taken);
  EXPECT_EQ(cycle->published()->sequence, 2u);
  cycle->clear_fault(now);
  EXPECT_FALSE(cycle->status_word() & kStatusOverrun);
}

TEST_F(CycleTest, FaultsHaveCodesAndClearThemselves) {
  make_cycle();
  source->check_result = FaultCode::CalibrationMissing;
  cycle->trigger();
  EXPECT_EQ(cycle->step(now), CycleEvent::FaultRaised);
  EXPECT_EQ(cycle->fault(), FaultCode::CalibrationMissing);
  EXPECT_TRUE(cycle->status_word() & kStatusFault);
  EXPECT_FALSE(cycle->status_word() & kStatusCalibrationOk);
  now += 150ms;
  EXPECT_EQ(cycle->step(now), CycleEvent::None);  // cause still there
  source->check_result = FaultCode::None;
  EXPECT_EQ(cycle->step(now), CycleEvent::None);  // not yet time to re-check
  now += 150ms;
  EXPECT_EQ(cycle->step(now), CycleEvent::Recovered);
  EXPECT_EQ(cycle->state(), CycleState::Idle);
  EXPECT_TRUE(cycle->status_word() & kStatusCalibrationOk);

  source->capture_result = FaultCode::CaptureIncomplete;
  cycle->trigger();
  run();
  EXPECT_EQ(cycle->fault(), FaultCode::CaptureIncomplete);
  source->capture_result = FaultCode::None;
  cycle->clear_fault(now);  // the PLC's clear-fault: re-check at once
  EXPECT_EQ(cycle->step(now), CycleEvent::Recovered);
}

// A camera knocked mid-run: its results are flagged at once, the fault comes after
// drift_fault_after of them in a row, and it stays until a new calibration is in force or a
// person clears it.
TEST_F(CycleTest, AKnockedCameraIsAFaultAfterTheConfiguredCount) {
  options.drift_fault_after = 2;
  make_cycle();
  auto pass = [&] {
    cycle->trigger();
    run();
  };
  pass();
  ASSERT_NE(cycle->published(), nullptr);
  EXPECT_EQ(cycle->published()->valid, 1);
  EXPECT_EQ(cycle->published()->reasons & kCalibrationDrift, 0u);
  EXPECT_EQ(cycle->ack(1), AckResult::Taken);

  source->use(*knocked);
  pass();
  ASSERT_NE(cycle->published(), nullptr);
  EXPECT_EQ(cycle->published()->valid, 0);
  EXPECT_NE(cycle->published()->reasons & kCalibrationDrift, 0u);
  EXPECT_EQ(cycle->published()->drift_camera, 1);  // camera 0, plus one
  EXPECT_GT(cycle->published()->drift_100um, 100);
  EXPECT_EQ(cycle->fault(), FaultCode::None);  // one result: not yet a fault
  EXPECT_EQ(cycle->ack(2), AckResult::Taken);
  pass();
  EXPECT_EQ(cycle->fault(), FaultCode::CalibrationDrift);
  EXPECT_EQ(cycle->published()->sequence, 3u);  // the result that raised it is published too
  EXPECT_TRUE(cycle->fault_published_result());
  now += 150ms;
  EXPECT_EQ(cycle->step(now), CycleEvent::None);  // the same calibration: it stays
  EXPECT_EQ(cycle->fault(), FaultCode::CalibrationDrift);
  source->calibration = 0x0BADCAFE;  // a new calibration is in force
  now += 150ms;
  EXPECT_EQ(cycle->step(now), CycleEvent::Recovered);

  // Again, and this time a person clears it.
  EXPECT_EQ(cycle->ack(3), AckResult::Taken);
  pass();
  EXPECT_EQ(cycle->ack(4), AckResult::Taken);
  pass();
  EXPECT_EQ(cycle->fault(), FaultCode::CalibrationDrift);
  cycle->clear_fault(now);
  EXPECT_EQ(cycle->step(now), CycleEvent::Recovered);
}

// Between pallets the poses are checked every drift_check_interval: a knocked camera is found
// before the next pallet comes, and the checks count towards the fault like results.
TEST_F(CycleTest, AKnockedCameraIsFoundBetweenPallets) {
  options.drift_fault_after = 2;
  options.drift_check_interval = 1s;
  make_cycle();
  EXPECT_EQ(cycle->check_drift(now), CycleEvent::None);  // at start: the arch as calibrated
  EXPECT_EQ(cycle->last_drift_check().reasons & kCalibrationDrift, 0u);
  EXPECT_GE(cycle->last_drift_check().drift_camera, 0);
  source->use(*knocked);
  now += 500ms;
  EXPECT_EQ(cycle->check_drift(now), CycleEvent::None);  // not due yet
  EXPECT_EQ(cycle->last_drift_check().reasons & kCalibrationDrift, 0u);
  cycle->trigger();
  now += 600ms;
  EXPECT_EQ(cycle->check_drift(now), CycleEvent::None);  // a pallet waits: no check
  EXPECT_EQ(cycle->last_drift_check().reasons & kCalibrationDrift, 0u);
  run();  // that pallet: flagged, the first in a row
  ASSERT_NE(cycle->published(), nullptr);
  EXPECT_NE(cycle->published()->reasons & kCalibrationDrift, 0u);
  EXPECT_EQ(cycle->ack(1), AckResult::Taken);
  cycle->step(now);                                             // back to idle
  EXPECT_EQ(cycle->check_drift(now), CycleEvent::FaultRaised);  // the check between pallets is the second
  EXPECT_NE(cycle->last_drift_check().reasons & kCalibrationDrift, 0u);
  EXPECT_EQ(cycle->last_drift_check().drift_camera, 0);
  EXPECT_EQ(cycle->fault(), FaultCode::CalibrationDrift);
  EXPECT_FALSE(cycle->fault_published_result());  // no pallet was measured with it

  // Another fault meanwhile does not clear the drift when it goes.
  source->check_result = FaultCode::CameraMissing;
  now += 150ms;
  cycle->step(now);
  EXPECT_EQ(cycle->fault(), FaultCode::CameraMissing);
  source->check_result = FaultCode::None;
  now += 150ms;
  EXPECT_EQ(cycle->step(now), CycleEvent::None);
  EXPECT_EQ(cycle->fault(), FaultCode::CalibrationDrift);
}

TEST_F(CycleTest, AutomaticPassesFollowTheInterval) {
  options.pass_interval = 2s;
  make_cycle();
  cycle->step(now);
  EXPECT_EQ(cycle->state(), CycleState::Idle);
  now += 2s;
  run();
  EXPECT_EQ(cycle->last_sequence(), 1u);
}

TEST_F(CycleTest, RestoredResultsArePublishedFirst) {
  JournalState restored;
  restored.last_sequence = 41;
  restored.last_acked = 40;
  JournalRecord r;
  r.sequence = 41;
  r.volume_cm3 = 12345;
  restored.unacked.push_back(r);
  make_cycle(restored);
  EXPECT_EQ(cycle->state(), CycleState::WaitingAck);
  EXPECT_EQ(cycle->published()->sequence, 41u);
  cycle->trigger();
  run();
  EXPECT_EQ(cycle->queued(), 2u);
  EXPECT_EQ(cycle->last_sequence(), 42u);
}

TEST_F(CycleTest, NoAllocationPerCycle) {
  make_cycle();
  cycle->trigger();
  run();  // the first measurement sizes what it still has to
  ASSERT_EQ(cycle->ack(1), AckResult::Taken);
  const palvol::testing::AllocationCounter count(palvol::testing::AllocationCounter::Threads::All);
  for (std::uint32_t s = 2; s <= 4; ++s) {
    cycle->trigger();
    if (cycle->trigger() != TriggerRefusal::Measuring) ADD_FAILURE() << "a second trigger taken";  // logged, journaled
    for (int i = 0; i < 6; ++i) cycle->step(now);
    (void)cycle->status_word();
    if (cycle->ack(s) != AckResult::Taken) ADD_FAILURE() << "ack " << s;
    cycle->step(now);
    now += options.drift_check_interval;  // and the check between pallets, each time due
    (void)cycle->monitor(now);
    (void)cycle->check_drift(now);
  }
  EXPECT_EQ(count.count(), 0)
      << "allocations in three trigger-measure-journal-ack cycles, refused triggers and checks between pallets";
}

// The loop's side of the register map: the image published after each step, the PLC's
// acknowledgements taken from the mailbox (as the Modbus thread leaves them) and applied.
TEST_F(CycleTest, RegistersPublishAndApplyWithoutAllocating) {
  make_cycle();
  SoftwareTrigger software;
  RegisterBoard board;
  ASSERT_TRUE(board.open());
  CycleRegisters registers(*cycle, software, board);
  cycle->trigger();
  run();
  registers.publish();
  ASSERT_EQ(board.acknowledge(1), 0);
  registers.apply_writes();
  ASSERT_EQ(cycle->last_acked(), 1u);
  InputImage seen{};
  const palvol::testing::AllocationCounter count(palvol::testing::AllocationCounter::Threads::All);
  for (std::uint32_t s = 2; s <= 4; ++s) {
    cycle->trigger();
    for (int i = 0; i < 6; ++i) {
      cycle->step(now);
      registers.publish();
    }
    board.fill_input(seen);
    if ((static_cast<std::uint32_t>(seen[reg::kSequenceHi]) << 16 | seen[reg::kSequenceLo]) != s)
      ADD_FAILURE() << "image of " << s;
    if (board.acknowledge(s) != 0) ADD_FAILURE() << "ack " << s << " refused";
    registers.apply_writes();
    if (cycle->last_acked() != s) ADD_FAILURE() << "ack " << s << " not applied";
  }
  EXPECT_EQ(count.count(), 0) << "allocations in three cycles published and acknowledged through the register board";
}

namespace {
LoadId id_of(const char* s) {
  LoadId id{};
  std::memcpy(id.data(), s, std::strlen(s));
  return id;
}
}  // namespace

// A trigger while one waits, with the queue full and during a fault: each counted, refused with
// its reason, journaled as an event with its load ID; the taken one's ID goes with its result.
TEST_F(CycleTest, RefusedTriggersAreCountedFlaggedAndJournaled) {
  options.queue_depth = 1;
  make_cycle();
  EXPECT_EQ(cycle->trigger(0, id_of("PAL-1")), TriggerRefusal::None);
  EXPECT_EQ(cycle->trigger(0, id_of("TWICE")), TriggerRefusal::Measuring);  // the first still waits
  EXPECT_TRUE(cycle->status_word() & kStatusTriggerRefused);
  run();
  ASSERT_NE(cycle->published(), nullptr);
  EXPECT_EQ(std::string(cycle->published()->load_id.data()), "PAL-1");
  EXPECT_EQ(cycle->published()->trigger_count, 1u);
  EXPECT_EQ(cycle->trigger(0, id_of("FULL")), TriggerRefusal::QueueFull);
  EXPECT_EQ(cycle->overruns(), 1u);
  EXPECT_TRUE(cycle->status_word() & kStatusOverrun);
  source->check_result = FaultCode::CameraMissing;
  ASSERT_EQ(cycle->monitor(now), CycleEvent::FaultRaised);
  EXPECT_EQ(cycle->trigger(0, id_of("IN-FAULT")), TriggerRefusal::Fault);
  EXPECT_EQ(cycle->refused(), TriggerRefusal::Fault);
  EXPECT_EQ(cycle->triggers(), 4u);
  cycle->clear_fault(now);
  EXPECT_EQ(cycle->refused(), TriggerRefusal::None);
  EXPECT_FALSE(cycle->status_word() & (kStatusTriggerRefused | kStatusOverrun));

  auto scan = scan_journal(dir / "j.bin");
  ASSERT_TRUE(scan);
  std::vector<std::pair<TriggerRefusal, std::string>> events;
  for (const auto& r : scan->records)
    if (r.kind == RecordKind::Event) {
      events.emplace_back(r.refusal, r.load_id.data());
      if (r.refusal == TriggerRefusal::Fault) {
        EXPECT_EQ(r.fault_code, static_cast<std::uint16_t>(FaultCode::CameraMissing));
      }
    }
  const std::vector<std::pair<TriggerRefusal, std::string>> expected{
      {TriggerRefusal::Measuring, "TWICE"}, {TriggerRefusal::QueueFull, "FULL"}, {TriggerRefusal::Fault, "IN-FAULT"}};
  EXPECT_EQ(events, expected);
}

// A trigger taken whose capture then fails: the pallet is not measured, so its refusal comes
// with the fault, with that trigger's count and load ID; and a flood of refused triggers costs
// at most kRefusalLines events (fsyncs) in the window, while every one is counted.
TEST_F(CycleTest, ATakenPalletLostToAFaultIsRefusedAndAFloodIsJournaledOnlySoOften) {
  make_cycle();
  source->capture_result = FaultCode::CaptureIncomplete;
  EXPECT_EQ(cycle->trigger(0, id_of("LOST-1")), TriggerRefusal::None);
  int faults = 0;
  for (int i = 0; i < 5 && cycle->state() != CycleState::Fault; ++i)
    if (cycle->step(now) == CycleEvent::FaultRaised) ++faults;
  ASSERT_EQ(cycle->state(), CycleState::Fault);
  EXPECT_EQ(faults, 1);
  EXPECT_EQ(cycle->refused(), TriggerRefusal::Fault);
  for (int i = 0; i < 25; ++i) EXPECT_EQ(cycle->trigger(0, id_of("FLOOD")), TriggerRefusal::Fault);
  EXPECT_EQ(cycle->triggers(), 26u);

  auto scan = scan_journal(dir / "j.bin");
  ASSERT_TRUE(scan);
  std::vector<JournalRecord> events;
  for (const auto& r : scan->records)
    if (r.kind == RecordKind::Event) events.push_back(r);
  ASSERT_EQ(events.size(), 10u);  // the lost pallet's, then 9 of the flood's 25
  EXPECT_EQ(std::string(events[0].load_id.data()), "LOST-1");
  EXPECT_EQ(events[0].trigger_count, 1u);
  EXPECT_EQ(events[0].fault_code, static_cast<std::uint16_t>(FaultCode::CaptureIncomplete));
  EXPECT_EQ(std::string(events[1].load_id.data()), "FLOOD");
  EXPECT_EQ(events[1].trigger_count, 2u);
}

// Map v2's registers from the published result and the device's settings: the load ID as
// characters, the placement in mm and 0.1 degree, ms time, the legal-for-trade block.
TEST_F(CycleTest, RegistersCarryTheLoadIdPlacementAndLegalBlock) {
  LegalSettings legal;
  legal.enabled = true;
  legal.scale_interval_mm = 5;
  legal.min_mm[0] = 200, legal.min_mm[1] = 150, legal.min_mm[2] = 50;
  legal.max_mm[0] = 2400, legal.max_mm[1] = 1800, legal.max_mm[2] = 2000;
  options.legal = legal;
  make_cycle();
  SoftwareTrigger software;
  RegisterBoard board;
  ASSERT_TRUE(board.open());
  CycleRegisters registers(*cycle, software, board, legal, 0xDEADBEEF);
  (void)cycle->trigger(0, id_of("AB-12345"));
  run();
  registers.publish();
  InputImage r{};
  board.fill_input(r);
  const JournalRecord* p = cycle->published();
  ASSERT_NE(p, nullptr);
  EXPECT_EQ(r[reg::kTriggerCount], 1);
  EXPECT_EQ(r[reg::kLoadId + 0], ('A' << 8) | 'B');
  EXPECT_EQ(r[reg::kLoadId + 3], ('4' << 8) | '5');
  EXPECT_EQ(r[reg::kLoadId + 4], 0);
  EXPECT_EQ(r[reg::kSpeed], 0x8000);
  const Measurement::Placement& pl = cycle->last_measurement().placement;
  if (pl.known) {
    EXPECT_EQ(static_cast<std::int16_t>(r[reg::kOffsetX]), std::lround(pl.offset_m.x() * 1000));
    EXPECT_EQ(static_cast<std::int16_t>(r[reg::kOffsetY]), std::lround(pl.offset_m.y() * 1000));
    EXPECT_EQ(static_cast<std::int16_t>(r[reg::kRotation]), std::lround(pl.rotation_rad * 1800 / M_PI));
    for (int i = 0; i < 4; ++i) EXPECT_EQ(static_cast<std::int16_t>(r[reg::kOverhang + i]), std::lround(pl.overhang_m[i] * 1000));
  } else {
    for (int i = reg::kOffsetX; i < reg::kTimeMs; ++i) EXPECT_EQ(r[i], 0x8000) << i;
  }
  std::uint64_t ms = 0;
  for (int i = 0; i < 4; ++i) ms = (ms << 16) | r[reg::kTimeMs + i];
  EXPECT_EQ(ms, static_cast<std::uint64_t>(p->time_ns / 1'000'000));
  EXPECT_EQ(ms / 1000, (static_cast<std::uint64_t>(r[reg::kTimeHi]) << 16) | r[reg::kTimeLo]);
  EXPECT_EQ(r[reg::kLegal], p->legal);
  EXPECT_EQ(r[reg::kLegalWhyNot], p->legal_why_not);
  EXPECT_EQ((r[reg::kStatus] & kStatusLegal) != 0, p->legal == 1);
  for (int i = 0; i < 3; ++i) EXPECT_EQ(r[reg::kRounded + i] % 5, 0) << "rounded to d = 5 mm";
  EXPECT_LE(std::abs(static_cast<int>(r[reg::kRounded]) - static_cast<int>(r[reg::kLength])), 3);
  EXPECT_EQ(r[reg::kScaleInterval], 5);
  EXPECT_EQ(r[reg::kMinDims + 1], 150);
  EXPECT_EQ(r[reg::kMaxDims + 2], 2000);
  EXPECT_EQ(r[reg::kChecksumHi], 0xDEAD);
  EXPECT_EQ(r[reg::kChecksumLo], 0xBEEF);
  EXPECT_EQ(r[reg::kMapVersion], 2);
}
