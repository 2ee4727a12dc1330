// The only door to PCL (src/pcl_backend.cpp): plain Eigen in and out, so PCL's heavy headers are
// compiled once (docs: /work notes, ~15 s and 1 GB per translation unit with ICP).
#pragma once

#include "palvol/base/result.hpp"

#include <Eigen/Geometry>

#include <optional>
#include <span>
#include <vector>

namespace palvol::calib::detail {

struct PlaneFit {
  Eigen::Vector4d plane = Eigen::Vector4d::Zero();  // unit normal, PCL's orientation
  std::vector<int> inliers;
  double rms_m = 0;
};

// RANSAC plane (pcl::SACSegmentation, coefficients refined on the inliers). With `axis`, only
// planes parallel to it (within `eps_deg`) are considered (vertical box faces: axis = up).
[[nodiscard]] Result<PlaneFit> ransac_plane(std::span<const Eigen::Vector3f> points, double distance_m,
                                            std::optional<Eigen::Vector3f> axis = std::nullopt, double eps_deg = 8.0);

// Arun et al.'s least-squares rigid transform (pcl::registration::TransformationEstimationSVD):
// dst ≈ T · src.
[[nodiscard]] Result<Eigen::Isometry3d> arun(std::span<const Eigen::Vector3d> src, std::span<const Eigen::Vector3d> dst);

struct IcpResult {
  bool converged = false;
  Eigen::Isometry3d delta = Eigen::Isometry3d::Identity();  // target ≈ delta · source
  double fitness_rms_m = 0;
};
// Generalized ICP (pcl::GeneralizedIterativeClosestPoint: plane-to-plane, suits the arch's floor
// and box faces seen from very different viewpoints, §4).
[[nodiscard]] Result<IcpResult> icp(std::span<const Eigen::Vector3f> source, std::span<const Eigen::Vector3f> target,
                                    double max_correspondence_m, int max_iterations);

// For each source point with a target neighbour within `max_m`: |distance| to the plane through
// its 8 nearest target points (pcl::KdTreeFLANN).
[[nodiscard]] std::vector<double> point_to_plane(std::span<const Eigen::Vector3f> source, std::span<const Eigen::Vector3f> target,
                                                 double max_m);

}  // namespace palvol::calib::detail
