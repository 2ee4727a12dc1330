// Commissioning (docs/calibration.md) against independent expectations: the simulator renders with
// the true poses, the capture carries perturbed ones (30 mm, 2°), calibration must recover the
// truth; keypoints come from the scene's geometry projected with the true poses.
#include "palvol/calibration/calibration.hpp"
#include "palvol/commissioning/commissioning.hpp"
#include "palvol/hal/calibration_file.hpp"
#include "palvol/hal/sim/random_scene.hpp"
#include "palvol/hal/sim/renderer.hpp"
#include "palvol/pipeline/pipeline.hpp"

#include "measure_support.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <numeric>

using namespace palvol;
using namespace palvol::commissioning;

namespace {

Arch arch(bool noise) {
  Arch a = paper_arch();
  if (!noise) a.effects = SensorEffects::none();
  return a;
}

struct Commissioned {
  sim::Scene scene;
  Capture capture;  // perturbed poses
  std::vector<Pose> truth;
  std::vector<calib::Keypoint> keypoints;
  int ref = 0;
};

Commissioned setup(const sim::Scene& scene, bool noise) {
  Commissioned s;
  s.scene = scene;
  s.capture = sim::simulate(arch(noise), scene, 1);
  for (const auto& c : s.capture.cameras) s.truth.push_back(c.model.camera_to_world);
  s.keypoints = simulated_keypoints(scene, s.capture);
  s.ref = calib::default_reference(views_of(s.capture));
  perturb_poses(s.capture, s.ref, 30.0, 2.0, 1);
  return s;
}

void expect_poses(const calib::Calibration& c, const std::vector<Pose>& truth, double mm, double deg) {
  // The floor (fused from every camera, weighted by its noise): the truth is z = 0.
  const double tilt = std::acos(std::min(1.0, c.ground.coeffs[2])) * 180 / M_PI;
  std::printf("  floor: tilt %.3f deg, offset %.2f mm\n", tilt, c.ground.coeffs[3] * 1000);
  EXPECT_LE(tilt, mm > 3 ? 0.15 : 0.01);
  EXPECT_LE(std::abs(c.ground.coeffs[3]), mm > 3 ? 0.003 : 0.001);
  for (std::size_t i = 0; i < truth.size(); ++i) {
    const double t = calib::translation_mm(c.cameras[i].camera_to_world, truth[i]);
    const double r = calib::rotation_deg(c.cameras[i].camera_to_world, truth[i]);
    std::printf("  %s: %.2f mm, %.3f deg\n", c.cameras[i].name.c_str(), t, r);
    EXPECT_LE(t, mm) << c.cameras[i].name;
    EXPECT_LE(r, deg) << c.cameras[i].name;
  }
}

std::string refusal(const Commissioned& s, std::vector<calib::Keypoint> kp, const calib::ExtrinsicsOptions& o = {},
                    const Capture* capture = nullptr) {
  auto r = calib::calibrate_extrinsics(views_of(capture ? *capture : s.capture), kp, o);
  EXPECT_FALSE(r.has_value());
  return r ? std::string() : r.error().message;
}

}  // namespace

TEST(Ground, EmptyArchRecoversTheFloor) {
  for (bool noise : {false, true}) {
    const Capture c = sim::simulate(arch(noise), sim::Scene{}, 1);
    auto g = calib::calibrate_ground(views_of(c));
    ASSERT_TRUE(g) << g.error().message;
    ASSERT_TRUE(g->ok());
    // The ToF reference reads the floor with ~3 cm of noise: its plane tilts by up to 0.3°.
    const double tilt = std::acos(g->ground.coeffs[2]) * 180 / M_PI;
    std::printf("noise %d: floor tilt %.3f deg, offset %.2f mm\n", noise, tilt, g->ground.coeffs[3] * 1000);
    EXPECT_LE(tilt, noise ? 0.4 : 0.02);
    EXPECT_LE(std::abs(g->ground.coeffs[3]), noise ? 0.004 : 0.001);
    for (const auto& cam : g->cameras) EXPECT_GT(cam.inlier_ratio, 0.9) << cam.name;
  }
}

