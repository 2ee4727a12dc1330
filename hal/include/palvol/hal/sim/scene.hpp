// What the simulated arch sees (docs/scene-format.md): floor, pallet, pallet truck, operator, clutter
// (walls, racks) and the load, all built from oriented boxes with a material each.
#pragma once

#include "palvol/base/result.hpp"
#include "palvol/hal/capture.hpp"

#include <Eigen/Geometry>

#include <filesystem>
#include <optional>
#include <string>
#include <vector>

namespace palvol::sim {

// Optical properties that the sensor models read. Figures are chosen to reproduce the paper's §2
// observations (black plastic: low ToF amplitude and a specular highlight under the top camera).
struct Material {
  const char* name;
  float ir_albedo;   // diffuse reflectivity at the ToF/SL wavelength (~850 nm)
  float specular;    // strength of the mirror lobe seen by a co-located emitter/receiver
  float sl_dropout;  // per-pixel probability that the structured-light pattern is not decoded
  Rgb8 color;        // default visible colour
};

enum class MaterialId : std::uint8_t {
  Concrete,
  Cardboard,
  Wood,
  BlackPlastic,
  WhitePlastic,
  Paper,
  PaintedMetal,
  Fabric,
  DarkCardboard,
  StretchFilm,
  Count
};

[[nodiscard]] const Material& material(MaterialId id);
[[nodiscard]] Result<MaterialId> material_from_name(std::string_view name);

// An oriented solid in world coordinates, p = center + rotation * q in its own frame q:
// - a box: |q_i| <= half_size_i;
// - a cylinder (random scenes' drums, rolls and wheels, docs/simulator.md): its axis is its own z,
//   q_x² + q_y² <= half_size_x² and |q_z| <= half_size_z; half_size_y equals half_size_x, so
//   half_size is also the half-size of its bounding box.
struct Solid {
  Eigen::Vector3d center = Eigen::Vector3d::Zero();
  Eigen::Matrix3d rotation = Eigen::Matrix3d::Identity();
  Eigen::Vector3d half_size = Eigen::Vector3d::Zero();
  MaterialId material = MaterialId::Cardboard;
  Rgb8 color;
  enum class Role : std::uint8_t { Load, Pallet, Truck, Operator, Clutter } role = Role::Load;
  enum class Shape : std::uint8_t { Box, Cylinder } shape = Shape::Box;

  [[nodiscard]] double volume() const;
  // Height of the solid's highest point above the floor (z).
  [[nodiscard]] double top() const;
};

// The pallet's outline on the floor (world frame): its centre, the direction of its length.
struct PalletOutline {
  Eigen::Vector2d center = Eigen::Vector2d::Zero();
  double yaw_rad = 0;
  double length_m = 1.2, width_m = 0.8;
};

struct Scene {
  std::string name;
  std::string description;
  std::vector<Solid> solids;            // everything but the floor (z = 0, concrete)
  Truth truth;                          // of the load, as the capture format defines it
  double deck_height_m = 0;             // top of the pallet deck above the floor
  std::optional<PalletOutline> pallet;  // none: the goods stand on the floor (type "none")
};

// The truth of `scene.solids`' load (Role::Load) over `scene.deck_height_m`: the volume, the
// smallest upright box around it, the boxes and, with a pallet, the load's placement on it
// (docs/scene-format.md, "Truth"). Replaces scene.truth's volume, dimensions, boxes and placement;
// keeps its other fields.
void compute_truth(Scene& scene);

// Whether two solids interpenetrate by more than `slack` (a separating-axis test of their boxes;
// a cylinder is tested as its bounding box, which is conservative).
[[nodiscard]] bool overlaps(const Solid& a, const Solid& b, double slack);

// Points of a solid's outline: a box's 8 corners; a cylinder's two rims, `rim_points` each.
[[nodiscard]] std::vector<Eigen::Vector3d> outline_points(const Solid& s, int rim_points = 360);

// Loads and validates a scene file; errors name the file and the field (e.g. boxes[3].size).
[[nodiscard]] Result<Scene> load_scene(const std::filesystem::path& path);
[[nodiscard]] Result<Scene> parse_scene(const std::string& json_text, const std::string& source_name);

}  // namespace palvol::sim
