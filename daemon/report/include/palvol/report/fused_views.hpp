// `palvol calibrate check --report OUTDIR`: every camera's points through its pose, coloured by
// camera, from the top and from the side, so a person sees where the cameras disagree.
#pragma once

#include "palvol/base/result.hpp"
#include "palvol/pipeline/types.hpp"
#include "palvol/report/picture.hpp"

#include <Eigen/Core>

#include <filesystem>
#include <span>
#include <string>
#include <vector>

namespace palvol::report {

struct CameraCloud {
  std::string name;
  Pose camera_to_world;
  std::vector<Eigen::Vector3f> points;  // camera frame, metres
};

// fused-top.png (x right, y up) and fused-side.png (x right, z up), each stamped with `stamp`.
[[nodiscard]] Result<> write_fused_views(const std::filesystem::path& dir, std::span<const CameraCloud> clouds,
                                         const Stamp& stamp);

}  // namespace palvol::report