TEST(Ground, RefusesWhereAWallIsTheDominantPlane) {
  sim::Scene s;
  sim::Solid wall;
  wall.center = {0.0, -0.9, 1.0};
  wall.half_size = {2.0, 0.05, 1.0};
  wall.material = sim::MaterialId::Concrete;
  wall.role = sim::Solid::Role::Clutter;
  s.solids = {wall};
  const Capture c = sim::simulate(arch(false), s, 1);
  auto g = calib::calibrate_ground(views_of(c));
  ASSERT_TRUE(g);
  EXPECT_FALSE(g->ok());
  EXPECT_NE(g->cameras[0].refusal.find("camera left: the dominant plane is not the floor"), std::string::npos)
      << g->cameras[0].refusal;
  EXPECT_TRUE(g->cameras[2].refusal.empty()) << g->cameras[2].refusal;
}

TEST(Extrinsics, ManualRecoversPerturbedPoses) {
  // Noise-free: <= 2.5 mm and 0.06°; all sensor effects: <= 6 mm and 0.15° (ICP then aligns the
  // right camera to the left, the ToF reference being too noisy a partner).
  for (bool noise : {false, true}) {
    const Commissioned s = setup(manual_scene(), noise);
    ASSERT_GE(s.keypoints.size(), 16u);
    auto c = calib::calibrate_extrinsics(views_of(s.capture), s.keypoints);
    ASSERT_TRUE(c) << c.error().message;
    std::printf("manual, noise %d\n", noise);
    expect_poses(*c, s.truth, noise ? 6.0 : 2.5, noise ? 0.15 : 0.06);
    for (const auto& cam : c->cameras)
      if (!cam.reference) {
        EXPECT_LT(cam.residual_rms_mm, noise ? 6.0 : 2.0);
      }
  }
}

TEST(Extrinsics, AutoFromReferenceBoxRecoversPerturbedPoses) {
  // Noise-free: <= 1 mm and 0.02° (better than manual); with all effects <= 6 mm and 0.2° (the
  // box's frame in the noisy ToF reference, from its top face, is the weak link).
  for (bool noise : {false, true}) {
    const Commissioned s = setup(auto_scene(), noise);
    auto c = calib::calibrate_auto(views_of(s.capture), auto_target());
    ASSERT_TRUE(c) << c.error().message;
    std::printf("auto, noise %d\n", noise);
    expect_poses(*c, s.truth, noise ? 6.0 : 1.0, noise ? 0.2 : 0.02);
  }
}

TEST(Extrinsics, Refusals) {
  const Commissioned s = setup(manual_scene(), false);
  // Fewer than 3 shared points.
  {
    std::vector<calib::Keypoint> kp;
    for (const auto& k : s.keypoints)
      if (k.camera != "left" || k.id == "m1" || k.id == "m2") kp.push_back(k);
    EXPECT_NE(refusal(s, kp).find("camera left: only 2 keypoints shared with already posed cameras; Arun's SVD needs at least 3"),
              std::string::npos);
  }
  // Collinear: marks along one line of a box's top face.
  {
    sim::Scene line = s.scene;
    line.solids.resize(1);
    line.solids[0].half_size.y() = 0.05;
    Capture truth_capture = sim::simulate(arch(false), s.scene, 1);
    const auto kp = simulated_keypoints(line, truth_capture);
    EXPECT_NE(refusal(s, kp).find("keypoints are collinear"), std::string::npos);
  }
  // A pixel with no depth.
  {
    Capture holed = s.capture;
    const auto& k = *std::find_if(s.keypoints.begin(), s.keypoints.end(), [](const auto& q) { return q.camera == "left"; });
    auto& cam = holed.cameras[0];
    for (int y = -3; y <= 3; ++y)
      for (int x = -3; x <= 3; ++x)
        cam.depth[static_cast<std::size_t>(std::lround(k.v) + y) * 640 + static_cast<std::size_t>(std::lround(k.u) + x)] = 0;
    const std::string m = refusal(s, s.keypoints, {}, &holed);
    EXPECT_NE(m.find("keypoint " + k.id), std::string::npos) << m;
    EXPECT_NE(m.find("no depth there"), std::string::npos) << m;
  }
  // A residual above the bound: two marks swapped in one camera.
  {
    auto kp = s.keypoints;
    std::vector<calib::Keypoint*> left;
    for (auto& k : kp)
      if (k.camera == "left") left.push_back(&k);
    std::swap(left[0]->u, left[5]->u);
    std::swap(left[0]->v, left[5]->v);
    EXPECT_NE(refusal(s, kp).find("keypoint residual RMS"), std::string::npos);
  }
  // An ICP that moves the camera beyond the bound counts as diverged.
  {
    calib::ExtrinsicsOptions o;
    o.icp.max_change_mm = 0.01;
    EXPECT_NE(refusal(s, s.keypoints, o).find("ICP diverged: it moved the camera by"), std::string::npos);
  }
  // A camera the capture does not have; a malformed line.
  {
    auto kp = s.keypoints;
    kp[0].camera = "lft";
    EXPECT_NE(refusal(s, kp).find("camera \"lft\" is not in the capture"), std::string::npos);
    auto bad = calib::parse_keypoints("m1 left 10\n", "kp.txt");
    ASSERT_FALSE(bad);
    EXPECT_EQ(bad.error().message, "kp.txt:1: expected \"ID CAMERA U V\", got 3 fields");
  }
}

