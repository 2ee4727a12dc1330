// Step 7, the pose check (docs/calibration.md, "Drift"): a shipped scene on the paper arch,
// rendered with one camera out of the pose its calibration says and measured with the
// calibration; the drift found is held against the knock the renderer was given.
#include "palvol/hal/arch.hpp"
#include "palvol/hal/capture.hpp"
#include "palvol/hal/sim/random_scene.hpp"
#include "palvol/hal/sim/renderer.hpp"
#include "palvol/hal/sim/scene.hpp"
#include "palvol/pipeline/pipeline.hpp"

#include "measure_support.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <numbers>
#include <string>
#include <vector>

namespace palvol {
namespace {

const std::filesystem::path kScenes = std::filesystem::path(PALVOL_SOURCE_DIR) / "etc/scenes";

// Case `name` rendered with camera `knocked` moved by `knock` (none: -1), measured with the
// arch's own (unknocked) poses.
Measurement measure_knocked(const char* name, int knocked, const sim::Knock& knock, bool noise) {
  Arch arch = paper_arch();
  if (!noise) arch.effects = SensorEffects::none();
  auto g = arch.geometry();
  EXPECT_TRUE(g);
  Arch physical = arch;
  if (knocked >= 0) {
    auto& pose = physical.cameras[static_cast<std::size_t>(knocked)].model.camera_to_world;
    pose = sim::knocked_pose(pose, knock);
  }
  auto scene = sim::load_scene(kScenes / name);
  EXPECT_TRUE(scene) << (scene ? "" : scene.error().message);
  return palvol::testing::measure_capture(*g, arch.working_volume, sim::simulate(physical, *scene, 3));
}

int camera_named(const char* name) {
  const Arch a = paper_arch();
  for (std::size_t i = 0; i < a.cameras.size(); ++i)
    if (a.cameras[i].model.name == name) return static_cast<int>(i);
  return -1;
}

sim::Knock turn(int camera, const Eigen::Vector3d& axis, double deg) {
  sim::Knock k;
  k.camera = camera;
  k.axis = axis.normalized();
  k.angle_deg = deg;
  return k;
}

// The knock's tilt as the floor sees it: the turn of the camera's floor, floor frame (the
// paper arch's floor is z = 0 of its world), about the horizontal axes.
Eigen::Vector2d floor_tilt_deg(const sim::Knock& k, int camera) {
  const Arch a = paper_arch();
  const Eigen::Matrix3d R = a.cameras[static_cast<std::size_t>(camera)].model.camera_to_world.linear();
  // The camera turned by K in its own frame: the calibrated pose puts its points turned by
  // R·K⁻¹·Rᵀ about it; the correction turns them back by R·K·Rᵀ, whose small-angle vector is
  // R·axis·angle.
  const Eigen::Vector3d w = (R * k.axis) * k.angle_deg;
  return {w.x(), w.y()};
}

TEST(PoseCheck, TheCalibratedArchIsNotFlagged) {
  for (const char* name : {"case01.json", "case09.json", "case14.json"}) {
    const Measurement m = measure_knocked(name, -1, {}, true);
    EXPECT_FALSE(m.reasons & kCalibrationDrift) << name;
    for (int c = 0; c < m.camera_count; ++c) {
      const PoseDrift& d = m.drift[static_cast<std::size_t>(c)];
      EXPECT_GT(d.floor.points, 150) << name << " camera " << c;
      EXPECT_LT(d.against(PipelineConfig{}.drift_bound_mm), 1.0f) << name << " camera " << c;
    }
  }
}

// Noise-free, the floor recovers the tilt of a side camera turned 1° about its own x axis.
TEST(PoseCheck, TheFloorRecoversAKnownTilt) {
  const int left = camera_named("left");
  ASSERT_GE(left, 0);
  const sim::Knock k = turn(left, Eigen::Vector3d::UnitX(), 1.0);
  const Measurement m = measure_knocked("case01.json", left, k, false);
  const PoseDrift& d = m.drift[static_cast<std::size_t>(left)];
  const Eigen::Vector2d want = floor_tilt_deg(k, left);
  EXPECT_NEAR(d.floor.rotation_deg.x(), want.x(), 0.05);
  EXPECT_NEAR(d.floor.rotation_deg.y(), want.y(), 0.05);
  // The other cameras' floors stay level.
  for (int c = 0; c < m.camera_count; ++c)
    if (c != left) {
      EXPECT_LT(m.drift[static_cast<std::size_t>(c)].floor.rotation_deg.norm(), 0.02f) << c;
    }
}

// Three knocks a site sees (left 2° about its x axis, top 1.5° about its y axis, right 3 cm
// lower), with all sensor effects: each one flagged, naming its camera.
TEST(PoseCheck, AKnockedCameraIsFlaggedAndNamed) {
  struct Case {
    const char* camera;
    sim::Knock knock;
  };
  std::vector<Case> cases = {{"left", turn(camera_named("left"), Eigen::Vector3d::UnitX(), 2.0)},
                             {"top", turn(camera_named("top"), Eigen::Vector3d::UnitY(), 1.5)}};
  // Right, 3 cm lower than calibrated: in its own frame, the world's −z.
  sim::Knock down;
  down.camera = camera_named("right");
  down.shift_mm = paper_arch().cameras[static_cast<std::size_t>(down.camera)].model.camera_to_world.linear().transpose() *
                  Eigen::Vector3d(0, 0, -30.0);
  cases.push_back({"right", down});
  for (const Case& c : cases) {
    const Measurement m = measure_knocked("case01.json", c.knock.camera, c.knock, true);
    EXPECT_TRUE(m.reasons & kCalibrationDrift) << c.camera;
    EXPECT_FALSE(m.valid()) << c.camera;
    EXPECT_EQ(m.drift_camera, c.knock.camera) << c.camera;
    EXPECT_GT(m.drift_mm, 10.0f) << c.camera;
  }
}

// Two cameras seeing the same load: the overlap turns a turned camera's points back onto the
// others'; noise-free, its estimate of a 1.5° turn is within 0.1° of it.
TEST(PoseCheck, TheOverlapTurnsAKnockedCameraBack) {
  const int top = camera_named("top");
  const sim::Knock k = turn(top, Eigen::Vector3d::UnitY(), 1.5);
  const Measurement m = measure_knocked("case09.json", top, k, false);
  const PoseDrift& d = m.drift[static_cast<std::size_t>(top)];
  ASSERT_GT(d.overlap.points, 100);
  const Eigen::Matrix3d R = paper_arch().cameras[static_cast<std::size_t>(top)].model.camera_to_world.linear();
  const Eigen::Vector3f want = ((R * k.axis) * k.angle_deg).cast<float>();
  EXPECT_LT((d.overlap.rotation_deg - want).norm(), 0.1f)
      << "estimated " << d.overlap.rotation_deg.transpose() << ", knock " << want.transpose();
}

// The decision, by hand: the floor against the bound, the overlap against 2.5 times it, each
// less its noise.
TEST(PoseCheck, TheDecisionWeighsEachEstimateByItsNoise) {
  PoseDrift d;
  d.floor.effect_mm = 10.0f, d.floor.effect_sigma_mm = 1.0f;  // 7 mm beyond three σ
  EXPECT_FLOAT_EQ(d.floor_certain_mm(), 7.0f);
  EXPECT_FLOAT_EQ(d.against(6.0f), 7.0f / 6.0f);
  d.floor.effect_sigma_mm = 2.0f;  // 4 mm
  EXPECT_FLOAT_EQ(d.against(6.0f), 4.0f / 6.0f);
  d.overlap.effect_mm = 30.0f, d.overlap.effect_sigma_mm = 3.0f;  // 18 mm against 15 mm
  EXPECT_FLOAT_EQ(d.against(6.0f), 18.0f / 15.0f);
  d.overlap.effect_sigma_mm = 10.0f;  // within its noise
  EXPECT_FLOAT_EQ(d.overlap_certain_mm(), 0.0f);
}

}  // namespace
}  // namespace palvol
