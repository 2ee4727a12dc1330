// What a calibration is, as data (paper §3.1 ground plane, §4 registration): each camera's pose
// and the floor, and the inputs commissioning works from (clicked keypoints, a reference box).
// Pure: no file is read here. The calibration file's reader and writer are the HAL's
// (palvol/hal/calibration_file.hpp); the algorithms that compute one are in
// pipeline/calibration/ (host only, PCL).
#pragma once

#include "palvol/base/result.hpp"
#include "palvol/pipeline/types.hpp"

#include <Eigen/Core>

#include <span>
#include <string>
#include <vector>

namespace palvol::calib {

// §4: "the user will select some keypoints ... and define correspondences".
struct Keypoint {
  std::string id;
  std::string camera;
  double u = 0, v = 0;  // depth-image pixel; (0, 0) is the centre of the top-left pixel
  int line = 0;         // where it was read (for messages)
};

// A reference box of known size on the floor (the automatic method, ours).
struct Target {
  Eigen::Vector3d size = Eigen::Vector3d::Zero();  // length (box x), width, height, metres
};

struct CameraCalibration {
  std::string name;
  Pose camera_to_world = Pose::Identity();
  bool reference = false;
  int keypoints = 0;           // manual: keypoints used; auto: box planes found
  double residual_rms_mm = 0;  // manual: Arun keypoint residual; auto: box-plane fit RMS
  bool icp_run = false;
  std::string icp_partner;    // the camera it was registered to
  double icp_fitness_mm = 0;  // RMS distance of ICP's final correspondences
  double icp_change_mm = 0;   // how far ICP moved the camera centre
  double icp_change_deg = 0;  // and turned it
};

struct Calibration {
  std::string created;               // ISO 8601 UTC; stamped by whoever writes the file
  std::string method;                // "ground", "manual", "auto"
  std::vector<std::string> sources;  // the captures it came from
  std::string reference;             // name of the reference camera
  GroundPlane ground;
  std::vector<CameraCalibration> cameras;
};

// Overrides the poses (matched by camera name) and the floor; every camera must be in `c`.
[[nodiscard]] Result<> apply(const Calibration& c, std::span<CameraModel> cameras, GroundPlane& ground);

// Angle of the rotation between two poses (degrees) and distance of their origins (mm).
[[nodiscard]] double rotation_deg(const Pose& a, const Pose& b);
[[nodiscard]] double translation_mm(const Pose& a, const Pose& b);

}  // namespace palvol::calib