TEST(CalibrationFile, RoundTripAndBrokenFieldsNamed) {
  const Commissioned s = setup(manual_scene(), false);
  auto c = calib::calibrate_extrinsics(views_of(s.capture), s.keypoints);
  ASSERT_TRUE(c);
  c->sources = {"/data/commissioning"};
  const std::string text = calib::to_json(*c);
  auto back = calib::parse_calibration(text, "cal.json");
  ASSERT_TRUE(back) << back.error().message;
  for (std::size_t i = 0; i < c->cameras.size(); ++i)
    EXPECT_TRUE(back->cameras[i].camera_to_world.isApprox(c->cameras[i].camera_to_world, 1e-12));
  EXPECT_EQ(back->sources, c->sources);
  const auto broken = [&](const std::string& from, const std::string& to) {
    std::string t = text;
    const auto at = t.find(from);
    EXPECT_NE(at, std::string::npos) << from;
    t.replace(at, from.size(), to);
    auto r = calib::parse_calibration(t, "cal.json");
    EXPECT_FALSE(r);
    return r ? std::string() : r.error().message;
  };
  EXPECT_EQ(broken("palvol-calibration/1", "palvol-calibration/9"),
            "cal.json: format: expected \"palvol-calibration/1\", got \"palvol-calibration/9\"");
  EXPECT_NE(broken("\"method\": \"manual\"", "\"method\": \"clicks\"").find("cal.json: method:"), std::string::npos);
  EXPECT_NE(broken("\"ground_plane\": [", "\"ground_plane\": [0.5, ").find("cal.json: ground_plane"), std::string::npos);
  EXPECT_NE(broken("\"camera_to_world\": [", "\"camera_to_world\": [2.0, ").find("cal.json: cameras[0].camera_to_world"),
            std::string::npos);
  EXPECT_NE(broken("\"reference_camera\": \"top\"", "\"reference_camera\": \"roof\"").find("cal.json: reference_camera"),
            std::string::npos);
  // Written atomically and read back; apply() needs every camera of the capture.
  const auto path = std::filesystem::temp_directory_path() / "palvol_test_calibration.json";
  ASSERT_TRUE(calib::write_calibration(path, *c));
  auto rd = calib::read_calibration(path);
  ASSERT_TRUE(rd);
  std::filesystem::remove(path);
  std::vector<CameraModel> models;
  for (const auto& cam : s.capture.cameras) models.push_back(cam.model);
  models[1].name = "middle";
  GroundPlane g;
  auto ap = calib::apply(*rd, models, g);
  ASSERT_FALSE(ap);
  EXPECT_EQ(ap.error().message, "calibration has no camera \"middle\"");
}

