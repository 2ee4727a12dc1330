// Re-levelling (docs/calibration.md, "Drift"): a knocked camera's pitch, roll and height
// corrected from its floor, with the pipeline's own pose check (pipeline/src/pose_check.cpp)
// telling which camera is off and by how much. Offline: it builds a pipeline of its own.
#include "palvol/calibration/calibration.hpp"

#include "palvol/base/numeric.hpp"

#include <Eigen/Geometry>

#include <cmath>
#include <numbers>

namespace palvol::calib {

namespace {

constexpr int kSteps = 4;             // corrections at most: each one is a linearised step
constexpr int kMinFloorPoints = 300;  // a floor this small cannot re-level a camera
constexpr double kDegToRad = std::numbers::pi / 180.0;

// The floor's correction as a motion of the camera about its own centre `centre` (floor frame):
// a knock turns a camera in its bracket. The floor tells the turn about the horizontal axes and
// the height field it leaves, z = ω × (p − pivot) + t; about the centre that is the same turn and
// a vertical shift (the horizontal part of ω × (centre − pivot) is what the floor cannot see).
Eigen::Isometry3d correction(const PoseDrift::Estimate& e, const Eigen::Vector3f& pivot, const Eigen::Vector3d& centre) {
  const Eigen::Vector3d w = e.rotation_deg.cast<double>() * kDegToRad;
  Eigen::Isometry3d c = Eigen::Isometry3d::Identity();
  if (w.norm() > 0) c.linear() = Eigen::AngleAxisd(w.norm(), w.normalized()).toRotationMatrix();
  const double dz = e.shift_mm.z() / 1000.0 + w.cross(centre - pivot.cast<double>()).z();
  c.translation() = centre + Eigen::Vector3d(0, 0, dz) - c.linear() * centre;
  return c;
}

// The capture measured again and again, every camera whose floor is off (beyond three of its σ)
// corrected by it, until none is or kSteps corrections were made; `m` is the last measurement.
Result<> level(Pipeline& pipeline, ArchGeometry& g, std::span<const FrameView> frames, RelevelResult& out, Measurement& m) {
  const Eigen::Isometry3d floor_from_world = g.ground.floor_from_world();
  for (int step = 0; step <= kSteps; ++step) {
    pipeline.measure(frames, method_bit(VolumeMethod::HeightMap), m);
    bool moved = false;
    for (std::size_t i = 0; i < out.cameras.size(); ++i) {
      const PoseDrift& d = m.drift[i];
      RelevelCamera& r = out.cameras[i];
      r.floor_points = d.floor.points;
      r.after_mm = std::max(d.floor.effect_mm, d.overlap.effect_mm);
      if (step == 0) r.before_mm = r.after_mm;
      if (step == kSteps || d.floor_certain_mm() <= 0) continue;
      // Turn the camera's points back onto the floor: camera -> floor becomes C · (camera -> floor).
      Pose& pose = g.cameras[i].camera_to_world;
      const Eigen::Isometry3d c = correction(d.floor, m.pivot, (floor_from_world * pose).translation());
      pose = floor_from_world.inverse() * c * floor_from_world * pose;
      r.corrected = moved = true;
    }
    if (!moved) return {};
    PALVOL_CHECK(pipeline.set_geometry(g));
  }
  return {};
}

// Whether camera r's re-levelling holds: a corrected camera saw floor enough, within the maxima;
// every camera is within the bound now.
Result<> judge(const RelevelCamera& r, const PoseDrift& d, const RelevelOptions& opt, float bound_mm) {
  if (r.corrected && r.floor_points < kMinFloorPoints)
    return fail("camera " + r.name + ": sees too little floor to be re-levelled (" + std::to_string(r.floor_points) +
                " floor samples, needs " + std::to_string(kMinFloorPoints) + "); clear the arch and capture again");
  if (r.tilt_deg > opt.max_tilt_deg || std::abs(r.height_mm) > opt.max_height_mm)
    return fail("camera " + r.name + ": it would need " + format_number(r.tilt_deg, 2) + " deg and " +
                format_number(r.height_mm, 1) + " mm (at most " + format_number(opt.max_tilt_deg) + " deg, " +
                format_number(opt.max_height_mm) + " mm): more than re-levelling corrects; calibrate again");
  if (d.against(bound_mm) > 1.0f)
    return fail("camera " + r.name + ": still out of pose after re-levelling (" + format_number(r.after_mm, 1) +
                " mm against the other cameras): it moved along the floor or turned about the vertical, which the floor "
                "cannot tell; calibrate again (palvol calibrate extrinsics or auto)");
  return {};
}

}  // namespace

Result<RelevelResult> relevel(std::span<const CameraView> views, const Calibration& cal, const RelevelOptions& opt) {
  if (views.size() > static_cast<std::size_t>(kMaxCameras))
    return fail("relevel: more than " + std::to_string(kMaxCameras) + " cameras");
  ArchGeometry g;
  g.camera_count = static_cast<int>(views.size());
  std::vector<FrameView> frames;
  RelevelResult out;
  out.calibration = cal;
  out.calibration.method = "relevel";
  for (std::size_t i = 0; i < views.size(); ++i) {
    g.cameras[i] = views[i].model;
    frames.push_back(views[i].frame);
    out.cameras.push_back({views[i].model.name});
  }
  PALVOL_CHECK(apply(cal, std::span(g.cameras.data(), views.size()), g.ground));
  PipelineConfig pc = opt.pipeline;
  pc.pose_check = true;
  PALVOL_TRY(pipeline, Pipeline::create(g, pc));
  std::vector<Pose> calibrated;
  for (std::size_t i = 0; i < views.size(); ++i) calibrated.push_back(g.cameras[i].camera_to_world);
  Measurement m;
  PALVOL_CHECK(level(pipeline, g, frames, out, m));
  const Eigen::Isometry3d floor_from_world = g.ground.floor_from_world();
  for (std::size_t i = 0; i < views.size(); ++i) {
    RelevelCamera& r = out.cameras[i];
    const Pose& now = g.cameras[i].camera_to_world;
    r.tilt_deg = rotation_deg(calibrated[i], now);
    r.height_mm = ((floor_from_world * now).translation() - (floor_from_world * calibrated[i]).translation()).z() * 1000.0;
    PALVOL_CHECK(judge(r, m.drift[i], opt, pc.drift_bound_mm));
    for (CameraCalibration& k : out.calibration.cameras)
      if (k.name == r.name) k.camera_to_world = now;
  }
  return out;
}

}  // namespace palvol::calib
