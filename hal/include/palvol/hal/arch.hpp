// The simulated arch's layout (docs/arch-format.md): cameras with their placement and sensor
// parameters, the working volume, and which sensor effects are switched on.
#pragma once

#include "palvol/base/result.hpp"
#include "palvol/pipeline/types.hpp"

#include <filesystem>
#include <string>
#include <string_view>
#include <vector>

namespace palvol {

// Each effect can be switched off on its own, so a test can isolate one (e.g. noise-free geometry).
struct SensorEffects {
  bool noise = true;             // depth noise (Nguyen 2012 for SL; amplitude-dependent for ToF), SL lateral jitter
  bool quantisation = true;      // SL disparity quantised to 1/8 px
  bool projector_shadow = true;  // SL: no depth where the projector cannot see
  bool edge_dropout = true;      // SL: no depth at silhouette edges
  bool material_dropout = true;  // SL: undecoded pattern on dark/glossy surfaces; grazing angles
  bool flying_pixels = true;     // ToF: mixed pixels at depth edges (2x2 phasor mixing)
  bool multipath = true;         // ToF: concave corners read too far
  bool specular = true;          // ToF: mirror highlight of glossy surfaces (the pallet, paper §3.3)
  bool interference = true;      // extra noise/holes where another emitter's light lands
  bool placement_jitter = true;  // the truck stops a little off the scene's nominal place (±15 mm x, ±10 mm y)

  static SensorEffects none();
};

struct ArchCamera {
  CameraModel model;
  double min_range_m = 0.8;
  double max_range_m = 3.5;
  double baseline_m = 0.075;  // SL: projector offset along the camera's +x axis
};

struct Arch {
  std::string name;
  std::vector<ArchCamera> cameras;
  Box3 working_volume;  // where the load may be, world frame (the pipeline's region of interest)
  SensorEffects effects;

  // The cameras as the pipeline sees them, floor at z = 0. Fails above kMaxCameras.
  [[nodiscard]] Result<ArchGeometry> geometry() const;
};

// The paper's arch (Fig. 12): Xtion Pro Live (colour) on the left, Xtion Pro on the right, SR4000
// on top looking straight down. etc/arch/paper.toml holds the same; a test keeps them equal.
[[nodiscard]] Arch paper_arch();

[[nodiscard]] Result<Arch> load_arch(const std::filesystem::path& path);
// The same from the file's text; `source_name` stands for the file in messages.
[[nodiscard]] Result<Arch> parse_arch(std::string_view text, std::string source_name);

// Camera-to-world pose of a camera at `position` looking at `target`; `image_down` is the world
// direction that should appear downwards in the image (projected orthogonal to the view axis).
[[nodiscard]] Pose look_at(const Eigen::Vector3d& position, const Eigen::Vector3d& target, const Eigen::Vector3d& image_down);

// Pinhole intrinsics from a field of view, principal point at the image centre.
[[nodiscard]] Intrinsics intrinsics_from_fov(int width, int height, double hfov_deg, double vfov_deg);

}  // namespace palvol