TEST(Check, OverlapResidualsCatchAKnockedCamera) {
  const Capture c = sim::simulate(arch(false), manual_scene(), 1);
  std::vector<Pose> poses;
  for (const auto& cam : c.cameras) poses.push_back(cam.model.camera_to_world);
  const auto ok = calib::overlap_residuals(views_of(c), poses);
  for (const auto& p : ok) {
    EXPECT_GT(p.overlap_points, 100);
    EXPECT_LT(p.median_mm, 2.0) << p.a << "-" << p.b;
  }
  poses[0].linear() =
      (Eigen::AngleAxisd(1.0 * M_PI / 180, Eigen::Vector3d::UnitX()).toRotationMatrix() * poses[0].linear()).eval();
  const auto knocked = calib::overlap_residuals(views_of(c), poses);
  EXPECT_GT(knocked[0].median_mm, 5.0);  // left-right
  EXPECT_GT(knocked[1].median_mm, 5.0);  // left-top
  EXPECT_LT(knocked[2].median_mm, 2.0);  // right-top untouched
}

// ---- re-levelling ----------------------------------------------------------------------------

// The arch's true poses as a calibration file would hold them.
calib::Calibration calibration_of(const Arch& a) {
  calib::Calibration c;
  c.method = "ground";
  c.reference = "top";
  for (const auto& cam : a.cameras)
    c.cameras.push_back({cam.model.name, cam.model.camera_to_world, cam.model.name == "top", 0, 0, false, "", 0, 0, 0});
  return c;
}

// The empty arch rendered with camera `i` knocked by `knock` (its calibration not told).
Capture knocked_empty_arch(const Arch& a, int i, const sim::Knock& knock, std::uint64_t seed) {
  Arch physical = a;
  auto& pose = physical.cameras[static_cast<std::size_t>(i)].model.camera_to_world;
  pose = sim::knocked_pose(pose, knock);
  return sim::simulate(physical, sim::Scene{}, seed);
}

// A side camera tilted 1.5° in its bracket and lowered: re-levelled from the floor, its tilt and
// height are the knocked camera's again; the other cameras keep their poses; the pipeline then
// finds no drift.
TEST(Relevel, AKnockedCameraGetsItsTiltAndHeightBack) {
  const Arch a = arch(true);
  sim::Knock k;
  k.camera = 0;  // left
  k.axis = Eigen::Vector3d(1, 0.3, 0).normalized();
  k.angle_deg = 1.5;
  const Eigen::Matrix3d R = a.cameras[0].model.camera_to_world.linear();
  k.shift_mm = R.transpose() * Eigen::Vector3d(0, 0, -20.0);  // 20 mm lower
  const Capture c = knocked_empty_arch(a, 0, k, 2);
  const calib::Calibration cal = calibration_of(a);
  auto r = calib::relevel(views_of(c), cal);
  ASSERT_TRUE(r) << r.error().message;
  EXPECT_EQ(r->calibration.method, "relevel");
  const Pose truth = sim::knocked_pose(a.cameras[0].model.camera_to_world, k);
  const Pose& got = r->calibration.cameras[0].camera_to_world;
  // The tilt: the world's vertical in the camera's frame against the knocked camera's (a turn
  // about the vertical, part of this knock, is what the floor cannot tell).
  const Eigen::Vector3d up_got = got.linear().transpose() * Eigen::Vector3d::UnitZ();
  const Eigen::Vector3d up_truth = truth.linear().transpose() * Eigen::Vector3d::UnitZ();
  const double axis_deg = std::acos(std::min(1.0, up_got.dot(up_truth))) * 180 / M_PI;
  std::printf("left: tilt %.3f deg off, height %.1f mm off, correction %.3f deg %.1f mm; before %.1f mm, after %.1f mm\n",
              axis_deg, (got.translation().z() - truth.translation().z()) * 1000, r->cameras[0].tilt_deg, r->cameras[0].height_mm,
              r->cameras[0].before_mm, r->cameras[0].after_mm);
  EXPECT_LT(axis_deg, 0.15);
  EXPECT_NEAR(got.translation().z(), truth.translation().z(), 0.004);
  for (std::size_t i = 1; i < a.cameras.size(); ++i)
    EXPECT_LT(calib::rotation_deg(r->calibration.cameras[i].camera_to_world, a.cameras[i].model.camera_to_world), 0.05)
        << a.cameras[i].model.name;
  // The re-levelled calibration file reads back and measures a load without drift.
  auto back = calib::parse_calibration(calib::to_json(r->calibration), "relevelled.json");
  ASSERT_TRUE(back) << back.error().message;
  Arch physical = a;
  physical.cameras[0].model.camera_to_world = truth;
  const Capture loaded =
      sim::simulate(physical, *sim::load_scene(std::filesystem::path(PALVOL_SOURCE_DIR) / "etc/scenes/case01.json"), 3);
  std::vector<CameraModel> models;
  for (const auto& cam : loaded.cameras) models.push_back(cam.model);
  GroundPlane ground;
  ASSERT_TRUE(calib::apply(*back, models, ground));
  ArchGeometry g;
  g.camera_count = static_cast<int>(models.size());
  for (std::size_t i = 0; i < models.size(); ++i) g.cameras[i] = models[i];
  g.ground = ground;
  const Measurement m = palvol::testing::measure_capture(g, a.working_volume, loaded);
  EXPECT_FALSE(m.reasons & kCalibrationDrift) << "camera " << m.drift_camera << ", " << m.drift_mm << " mm";
}

