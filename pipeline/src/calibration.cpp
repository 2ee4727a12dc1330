#include "palvol/pipeline/calibration.hpp"

#include <Eigen/Geometry>

#include <algorithm>
#include <numbers>

namespace palvol::calib {

Result<> apply(const Calibration& c, std::span<CameraModel> cameras, GroundPlane& ground) {
  for (auto& cam : cameras) {
    auto it = std::find_if(c.cameras.begin(), c.cameras.end(), [&](const CameraCalibration& k) { return k.name == cam.name; });
    if (it == c.cameras.end()) return fail("calibration has no camera \"" + cam.name + "\"");
    cam.camera_to_world = it->camera_to_world;
  }
  ground = c.ground;
  return {};
}

double rotation_deg(const Pose& a, const Pose& b) {
  return Eigen::AngleAxisd(a.linear().transpose() * b.linear()).angle() * 180.0 / std::numbers::pi;
}

double translation_mm(const Pose& a, const Pose& b) { return (a.translation() - b.translation()).norm() * 1000.0; }

}  // namespace palvol::calib
