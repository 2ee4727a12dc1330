// Simulate -> measure for every shipped scene, against the scene's ground truth (docs/pipeline.md
// states the bounds; `palvol bench accuracy` prints the full table).
#include "palvol/hal/capture.hpp"
#include "palvol/hal/sim/renderer.hpp"
#include "palvol/hal/sim/scene.hpp"
#include "palvol/pipeline/pipeline.hpp"

#include <gtest/gtest.h>

#include <unistd.h>
#include <algorithm>
#include <cmath>
#include <filesystem>
#include <vector>

namespace palvol {
namespace {

const std::filesystem::path kScenes = std::filesystem::path(PALVOL_SOURCE_DIR) / "etc" / "scenes";

std::vector<std::filesystem::path> scenes(bool paper_only) {
  std::vector<std::filesystem::path> out;
  for (const auto& e : std::filesystem::directory_iterator(kScenes)) {
    const std::string name = e.path().filename().string();
    if (e.path().extension() != ".json") continue;
    if (paper_only && name.rfind("case", 0) != 0) continue;
    out.push_back(e.path());
  }
  std::sort(out.begin(), out.end());
  return out;
}

struct Outcome {
  Measurement m;
  Truth truth;
};

class EndToEnd : public ::testing::Test {
 protected:
  Outcome run(const std::filesystem::path& scene_file, const Arch& arch, std::uint64_t seed) {
    // The pipeline corrects the deck for the silhouette pixel a structured-light camera loses;
    // the simulator loses it only with its edge-dropout effect on.
    const float lost = arch.effects.edge_dropout ? 1.0f : 0.0f;
    auto scene = sim::load_scene(scene_file);
    EXPECT_TRUE(scene) << (scene ? "" : scene.error().message);
    Capture c = sim::simulate(arch, *scene, seed);
    auto g = arch.geometry();
    EXPECT_TRUE(g);
    PipelineConfig cfg;
    cfg.working_volume = arch.working_volume;
    cfg.edge_lost_pixels = lost;
    auto p = Pipeline::create(*g, cfg);
    EXPECT_TRUE(p);
    std::vector<FrameView> frames;
    for (const auto& cam : c.cameras) frames.push_back(cam.view());
    Outcome r;
    p->measure(frames, kAllMethods, r.m);
    r.truth = scene->truth;
    return r;
  }
};

double vol_err(const MethodResult& r, const Truth& t) { return (r.volume_m3 - t.volume_m3) / t.volume_m3 * 100.0; }

// Noise-free frames: what is left is the method's own quantisation (5 mm cells: a footprint side
// is found to within one cell, ±5 mm) and its model of the load (gaps narrower than the top
// camera's sample spacing count as load: case05's 2-3 cm gaps cost up to 10 %).
TEST_F(EndToEnd, NoiseFreeHeightMapIsWithinQuantisationOfTheTruth) {
  Arch arch = paper_arch();
  arch.effects = SensorEffects::none();
  for (const auto& f : scenes(false)) {
    SCOPED_TRACE(f.filename().string());
    const Outcome r = run(f, arch, 1);
    EXPECT_TRUE(r.m.valid());
    const MethodResult& h = r.m.result(VolumeMethod::HeightMap);
    ASSERT_TRUE(h.computed);
    EXPECT_LT(std::abs(vol_err(h, r.truth)), 10.0);
    // Boxes turned against each other (hard07) or against the lane (case07) leave no side that a
    // camera sees head-on along its whole length, so the sides are only as good as the cells:
    // two cells per side.
    bool turned = false;
    for (const auto& b : r.truth.boxes) turned = turned || std::abs(std::remainder(b.yaw_deg, 90.0)) > 1.0;
    const double dims_bound = turned ? 20.0 : 10.0;
    EXPECT_LE(std::abs(h.dims.length_m * 1e3 - r.truth.length_mm), dims_bound);
    EXPECT_LE(std::abs(h.dims.width_m * 1e3 - r.truth.width_mm), dims_bound);
    EXPECT_LE(std::abs(h.dims.height_m * 1e3 - r.truth.height_mm), 5.0);
  }
}

// Noise-free voxel method (Algorithm 2): 1 cm columns count whole at the footprint's border, so
// it overestimates by up to perimeter x 1 cm; centroid heights lose up to half a voxel.
TEST_F(EndToEnd, NoiseFreeVoxelMethodIsWithinItsColumnQuantisation) {
  Arch arch = paper_arch();
  arch.effects = SensorEffects::none();
  for (const auto& f : scenes(true)) {
    SCOPED_TRACE(f.filename().string());
    const Outcome r = run(f, arch, 1);
    const MethodResult& v = r.m.result(VolumeMethod::Voxel);
    ASSERT_TRUE(v.computed);
    // Every box's outline adds up to one 1 cm column of width (its edge may fall anywhere in
    // the column, and the column counts whole), so V_error <= Σ perimeter_i · 1 cm · height_i,
    // plus 1 % for the centroid heights and the side faces' stray points.
    double bound_m3 = 0;
    for (const auto& b : r.truth.boxes)
      bound_m3 += 2.0 * (b.size.x() + b.size.y()) * 0.01 *
                  (b.center.z() + b.size.z() / 2 - r.truth.boxes[0].center.z() + r.truth.boxes[0].size.z() / 2);
    const double bound = 100.0 * bound_m3 / r.truth.volume_m3 + 1.0;
    EXPECT_LT(std::abs(vol_err(v, r.truth)), bound);
  }
}

// Sensor noise on: the accuracy the product claims on the paper's 15 cases (two seeds each).
TEST_F(EndToEnd, NoisyPaperCasesMeetTheAccuracyTarget) {
  const Arch arch = paper_arch();
  double sum_abs = 0, sum_dl = 0, sum_dw = 0, sum_dh = 0, worst = 0;
  int n = 0;
  for (const auto& f : scenes(true))
    for (std::uint64_t seed : {1u, 2u}) {
      SCOPED_TRACE(f.filename().string() + " seed " + std::to_string(seed));
      const Outcome r = run(f, arch, seed);
      EXPECT_TRUE(r.m.valid());
      const MethodResult& h = r.m.result(VolumeMethod::HeightMap);
      ASSERT_TRUE(h.computed);
      const double e = std::abs(vol_err(h, r.truth));
      worst = std::max(worst, e);
      sum_abs += e;
      sum_dl += std::abs(h.dims.length_m * 1e3 - r.truth.length_mm);
      sum_dw += std::abs(h.dims.width_m * 1e3 - r.truth.width_mm);
      sum_dh += std::abs(h.dims.height_m * 1e3 - r.truth.height_mm);
      ++n;
    }
  // Measured 1.72 % mean, 7.55 % worst, |dL| 2.9, |dW| 0.6, |dH| 0.5 mm (`palvol bench accuracy --seeds 2`).
  EXPECT_LT(sum_abs / n, 2.0);
  EXPECT_LT(worst, 8.0);
  EXPECT_LT(sum_dl / n, 8.0);
  EXPECT_LT(sum_dw / n, 5.0);
  EXPECT_LT(sum_dh / n, 3.0);
}

// The paper's methods on the same noisy frames. The voxel method overestimates, as the paper's
// Table 2 shows (13 of 15 errors positive): every occupied column counts whole. Projecting planes
// reaches the paper's 4.16 % within a point.
TEST_F(EndToEnd, NoisyPaperMethodsBehaveAsThePaperReports) {
  const Arch arch = paper_arch();
  double voxel_signed = 0, voxel_abs = 0, planes_abs = 0;
  int n = 0, voxel_positive = 0;
  for (const auto& f : scenes(true)) {
    const Outcome r = run(f, arch, 1);
    const double ev = vol_err(r.m.result(VolumeMethod::Voxel), r.truth);
    voxel_signed += ev;
    voxel_abs += std::abs(ev);
    voxel_positive += ev > 0;
    planes_abs += std::abs(vol_err(r.m.result(VolumeMethod::Planes), r.truth));
    ++n;
  }
  EXPECT_GT(voxel_signed / n, 0.0);
  EXPECT_GE(voxel_positive, 12);
  EXPECT_LT(voxel_abs / n, 15.0);
  EXPECT_LT(planes_abs / n, 5.5);
}

// Harder scenes: the truck, the operator, a rack and a wall never become the load; the load is
// found whole and measured within 8 % even when it leans or overhangs.
TEST_F(EndToEnd, HardScenesKeepOnlyTheLoad) {
  const Arch arch = paper_arch();
  for (const auto& f : scenes(false)) {
    if (f.filename().string().rfind("hard", 0) != 0) continue;
    SCOPED_TRACE(f.filename().string());
    const Outcome r = run(f, arch, 1);
    EXPECT_TRUE(r.m.valid());
    const MethodResult& h = r.m.result(VolumeMethod::HeightMap);
    EXPECT_LT(std::abs(vol_err(h, r.truth)), 8.0);
    EXPECT_LE(std::abs(h.dims.length_m * 1e3 - r.truth.length_mm), 20.0);
    EXPECT_LE(std::abs(h.dims.width_m * 1e3 - r.truth.width_mm), 20.0);
    EXPECT_LE(std::abs(h.dims.height_m * 1e3 - r.truth.height_mm), 10.0);
  }
}

// Through the capture format: what is written and read back measures the same as in memory.
TEST_F(EndToEnd, CaptureOnDiskMeasuresLikeInMemory) {
  const Arch arch = paper_arch();
  auto scene = sim::load_scene(kScenes / "case09.json");
  ASSERT_TRUE(scene);
  const Capture c = sim::simulate(arch, *scene, 7);
  const auto dir = std::filesystem::temp_directory_path() / ("palvol-e2e-" + std::to_string(::getpid()));
  ASSERT_TRUE(write_capture(c, dir));
  auto back = read_capture(dir);
  ASSERT_TRUE(back) << back.error().message;
  auto g = back->geometry();
  ASSERT_TRUE(g);
  PipelineConfig cfg;
  auto p = Pipeline::create(*g, cfg);
  ASSERT_TRUE(p);
  std::vector<FrameView> a, b;
  for (const auto& cam : c.cameras) a.push_back(cam.view());
  for (const auto& cam : back->cameras) b.push_back(cam.view());
  Measurement ma, mb;
  p->measure(a, kAllMethods, ma);
  p->measure(b, kAllMethods, mb);
  for (int k = 0; k < kMethodCount; ++k)
    EXPECT_DOUBLE_EQ(ma.methods[static_cast<std::size_t>(k)].volume_m3, mb.methods[static_cast<std::size_t>(k)].volume_m3);
  ASSERT_TRUE(back->truth);
  EXPECT_DOUBLE_EQ(back->truth->volume_m3, scene->truth.volume_m3);
  std::filesystem::remove_all(dir);
}

}  // namespace
}  // namespace palvol