// More than re-levelling may correct: refused, naming the camera.
TEST(Relevel, RefusesATurnBeyondItsMaximum) {
  const Arch a = arch(true);
  sim::Knock k;
  k.camera = 1;  // right
  k.axis = Eigen::Vector3d::UnitX();
  k.angle_deg = 4.0;
  auto r = calib::relevel(views_of(knocked_empty_arch(a, 1, k, 2)), calibration_of(a));
  ASSERT_FALSE(r);
  std::printf("refused: %s\n", r.error().message.c_str());
  EXPECT_NE(r.error().message.find("camera right: it would need"), std::string::npos) << r.error().message;
}

constexpr double kManualMargin = 0.5, kAutoMargin = 1.0;  // percentage points, see below

TEST(Accuracy, RecoveredCalibrationMeasuresThePaperCasesLikeTruePoses) {
  const Arch a = arch(true);
  ArchGeometry truth;
  truth.camera_count = static_cast<int>(a.cameras.size());
  for (std::size_t i = 0; i < a.cameras.size(); ++i) truth.cameras[i] = a.cameras[i].model;
  PipelineConfig cfg;
  cfg.working_volume = a.working_volume;
  std::vector<Pipeline> pipes;
  pipes.push_back(*Pipeline::create(truth, cfg));
  for (const char* method : {"manual", "auto"}) {
    auto sc = simulated_calibration(a, method, 1);
    ASSERT_TRUE(sc) << sc.error().message;
    ArchGeometry g = truth;
    std::vector<CameraModel> models(g.cameras.begin(), g.cameras.begin() + g.camera_count);
    ASSERT_TRUE(calib::apply(sc->calibration, models, g.ground));
    for (std::size_t i = 0; i < models.size(); ++i) g.cameras[i] = models[i];
    pipes.push_back(*Pipeline::create(g, cfg));
  }
  double sum[3] = {0, 0, 0};
  int n = 0;
  sim::ArchRenderer renderer(a);
  Capture c;
  for (int k = 1; k <= 15; ++k) {
    char name[64];
    std::snprintf(name, sizeof name, "%s/etc/scenes/case%02d.json", PALVOL_SOURCE_DIR, k);
    auto scene = sim::load_scene(name);
    ASSERT_TRUE(scene) << scene.error().message;
    renderer.render(*scene, 1, c);
    std::vector<FrameView> frames;
    for (const auto& cam : c.cameras) frames.push_back(cam.view());
    for (std::size_t p = 0; p < 3; ++p) {
      Measurement m;
      pipes[p].measure(frames, method_bit(VolumeMethod::HeightMap), m);
      sum[p] += std::abs(m.result(VolumeMethod::HeightMap).volume_m3 / scene->truth.volume_m3 - 1.0) * 100;
    }
    ++n;
  }
  std::printf("heightmap mean |error| over the 15 cases: true %.2f %%, manual %.2f %%, auto %.2f %%\n", sum[0] / n, sum[1] / n,
              sum[2] / n);
  EXPECT_LE(sum[1] / n, sum[0] / n + kManualMargin);
  EXPECT_LE(sum[2] / n, sum[0] / n + kAutoMargin);
}
