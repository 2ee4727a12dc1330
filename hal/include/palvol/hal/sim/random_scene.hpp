// Randomised scenes and arches (docs/simulator.md, "Random scenes"): one seed draws a whole arch
// (1 to 4 cameras of either technology, jittered as an installer leaves them) and a whole scene
// (pallet, goods, what stands around them) from documented distributions wider than real sites,
// with the truth of the goods alone and what a correct pipeline must say of its validity.
// Deterministic: the same seed gives the same arch, solids and truth on every run.
#pragma once

#include "palvol/hal/arch.hpp"
#include "palvol/hal/sim/scene.hpp"

#include <Eigen/Geometry>

#include <cstdint>
#include <string>
#include <vector>

namespace palvol::sim {

enum class ArchClass : std::uint8_t { Three, TopOnly, SidesOnly, Four };
inline constexpr int kArchClassCount = 4;
[[nodiscard]] const char* arch_class_name(ArchClass c);  // "three", "top_only", "sides_only", "four"

enum class PalletKind : std::uint8_t { BlackPlastic, EurWood, HalfWood, IndustrialWood, Plastic150, SlipSheet };
inline constexpr int kPalletKindCount = 6;
[[nodiscard]] const char* pallet_kind_name(PalletKind k);  // "black_plastic", "eur_wood", ...

enum class Handling : std::uint8_t { None, HandTruck, Forklift };
enum class OperatorPose : std::uint8_t { None, Holding, Beside, Touching };
enum class LoadStyle : std::uint8_t { Stacks, Cylinders, Mixed, Wrapped };

// What one seed drew, beside the scene itself: for the description, the tests and the bench.
struct RandomDraw {
  ArchClass arch_class = ArchClass::Three;
  int sl_cameras = 0, tof_cameras = 0;
  double top_height_m = 0;  // the top camera's height above the floor (0: none)

  PalletKind pallet = PalletKind::EurWood;
  double pallet_length_m = 1.2, pallet_width_m = 0.8, pallet_height_m = 0.144;  // slip sheet: 0.002
  Eigen::Vector2d pallet_center = Eigen::Vector2d::Zero();                      // world
  double pallet_yaw_deg = 0;
  double lift_m = 0;      // the pallet's underside above the floor
  double overhang_m = 0;  // the most the goods reach past the pallet's edge (<= 0.05)

  LoadStyle style = LoadStyle::Stacks;
  int stacks = 0;        // cells of the load (stacks, drums, roll groups)
  double max_gap_m = 0;  // the widest gap between two stacks
  int boxes = 0, cylinders_upright = 0, cylinders_lying = 0;
  int dark_cartons = 0, bright_cartons = 0;
  bool leaning = false, yawed_box = false, wrapped = false, tall = false;

  Handling handling = Handling::None;
  double handle_deg = 0;  // hand truck: the handle's angle from the vertical
  double foot_m = 0;      // hand truck: the handle's foot beyond the pallet's end
  double mast_m = 0;      // forklift: the mast beyond the pallet's end
  OperatorPose person = OperatorPose::None;
  double person_height_m = 0;
  bool next_pallet = false, wall = false, rack = false, floor_carton = false, floor_film = false;
  double next_gap_m = 0;
};

struct RandomScene {
  std::uint64_t seed = 0;
  Arch arch;    // its working volume is sized from its cameras
  Scene scene;  // scene.truth carries expect_valid, expect_reasons, arch_class, scene, description
  RandomDraw draw;
};

struct RandomSceneOptions {
  // Trace every camera (noise-free, coarse) to decide whether the goods are seen: the truth's
  // expect_valid and expect_reasons. Off, they are left unset (faster, for distribution tests).
  bool visibility = true;
};

[[nodiscard]] RandomScene draw_random_scene(std::uint64_t seed, const RandomSceneOptions& options = {});

// Sets scene.truth.expect_valid and expect_reasons from rs.arch and rs.scene.solids (what
// draw_random_scene does with options.visibility): each of the goods' five extremes (its outermost
// 3 cm towards -x, +x, -y, +y of the pallet and its top 3 cm) must show at least 10 cm² of goods
// surface to some camera within its range (a noise-free trace). One that no camera sees even with
// only the pallet and the goods there, or goods outside the working volume: "load-out-of-view";
// one that only the truck, forklift, a person or clutter hide: "load-occluded".
void judge_visibility(RandomScene& rs);

// A knock (docs/simulator.md, "Knocks"): one camera out of the pose its calibration says, as a
// forklift or a cleaner leaves it. Drawn for half of the seeds, from its own stream (the scene
// stays the seed's): the camera, a turn of 0.2-3 deg about an axis of any direction through its
// optical centre, a shift of 2-50 mm in any direction, or both (a third each).
struct Knock {
  int camera = -1;                                  // index into Arch::cameras; -1: no knock
  Eigen::Vector3d axis = Eigen::Vector3d::UnitX();  // camera frame
  double angle_deg = 0;
  Eigen::Vector3d shift_mm = Eigen::Vector3d::Zero();  // camera frame
  // At least 0.5 deg or 10 mm: the knocks a dimensioner must notice.
  [[nodiscard]] bool significant() const { return camera >= 0 && (angle_deg >= 0.5 || shift_mm.norm() >= 10.0); }
};
[[nodiscard]] Knock draw_knock(std::uint64_t seed, const Arch& arch);
// The camera's pose after the knock: camera_to_world · (turn about the centre, then the shift).
[[nodiscard]] Pose knocked_pose(const Pose& camera_to_world, const Knock& k);

}  // namespace palvol::sim
