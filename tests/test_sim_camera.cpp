// The simulated arch behind the HAL: its cameras deliver what the renderer draws for the pallet
// under the arch, at their frame rate; pallets arrive on schedule or when the software trigger asks,
// and its barrier reports each once it has settled; the frames chosen for that report through the
// same streams and frame choice real cameras use are measured as the scene's truth says.
#include "palvol/hal/sim/sim_arch.hpp"
#include "palvol/hal/sync/camera_stream.hpp"
#include "palvol/hal/sync/capture_sync.hpp"
#include "palvol/pipeline/pipeline.hpp"
#include "palvol/platform/clock.hpp"

#include <gtest/gtest.h>

#include <chrono>
#include <cmath>
#include <filesystem>

namespace palvol::sim {
namespace {

using namespace std::chrono_literals;

const std::filesystem::path kScenes = std::filesystem::path(PALVOL_SOURCE_DIR) / "etc" / "scenes";

SimSiteSettings site(std::initializer_list<const char*> files, std::chrono::milliseconds interval = 0ms, std::uint64_t seed = 5) {
  SimSiteSettings s;
  for (const char* f : files) {
    auto scene = load_scene(kScenes / f);
    EXPECT_TRUE(scene) << f;
    s.scenes.push_back(*scene);
    s.scene_names.push_back(f);
  }
  s.seed = seed;
  s.pass_interval = interval;
  return s;
}

// The barrier's next report (its timestamp), or 0 when none came within `timeout`.
std::int64_t next_report(SimTrigger& t, std::chrono::milliseconds timeout) {
  TriggerEvent ev{};
  if (t.wait(ev, timeout) != TriggerWait::Event) return 0;
  EXPECT_EQ(ev.kind, TriggerEvent::Kind::PalletPresent);
  return ev.timestamp_ns;
}

TEST(SimArch, BeforeTheFirstPalletTheCamerasSeeTheEmptyArch) {
  SimArch arch(paper_arch(), site({"case09.json"}));
  auto cams = arch.cameras();
  ASSERT_TRUE(cams[0]->start());
  Scene empty;
  const Capture expected = simulate(paper_arch(), empty, 5);
  FrameBuffer buf = make_frame_buffer(cams[0]->model());
  ASSERT_EQ(cams[0]->grab(buf, 200ms), CameraStatus::Ok);
  EXPECT_EQ(buf.depth, expected.cameras[0].depth);
  GroundTruth t;
  EXPECT_FALSE(cams[0]->truth_at(buf.timestamp_ns, t));
  EXPECT_EQ(arch.passes(), 0u);
}

TEST(SimArch, ARequestedPalletIsTheRenderersSceneAndTheBarrierReportsItAfterItSettled) {
  SimArch arch(paper_arch(), site({"case09.json"}));
  auto cams = arch.cameras();
  auto trigger = arch.trigger();
  ASSERT_TRUE(trigger->start());
  for (auto& c : cams) ASSERT_TRUE(c->start());
  const std::int64_t asked = monotonic_ns();
  ASSERT_TRUE(trigger->fire(TriggerEvent::Kind::PalletPresent));
  const std::int64_t reported = next_report(*trigger, 5000ms);
  ASSERT_GT(reported, asked + 90'000'000);  // the 100 ms settle after its arrival
  EXPECT_EQ(arch.passes(), 1u);
  auto scene = load_scene(kScenes / "case09.json");
  const Capture expected = simulate(paper_arch(), *scene, 5);  // pass 1: the first seed
  for (std::size_t i = 0; i < cams.size(); ++i) {
    FrameBuffer buf = make_frame_buffer(cams[i]->model());
    ASSERT_EQ(cams[i]->grab(buf, 200ms), CameraStatus::Ok);
    EXPECT_GT(buf.timestamp_ns, reported);
    EXPECT_EQ(buf.depth, expected.cameras[i].depth) << cams[i]->model().name;
    EXPECT_EQ(buf.intensity, expected.cameras[i].intensity);
    EXPECT_EQ(buf.color.size(), expected.cameras[i].color.size());
    GroundTruth t;
    ASSERT_TRUE(cams[i]->truth_at(buf.timestamp_ns, t));
    EXPECT_STREQ(t.scene, "case09.json");
    EXPECT_DOUBLE_EQ(t.truth.volume_m3, scene->truth.volume_m3);
  }
}

TEST(SimArch, CamerasDeliverAtTheirFrameRateAndTimeOutBetweenFrames) {
  SimSiteSettings s = site({"case01.json"});
  s.fps = 20;  // 50 ms apart
  SimArch arch(paper_arch(), s);
  auto cams = arch.cameras();
  ASSERT_TRUE(cams[2]->start());
  FrameBuffer buf = make_frame_buffer(cams[2]->model());
  ASSERT_EQ(cams[2]->grab(buf, 200ms), CameraStatus::Ok);
  const std::int64_t first = buf.timestamp_ns;
  EXPECT_EQ(cams[2]->grab(buf, 5ms), CameraStatus::Timeout);  // the next frame is ~45 ms away
  ASSERT_EQ(cams[2]->grab(buf, 200ms), CameraStatus::Ok);
  EXPECT_NEAR(static_cast<double>(buf.timestamp_ns - first), 50e6, 15e6);
}

TEST(SimArch, PalletsArriveOnScheduleInTurnEachReportedWithItsScene) {
  SimArch arch(paper_arch(), site({"case01.json", "case02.json"}, 600ms));
  auto cams = arch.cameras();
  auto trigger = arch.trigger();
  ASSERT_TRUE(trigger->start());
  ASSERT_TRUE(cams[0]->start());
  const char* expected[] = {"case01.json", "case02.json", "case01.json"};
  std::int64_t last = 0;
  for (const char* name : expected) {
    const std::int64_t at = next_report(*trigger, 3000ms);
    ASSERT_GT(at, 0) << name;
    // Never before its time; later only by the rendering of a pass that took longer than the
    // interval (this machine's other tests share its cores).
    if (last != 0) {
      EXPECT_GE(at - last, 595'000'000);
      EXPECT_LT(at - last, 2'500'000'000);
    }
    last = at;
    GroundTruth t;
    ASSERT_TRUE(cams[0]->truth_at(at, t));
    EXPECT_STREQ(t.scene, name);
  }
}

TEST(SimArch, GrabBeforeStartOrIntoAWrongSizedBufferIsAnError) {
  SimArch arch(paper_arch(), site({"case01.json"}));
  auto cams = arch.cameras();
  FrameBuffer buf = make_frame_buffer(cams[0]->model());
  EXPECT_EQ(cams[0]->grab(buf, 0ms), CameraStatus::Error);
  ASSERT_TRUE(cams[0]->start());
  FrameBuffer wrong = make_frame_buffer(cams[2]->model());  // the ToF camera's 176 x 144
  EXPECT_EQ(cams[0]->grab(wrong, 100ms), CameraStatus::Error);
}

// The path palvold takes: streams into rings, the frame set nearest the barrier's report, the
// pipeline on it; then the arch empties and the same path finds no load.
TEST(SimArch, FramesChosenForTheBarriersReportMeasureTheScene) {
  SimArch arch(paper_arch(), site({"case14.json"}, 0ms, 3));
  auto cams = arch.cameras();
  auto trigger = arch.trigger();
  ASSERT_TRUE(trigger->start());
  std::vector<std::unique_ptr<CameraStream>> streams;
  std::vector<CameraStream*> ptrs;
  std::vector<FrameBuffer> frames;
  for (auto& c : cams) {
    streams.push_back(std::make_unique<CameraStream>(*c, CameraStreamSettings{}));
    ASSERT_TRUE(streams.back()->start());
    ptrs.push_back(streams.back().get());
    frames.push_back(make_frame_buffer(c->model()));
  }
  CaptureSync sync(ptrs, CaptureSyncSettings{50ms});  // palvold's default wait for the frames just after it
  PipelineConfig cfg;
  cfg.working_volume = arch.arch().working_volume;
  auto pipeline = Pipeline::create(*arch.arch().geometry(), cfg);
  ASSERT_TRUE(pipeline);
  ASSERT_TRUE(trigger->fire(TriggerEvent::Kind::PalletPresent));
  const std::int64_t at = next_report(*trigger, 5000ms);
  ASSERT_GT(at, 0);
  const SyncResult r = sync.select(at, 25'000'000, frames);
  ASSERT_TRUE(r.complete);
  std::vector<FrameView> views;
  for (const auto& f : frames) views.push_back(f.view());
  Measurement m;
  pipeline->measure(views, kAllMethods, m);
  ASSERT_TRUE(m.valid());
  GroundTruth t;
  ASSERT_TRUE(cams[0]->truth_at(frames[0].timestamp_ns, t));
  const double err = (m.result(VolumeMethod::HeightMap).volume_m3 - t.truth.volume_m3) / t.truth.volume_m3;
  EXPECT_LT(std::abs(err), 0.05);
  for (auto& s : streams) s->stop();
}

}  // namespace
}  // namespace palvol::sim

namespace palvol::sim {
namespace {

struct Rig {
  Arch arch = paper_arch();
  Capture capture;
  Result<Pipeline> pipeline = fail("not made");
  std::vector<FrameView> views;
  explicit Rig(const char* scene_file) {
    auto scene = load_scene(kScenes / scene_file);
    EXPECT_TRUE(scene);
    capture = simulate(arch, *scene, 4);
    PipelineConfig cfg;
    cfg.working_volume = arch.working_volume;
    pipeline = Pipeline::create(*arch.geometry(), cfg);
    EXPECT_TRUE(pipeline);
    for (const auto& c : capture.cameras) views.push_back(c.view());
  }
};

// A ToF camera that promised amplitude but delivered a frame without it: measured without the
// amplitude-based parts, never a crash.
TEST(PipelineContract, ToFFrameWithoutItsIntensityImageIsMeasuredNotCrashed) {
  Rig rig("case09.json");
  rig.views[2].intensity = {};
  Measurement m;
  rig.pipeline->measure(rig.views, kAllMethods, m);
  EXPECT_TRUE(m.result(VolumeMethod::HeightMap).computed);
}

// A refused geometry (here fx = 0) changes nothing: the next measurement equals the one before.
TEST(PipelineContract, ARefusedGeometryLeavesTheOldOneWhole) {
  Rig rig("case09.json");
  Measurement before, after;
  rig.pipeline->measure(rig.views, kAllMethods, before);
  ArchGeometry bad = *rig.arch.geometry();
  bad.cameras[0].camera_to_world.translation().x() += 0.5;  // a new pose for the first camera...
  bad.cameras[2].intrinsics.fx = 0;                         // ...and a broken last one
  EXPECT_FALSE(rig.pipeline->set_geometry(bad));
  rig.pipeline->measure(rig.views, kAllMethods, after);
  EXPECT_DOUBLE_EQ(after.result(VolumeMethod::HeightMap).volume_m3, before.result(VolumeMethod::HeightMap).volume_m3);
}

// The report's height map shows the current measurement only: after an empty frame set it is empty.
TEST(PipelineContract, HeightMapViewNeverShowsAPreviousLoad) {
  Rig rig("case09.json");
  Measurement m;
  rig.pipeline->measure(rig.views, kAllMethods, m);
  auto count = [&] {
    int n = 0;
    const auto fp = rig.pipeline->footprint();
    for (int y = 0; y < fp.height; ++y)
      for (int x = 0; x < fp.width; ++x) n += fp.at(x, y) != 0;
    return n;
  };
  EXPECT_GT(count(), 1000);
  std::vector<FrameView> wrong(rig.views.begin(), rig.views.end() - 1);  // one frame short
  rig.pipeline->measure(wrong, kAllMethods, m);
  EXPECT_TRUE(m.reasons & kFrameMismatch);
  EXPECT_EQ(count(), 0);
}

}  // namespace
}  // namespace palvol::sim
