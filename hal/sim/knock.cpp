// A knocked camera for the randomiser (random_scene.hpp, docs/simulator.md "Knocks").
#include "palvol/hal/sim/random_scene.hpp"
#include "rng.hpp"

#include <numbers>

namespace palvol::sim {

namespace {

// A direction uniform on the sphere.
Eigen::Vector3d any_direction(Rng& rng) {
  for (;;) {
    const Eigen::Vector3d v(rng.uniform(-1, 1), rng.uniform(-1, 1), rng.uniform(-1, 1));
    if (v.norm() > 0.1 && v.norm() <= 1.0) return v.normalized();
  }
}

}  // namespace

Knock draw_knock(std::uint64_t seed, const Arch& arch) {
  Rng rng(seed ^ 0x6B6E6F636B5F5F31ull);  // its own stream: the scene's draws stay as they were
  Knock k;
  if (arch.cameras.empty() || !rng.chance(0.5)) return k;
  k.camera = rng.integer(0, static_cast<int>(arch.cameras.size()) - 1);
  const int kind = rng.integer(0, 2);  // 0 a turn, 1 a shift, 2 both
  k.axis = any_direction(rng);
  if (kind != 1) k.angle_deg = rng.uniform(0.2, 3.0);
  const Eigen::Vector3d dir = any_direction(rng);
  if (kind != 0) k.shift_mm = dir * rng.uniform(2.0, 50.0);
  return k;
}

Pose knocked_pose(const Pose& camera_to_world, const Knock& k) {
  Pose m = Pose::Identity();
  m.linear() = Eigen::AngleAxisd(k.angle_deg * std::numbers::pi / 180.0, k.axis).toRotationMatrix();
  m.translation() = k.shift_mm / 1000.0;
  return camera_to_world * m;
}

}  // namespace palvol::sim
