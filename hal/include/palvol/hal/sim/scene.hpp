// What the simulated arch sees (docs/scene-format.md): floor, pallet, pallet truck, operator, clutter
// (walls, racks) and the load, all built from oriented boxes with a material each.
#pragma once

#include "palvol/hal/capture.hpp"
#include "palvol/base/result.hpp"

#include <Eigen/Geometry>

#include <filesystem>
#include <string>
#include <vector>

namespace palvol::sim {

// Optical properties that the sensor models read. Figures are chosen to reproduce the paper's §2
// observations (black plastic: low ToF amplitude and a specular highlight under the top camera).
struct Material {
  const char* name;
  float ir_albedo;     // diffuse reflectivity at the ToF/SL wavelength (~850 nm)
  float specular;      // strength of the mirror lobe seen by a co-located emitter/receiver
  float sl_dropout;    // per-pixel probability that the structured-light pattern is not decoded
  Rgb8 color;          // default visible colour
};

enum class MaterialId : std::uint8_t { Concrete, Cardboard, Wood, BlackPlastic, WhitePlastic, Paper, PaintedMetal, Fabric, Count };

[[nodiscard]] const Material& material(MaterialId id);
[[nodiscard]] Result<MaterialId> material_from_name(std::string_view name);

// An oriented box in world coordinates: points p = center + rotation * q with |q_i| <= half_size_i.
struct Solid {
  Eigen::Vector3d center = Eigen::Vector3d::Zero();
  Eigen::Matrix3d rotation = Eigen::Matrix3d::Identity();
  Eigen::Vector3d half_size = Eigen::Vector3d::Zero();
  MaterialId material = MaterialId::Cardboard;
  Rgb8 color;
  enum class Role : std::uint8_t { Load, Pallet, Truck, Operator, Clutter } role = Role::Load;
};

struct Scene {
  std::string name;
  std::string description;
  std::vector<Solid> solids;  // everything but the floor (z = 0, concrete)
  Truth truth;                // of the load, as the capture format defines it
  double deck_height_m = 0;   // top of the pallet deck above the floor
};

// Loads and validates a scene file; errors name the file and the field (e.g. boxes[3].size).
[[nodiscard]] Result<Scene> load_scene(const std::filesystem::path& path);
[[nodiscard]] Result<Scene> parse_scene(const std::string& json_text, const std::string& source_name);

}  // namespace palvol::sim
