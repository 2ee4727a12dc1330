// Commissioning an arch (paper §3.1 ground plane, §4 3D registration): the floor by RANSAC, each
// camera's pose from corresponding keypoints (Arun's SVD, then ICP) or from a reference box of
// known size (ours), overlap residuals for drift checks, and the calibration file
// (docs/calibration.md). Offline work: allocates freely, never on the measuring path.
// PCL does the plane fits, Arun's SVD and ICP, but stays inside src/pcl_backend.cpp: this header
// speaks Eigen and palvol types only, so users of the library do not compile PCL.
#pragma once

#include "palvol/base/result.hpp"
#include "palvol/pipeline/calibration.hpp"
#include "palvol/pipeline/pipeline.hpp"
#include "palvol/pipeline/types.hpp"

#include <Eigen/Core>

#include <span>
#include <string>
#include <vector>

namespace palvol::calib {

// One camera's view as calibration reads it: model (intrinsics, name, the pose the capture
// carries) and its frame.
struct CameraView {
  CameraModel model;
  FrameView frame;
};

// Camera-frame points of every pixel with depth, `step` pixels apart; ToF mixed pixels at depth
// jumps (> 3 cm to both neighbours) are left out because they lie on no surface.
[[nodiscard]] std::vector<Eigen::Vector3f> deproject(const CameraView& v, int step = 1);

// The camera's depth noise (metres, one sigma), estimated from second differences of neighbouring
// pixels (a linear depth gradient cancels): the SR4000-class ToF camera reads the floor with
// centimetres of noise, the structured-light cameras with millimetres, so every inlier threshold
// scales with it.
[[nodiscard]] double depth_noise_m(const CameraView& v);

// The camera whose optical axis points most nearly straight down (the paper's top ToF camera).
// It is the reference: its pose in the capture defines the world frame (see docs/calibration.md).
[[nodiscard]] int default_reference(std::span<const CameraView> views);

// ---- ground (§3.1) -------------------------------------------------------------------------------
struct GroundOptions {
  double distance_m = 0.01;       // RANSAC inlier distance
  double min_inlier_ratio = 0.5;  // the floor must be the dominant plane: at least this share of points
  double max_tilt_deg = 10.0;     // ...with its normal this close to the capture pose's vertical
  double max_height_m = 0.15;     // ...and this close to the capture pose's z = 0
  int reference = -1;             // -1: default_reference()
};

struct GroundCamera {
  std::string name;
  Eigen::Vector4d plane_camera = Eigen::Vector4d::Zero();  // camera frame, normal towards the camera
  Eigen::Vector4d plane_world = Eigen::Vector4d::Zero();   // through the capture's pose, normal up
  int points = 0, inliers = 0;
  double inlier_ratio = 0, rms_mm = 0;
  double tilt_deg = 0;  // angle between the plane normal and the pose's vertical
  double height_m = 0;  // the plane's offset from the pose's z = 0
  std::string refusal;  // empty when the floor is the dominant plane
};

struct GroundResult {
  std::vector<GroundCamera> cameras;
  int reference = 0;
  GroundPlane ground;  // the reference camera's floor, world frame
  [[nodiscard]] bool ok() const;
};

[[nodiscard]] Result<GroundResult> calibrate_ground(std::span<const CameraView> views, const GroundOptions& opt = {});

// ---- keypoints (§4: "the user will select some keypoints ... and define correspondences") -------

// ---- extrinsics ----------------------------------------------------------------------------------
struct IcpOptions {
  bool enabled = true;
  double voxel_m = 0.01;  // clouds are reduced to one centroid per voxel first
  double max_correspondence_m = 0.05;
  int max_iterations = 60;
  double max_change_mm = 50.0;  // a larger correction than this is a diverged ICP
  double max_change_deg = 3.0;
  // A reference noisier than this (depth_noise_m) is not an ICP partner (see refine_icp).
  double max_partner_noise_m = 0.01;
  Box3 region{{-1.5f, -1.3f, -0.1f}, {1.5f, 1.3f, 2.0f}};  // world box the overlap is taken from
};

struct ExtrinsicsOptions {
  int reference = -1;             // -1: default_reference()
  int median_radius_px = 2;       // 3D of a keypoint: median depth of a (2r+1)^2 neighbourhood
  double max_residual_mm = 10.0;  // Arun keypoint residual RMS above this is refused
  double min_spread_m = 0.02;     // keypoints closer than this to a common line are "collinear"
  IcpOptions icp;
  GroundOptions ground;
};

// Keypoints -> Arun's SVD per camera against the cameras already posed (starting from the
// reference) -> ICP on the overlapping surfaces. Every refusal is an error naming its reason.
[[nodiscard]] Result<Calibration> calibrate_extrinsics(std::span<const CameraView> views, std::span<const Keypoint> keypoints,
                                                       const ExtrinsicsOptions& opt = {});

// ---- automatic, from a reference box (ours) -------------------------------------------------------

[[nodiscard]] Result<Calibration> calibrate_auto(std::span<const CameraView> views, const Target& target,
                                                 const ExtrinsicsOptions& opt = {});

// ---- drift check ---------------------------------------------------------------------------------
struct PairResidual {
  int a = 0, b = 0;
  int overlap_points = 0;  // points of a with a surface of b within 3 cm
  double median_mm = 0;    // median |point-to-plane distance|
  double rms_mm = 0;
};
// Every camera's points through `poses` (world), compared pairwise on their overlap.
[[nodiscard]] std::vector<PairResidual> overlap_residuals(std::span<const CameraView> views, std::span<const Pose> poses,
                                                          const IcpOptions& opt = {});

// ---- re-levelling (ours) ---------------------------------------------------------------------------
// A camera knocked in pitch, roll or height corrected from its floor (docs/calibration.md,
// "Drift"): the capture measured through `cal`, every camera whose floor the pose check finds off
// (beyond three of its σ) turned and raised by the floor's correction, again until none is; the
// others keep their poses. Refused, naming the camera: one that sees too little floor, a
// correction beyond the maxima, and a camera the other cameras still find out of pose once its
// floor is right (it moved along the floor or turned about the vertical, which the floor cannot
// tell: calibrate again). A camera that needed no correction may see little floor. Never writes a
// file; the caller stamps `created` and `sources`.
struct RelevelOptions {
  PipelineConfig pipeline;  // its working volume, pose check and drift bound
  double max_tilt_deg = 3.0;
  double max_height_mm = 60.0;
};
struct RelevelCamera {
  std::string name;
  int floor_points = 0;
  double tilt_deg = 0, height_mm = 0;  // the correction applied: the turn, and the centre raised by (0: none)
  double before_mm = 0, after_mm = 0;  // the drift's effect on the load, before and after (PoseDrift)
  bool corrected = false;
};
struct RelevelResult {
  Calibration calibration;  // method "relevel"
  std::vector<RelevelCamera> cameras;
};
[[nodiscard]] Result<RelevelResult> relevel(std::span<const CameraView> views, const Calibration& cal,
                                            const RelevelOptions& opt = {});

}  // namespace palvol::calib
