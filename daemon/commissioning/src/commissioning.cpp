#include "palvol/commissioning/commissioning.hpp"

#include "palvol/hal/sim/renderer.hpp"
#include "palvol/platform/files.hpp"

#include <algorithm>
#include <cmath>
#include <random>

namespace palvol::commissioning {

namespace {
sim::Solid box(double x, double y, double l, double w, double h, double yaw_deg) {
  sim::Solid s;
  s.center = {x, y, h / 2};
  s.rotation = Eigen::AngleAxisd(yaw_deg * M_PI / 180.0, Eigen::Vector3d::UnitZ()).toRotationMatrix();
  s.half_size = {l / 2, w / 2, h / 2};
  s.material = sim::MaterialId::Cardboard;
  s.color = sim::material(s.material).color;
  // Clutter is what the simulator's placement jitter leaves in place: the targets stand still.
  s.role = sim::Solid::Role::Clutter;
  return s;
}
double unit(std::mt19937_64& e) { return static_cast<double>(e() >> 11) * 0x1.0p-53; }
Eigen::Vector3d direction(std::mt19937_64& e) {
  const double z = 2 * unit(e) - 1, a = 2 * M_PI * unit(e), r = std::sqrt(1 - z * z);
  return {r * std::cos(a), r * std::sin(a), z};
}
}  // namespace

sim::Scene manual_scene() {
  sim::Scene s;
  s.name = "commissioning-manual";
  s.description = "two boxes with marks on their top faces";
  s.solids = {box(-0.33, -0.08, 0.5, 0.4, 0.3, 20), box(0.35, 0.12, 0.45, 0.35, 0.6, -15)};
  return s;
}

sim::Scene auto_scene() {
  sim::Scene s;
  s.name = "commissioning-auto";
  s.description = "one reference box of known size";
  const auto t = auto_target();
  s.solids = {box(0.0, 0.05, t.size.x(), t.size.y(), t.size.z(), 35)};
  return s;
}

calib::Target auto_target() {
  calib::Target t;
  t.size = {0.6, 0.4, 0.5};
  return t;
}

void perturb_poses(Capture& c, int reference, double mm, double deg, std::uint64_t seed) {
  std::mt19937_64 e(seed);
  for (std::size_t i = 0; i < c.cameras.size(); ++i) {
    if (static_cast<int>(i) == reference) continue;
    Pose& p = c.cameras[i].model.camera_to_world;
    const Eigen::AngleAxisd turn(deg * M_PI / 180.0, direction(e));
    p.linear() = (turn.toRotationMatrix() * p.linear()).eval();
    p.translation() += direction(e) * (mm / 1000.0);
  }
}

std::vector<calib::Keypoint> simulated_keypoints(const sim::Scene& scene, const Capture& rendered) {
  std::vector<calib::Keypoint> out;
  int n = 0;
  for (const auto& s : scene.solids)
    for (int corner = 0; corner < 4; ++corner) {
      const Eigen::Vector3d q((corner & 1 ? 1 : -1) * (s.half_size.x() - 0.05), (corner & 2 ? 1 : -1) * (s.half_size.y() - 0.05),
                              s.half_size.z());
      const Eigen::Vector3d X = s.center + s.rotation * q;
      const std::string id = "m" + std::to_string(++n);
      for (const auto& cam : rendered.cameras) {
        const Eigen::Vector3d p = cam.model.camera_to_world.inverse() * X;
        const Intrinsics& in = cam.model.intrinsics;
        if (p.z() <= 0) continue;
        const double u = in.fx * p.x() / p.z() + in.cx, v = in.fy * p.y() / p.z() + in.cy;
        if (u < 3 || v < 3 || u > in.width - 4 || v > in.height - 4) continue;
        const int d = cam.depth[static_cast<std::size_t>(std::lround(v)) * static_cast<std::size_t>(in.width) +
                                static_cast<std::size_t>(std::lround(u))];
        if (d == 0 || std::abs(d / 1000.0 - p.z()) > 0.02) continue;
        out.push_back({id, cam.model.name, u, v, 0});
      }
    }
  return out;
}

std::vector<calib::CameraView> views_of(const Capture& c) {
  std::vector<calib::CameraView> v;
  for (const auto& cam : c.cameras) v.push_back({cam.model, cam.view()});
  return v;
}

Result<SimulatedInputs> simulated_inputs(const Arch& arch, const std::string& method, std::uint64_t seed) {
  const bool manual = method == "manual";
  if (!manual && method != "auto") return fail("calibration method: expected manual or auto, got \"" + method + "\"");
  SimulatedInputs in;
  in.method = method;
  in.seed = seed;
  in.scene = manual ? manual_scene() : auto_scene();
  in.capture = sim::simulate(arch, in.scene, seed);
  for (const auto& cam : in.capture.cameras) in.truth.push_back(cam.model.camera_to_world);
  in.keypoints = simulated_keypoints(in.scene, in.capture);
  in.reference = calib::default_reference(views_of(in.capture));
  perturb_poses(in.capture, in.reference, 30.0, 2.0, seed);
  return in;
}

Result<> write_inputs(const SimulatedInputs& in, const std::filesystem::path& dir) {
  PALVOL_CHECK(write_capture(in.capture, dir / "capture"));
  if (in.method == "manual") return write_file_atomic(dir / "keypoints.txt", calib::format_keypoints(in.keypoints));
  return write_file_atomic(dir / "target.toml", "# the reference box, metres: length, width, height\nsize_m = [0.6, 0.4, 0.5]\n");
}

Result<SimulatedCalibration> calibrate(const SimulatedInputs& in, const calib::ExtrinsicsOptions& opt) {
  const auto views = views_of(in.capture);
  auto cal = in.method == "manual" ? calib::calibrate_extrinsics(views, in.keypoints, opt)
                                   : calib::calibrate_auto(views, auto_target(), opt);
  if (!cal) return std::unexpected(cal.error());
  cal->sources = {"simulated " + in.scene.name + ", seed " + std::to_string(in.seed)};
  SimulatedCalibration out;
  out.truth = in.truth;
  for (std::size_t i = 0; i < out.truth.size(); ++i) {
    out.max_mm = std::max(out.max_mm, calib::translation_mm(cal->cameras[i].camera_to_world, out.truth[i]));
    out.max_deg = std::max(out.max_deg, calib::rotation_deg(cal->cameras[i].camera_to_world, out.truth[i]));
  }
  out.calibration = std::move(*cal);
  return out;
}

Result<SimulatedCalibration> simulated_calibration(const Arch& arch, const std::string& method, std::uint64_t seed,
                                                   const calib::ExtrinsicsOptions& opt) {
  PALVOL_TRY(in, simulated_inputs(arch, method, seed));
  return calibrate(in, opt);
}

}  // namespace palvol::commissioning
