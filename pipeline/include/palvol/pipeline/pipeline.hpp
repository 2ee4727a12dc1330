// The measuring pipeline of the paper (§3 segmentation, §4 registration, §5 volume) in fixed
// memory. measure() runs the steps in this order, each a function of its own (pipeline/src/
// steps.hpp, one file per step; docs/pipeline.md):
//   1. depth -> points in the floor frame (§4: each camera's calibrated pose; §3.1: the floor
//      plane is z = 0); ToF mixed ("flying") pixels are flagged (ours)
//   2. ground removal against the calibrated plane (§3.1) and the working volume, in the same pass
//   3. the pallet located by the outline of a configured type (ours, extending §3.2) and its
//      deck measured: from its bottom edge in a side or end camera plus its type's height (its
//      blocks tell a pallet from a slip sheet), or from the deck a camera looking down sees
//      around the goods, else the type's nominal height (kDeckAssumed); then pallet removal
//      (§3.2): the colour filter near the deck, the intensity filter, and the height filter
//      cutting below the deck, widened by each point's expected depth noise (Nguyen's σz; the
//      ToF amplitude's), on every camera with deck_filter; the ToF camera's dark pixels go only
//      after step 4
//   4. reflection filter for the ToF camera (§3.3, Algorithm 1)
//   5. Euclidean clustering (§3.2) of what stands inside the pallet's outline grown by the
//      overhang allowance: every cluster there over the pallet is load (ours); the paper's
//      largest cluster with load_is_largest_cluster or when the pallet was not found
//   6. volume: voxel (§5.1, Algorithm 2) and projecting planes (§5.2, Algorithm 3) down to the
//      deck with the pallet found, else to the lowest load point (the paper's MinDist); a fused
//      height map (ours) down to the deck
//   7. every camera's pose checked (ours, docs/calibration.md "Drift"): its floor pixels against
//      the calibrated floor, its load points against the other cameras' surfaces; a drift that
//      moves the load by more than drift_bound_mm makes the result kCalibrationDrift
// Pipeline::create() sizes every buffer from the arch; measure() then allocates nothing
// (tests/test_pipeline_alloc.cpp), throws nothing, and reports problems as quality reasons in
// the Measurement.
#pragma once

#include "palvol/base/result.hpp"
#include "palvol/pipeline/imgproc.hpp"
#include "palvol/pipeline/types.hpp"

#include <algorithm>
#include <array>
#include <cstdint>
#include <memory>
#include <span>
#include <string>
#include <vector>

namespace palvol {

enum class VolumeMethod : std::uint8_t { Voxel = 0, Planes = 1, HeightMap = 2 };
inline constexpr int kMethodCount = 3;
[[nodiscard]] const char* method_name(VolumeMethod m);

using MethodMask = std::uint8_t;
inline constexpr MethodMask kAllMethods = 0x7;
[[nodiscard]] constexpr MethodMask method_bit(VolumeMethod m) { return static_cast<MethodMask>(1u << static_cast<unsigned>(m)); }

// A pallet type the site uses: its footprint (length >= width) and its deck's height above its
// underside. A type lower than kSlipSheetMaxHeight is a slip sheet: no blocks to see, its goods
// stand on the floor.
struct PalletType {
  std::string name;
  float length_m = 1.2f, width_m = 0.8f, height_m = 0.144f;
};
inline constexpr int kMaxPalletTypes = 8;
inline constexpr float kSlipSheetMaxHeight = 0.02f;

struct PipelineConfig {
  // The region the load can occupy, floor frame (x along travel, y across, z up). Walls, racks and
  // people beside the arch are outside it.
  Box3 working_volume{{-0.95f, -0.75f, 0.0f}, {0.95f, 0.75f, 2.0f}};  // the paper arch's (etc/arch/paper.toml)

  float ground_tolerance_m = 0.015f;  // §3.1: points this close to the floor plane are floor
  // Ours: a ToF pixel whose depth lies between its neighbours' on both sides of a jump larger
  // than this is a mixed ("flying") pixel and is dropped. 0 disables.
  float flying_pixel_jump_m = 0.03f;

  // Ours: the pallet types the site uses, most common first (docs/pipeline.md, "The pallet").
  // locate_pallet() finds the pallet by their outlines; where two share an outline, the first is
  // assumed until a camera tells them apart. Default: EUR (EN 13698-1), its half, the industrial
  // pallet, and slip sheets of the EUR and industrial sizes.
  std::array<PalletType, kMaxPalletTypes> pallet_types{{{"eur", 1.2f, 0.8f, 0.144f},
                                                        {"eur-half", 0.8f, 0.6f, 0.144f},
                                                        {"industrial", 1.2f, 1.0f, 0.144f},
                                                        {"slip-sheet", 1.2f, 0.8f, 0.002f},
                                                        {"slip-sheet-1000", 1.2f, 1.0f, 0.002f}}};
  int pallet_type_count = 5;
  // How far goods may reach beyond the pallet's outline; what stands further out is not goods.
  float overhang_allowance_m = 0.06f;

  // §3.2 pallet removal.
  bool estimate_deck = true;      // ours: measure the deck (side faces, the top camera's rim)
  float deck_max_m = 0.45f;       // highest plausible deck (a forklift lifts the pallet)
  float deck_margin_m = 0.012f;   // points below deck + margin are pallet (the deck filter, ours)
  float edge_lost_pixels = 1.0f;  // rows a structured-light camera loses at a silhouette (no depth)
  bool deck_filter = true;        // apply the deck filter to every camera, not only the plain one
  bool color_filter = true;       // colour camera: dark pixels are the black pallet
  int color_max_value = 50;       // max(r, g, b) at or below this is "black"
  bool intensity_filter = true;   // ToF camera: low amplitude is the black pallet
  int intensity_min = 800;        // amplitude counts below this are pallet
  // ToF range noise model for the noise-aware deck cut: sigma = ref_sigma * ref_amplitude / amplitude
  // (SR4000: 4 mm at the amplitude of a white target at 2 m).
  float tof_noise_ref_m = 0.004f;
  float tof_noise_ref_amplitude = 8000.0f;

  // §3.3 reflection filter (Algorithm 1).
  bool reflection_filter = true;
  int reflection_closing_px = 8;             // dilate+erode radius filling the reflection's hole
  float reflection_centre_fraction = 0.45f;  // candidates within this fraction of the half-diagonal
  float reflection_height_m = 0.06f;         // ...and at most this far above the pallet's points

  // §3.2 Euclidean clustering on a voxel grid of this size (26-connected voxels).
  float cluster_tolerance_m = 0.02f;
  int min_cluster_points = 300;
  // Occupied voxels the clustering keeps books for (fixed memory, 21 bytes each). Depth cameras
  // see surfaces: a full paper-arch load occupies ~10-30 k voxels of 2 cm. Beyond the limit the
  // remaining points join no cluster and the result is flagged kTooManyVoxels.
  int max_voxels = 1 << 17;
  // Which clusters are the load. The paper keeps the largest; real loads leave gaps between
  // stacks, so by default every cluster inside the gate and over the pallet is load (ours).
  bool load_is_largest_cluster = false;

  // §5.1 voxel method.
  float voxel_cell_m = 0.01f;
  // §5.2 projecting planes.
  float planes_bin_m = 0.002f;        // height histogram resolution
  float planes_tolerance_m = 0.015f;  // a point within this of a plane's height belongs to it
  int planes_min_points = 40;         // fewest ToF points that make a plane
  float planes_pixel_m = 0.005f;      // image resolution for the areas
  // Ours: fused height map.
  float heightmap_cell_m = 0.005f;
  float heightmap_step_m = 0.015f;  // neighbouring cells closer than this belong to one surface
  int heightmap_min_region_cells = 60;

  // Ours: the pose check (step 7). A camera whose drift would move the load's points by more than
  // this, beyond its noise (PoseDrift::against), makes the result not valid (docs/calibration.md,
  // "Drift").
  bool pose_check = true;
  float drift_bound_mm = 6.0f;
};

// Why a result cannot be trusted (bit flags). Some only warn (see kInvalidatingReasons).
enum QualityReason : std::uint32_t {
  kNoLoad = 1u << 0,                 // no cluster of goods at all
  kTooFewPoints = 1u << 1,           // the load has fewer points than min_cluster_points
  kLoadOutOfView = 1u << 2,          // the load touches the working volume's edge (or a top-only arch's image edge)
  kFootprintPartlyUnseen = 1u << 3,  // part of the footprint had no top-down observation
  kDeckAssumed = 1u << 4,       // the deck's height or kind is assumed: no camera saw the deck, or none told pallet from sheet
  kCameraNoData = 1u << 5,      // a camera delivered (almost) no valid depth
  kAmbiguousLoad = 1u << 6,     // a second cluster nearly as large as the load
  kFrameMismatch = 1u << 7,     // a frame's size disagrees with the arch
  kTooManyVoxels = 1u << 8,     // more occupied clustering voxels than max_voxels: points were left out
  kCalibrationDrift = 1u << 9,  // a camera is out of its calibrated pose (Measurement::drift_camera)
};
inline constexpr std::uint32_t kInvalidatingReasons =
    kNoLoad | kTooFewPoints | kLoadOutOfView | kCameraNoData | kFrameMismatch | kTooManyVoxels | kCalibrationDrift;
// Names of the set bits, comma-separated, into `buf`; returns buf.
const char* quality_text(std::uint32_t reasons, std::span<char> buf);

struct Dimensions {
  float length_m = 0;  // long side of the footprint's minimum-area rectangle
  float width_m = 0;
  float height_m = 0;  // deck to highest point
  float yaw_rad = 0;   // direction of the long side
  Eigen::Vector2f center = Eigen::Vector2f::Zero();
};

struct MethodResult {
  bool computed = false;
  double volume_m3 = 0;
  Dimensions dims;
  float time_ms = 0;
};

struct CameraStats {
  int valid = 0;       // pixels with depth
  int ground = 0;      // removed as floor (§3.1)
  int outside = 0;     // outside the working volume
  int pallet = 0;      // removed by the pallet filters (§3.2)
  int reflection = 0;  // removed by the reflection filter (§3.3)
  int clutter = 0;     // in a cluster other than the load
  int load = 0;        // points of the load
};

struct StageTimes {
  float deproject_ms = 0;   // steps 1-2
  float pallet_ms = 0;      // step 3 (with the deck estimate)
  float reflection_ms = 0;  // step 4
  float cluster_ms = 0;     // step 5
  float volume_ms = 0;      // step 6, all methods
  float placement_ms = 0;   // step 6d
  float pose_ms = 0;        // step 7
  float total_ms = 0;
};

// One camera's pose as step 7 finds it (pose_check.cpp, docs/calibration.md "Drift"). Two
// estimates of the small rigid motion that would bring its points back where they belong, both
// about `pivot` (floor frame) and as how far that motion moves a point of the load at most
// (`effect_mm`, with its 1σ uncertainty): from its floor pixels against z = 0 (tilt and height
// only), and from its load points against the other cameras' surfaces (all six; none on an arch
// of one camera or where the views share no surface). 0 points: that estimate was not made.
struct PoseDrift {
  struct Estimate {
    int points = 0;
    float rms_mm = 0;                                        // residual after the correction
    Eigen::Vector3f rotation_deg = Eigen::Vector3f::Zero();  // small-angle vector, floor frame
    Eigen::Vector3f shift_mm = Eigen::Vector3f::Zero();      // at the pivot
    float effect_mm = 0, effect_sigma_mm = 0;
  };
  Estimate floor, overlap;
  // How far each is beyond its noise: the floor's effect less three of its σ, the overlap's less
  // four (it also carries what two views of one surface differ by), in mm, at least 0.
  [[nodiscard]] float floor_certain_mm() const { return std::max(0.0f, floor.effect_mm - 3.0f * floor.effect_sigma_mm); }
  [[nodiscard]] float overlap_certain_mm() const { return std::max(0.0f, overlap.effect_mm - 4.0f * overlap.effect_sigma_mm); }
  // The drift against the bound (1: at it): the floor's against `bound_mm`, the overlap's against
  // kOverlapBoundScale times it.
  [[nodiscard]] float against(float bound_mm) const {
    return std::max(floor_certain_mm() / bound_mm, overlap_certain_mm() / (kOverlapBoundScale * bound_mm));
  }
  static constexpr float kOverlapBoundScale = 2.5f;
};

// Where the deck height came from (deck_height(), deck.cpp).
enum class DeckSource : std::uint8_t {
  Assumed,    // the pallet type's nominal height on the floor
  SideFaces,  // the pallet's bottom edge in a side or end camera, plus the type's height
  TopRim,     // the deck itself, seen by a camera looking down around the goods
};

[[nodiscard]] const char* deck_source_name(DeckSource s);  // "assumed", "side-faces", "top-rim"

struct Measurement {
  std::array<MethodResult, kMethodCount> methods{};
  VolumeMethod best = VolumeMethod::HeightMap;
  std::uint32_t reasons = 0;
  float deck_height_m = 0;
  DeckSource deck_source = DeckSource::Assumed;
  // The pallet found (locate_pallet): its type (index into PipelineConfig::pallet_types, -1 =
  // none found), centre and the direction of its length, floor frame.
  int pallet_type = -1;
  Eigen::Vector2f pallet_centre = Eigen::Vector2f::Zero();
  float pallet_yaw_rad = 0;
  // The load on the pallet found (ours, place_load(): placement.cpp), in the pallet's frame: x along
  // its length (pallet_yaw_rad), y across it, origin at its centre.
  struct Placement {
    bool known = false;                                  // a pallet (not a slip sheet) was found and a load measured
    Eigen::Vector2f offset_m = Eigen::Vector2f::Zero();  // load centre minus pallet centre
    float rotation_rad = 0;                              // the load's long side against the pallet's length, in (-pi/2, pi/2]
    std::array<float, 4> overhang_m{};                   // how far the load reaches beyond the outline: +x, -x, +y, -y (0 inside)
  };
  Placement placement;
  int clusters = 0;
  int load_points = 0;
  std::array<CameraStats, kMaxCameras> cameras{};
  int camera_count = 0;
  StageTimes times;
  // Step 7: each camera's pose drift about the pivot, the camera furthest against the bound
  // (PoseDrift::against; -1: none measured), its estimated effect on the load (mm) and how far it
  // is against the bound (1: at it).
  std::array<PoseDrift, kMaxCameras> drift{};
  Eigen::Vector3f pivot = Eigen::Vector3f::Zero();
  int drift_camera = -1;
  float drift_mm = 0, drift_against = 0;

  [[nodiscard]] bool valid() const { return (reasons & kInvalidatingReasons) == 0; }
  [[nodiscard]] bool deck_estimated() const { return deck_source != DeckSource::Assumed; }
  [[nodiscard]] const MethodResult& result(VolumeMethod m) const { return methods[static_cast<std::size_t>(m)]; }
};

// The load's placement on a pallet of `pallet_length_m` × `pallet_width_m` centred at
// `pallet_centre` with its length along `pallet_yaw_rad` (ours, placement.cpp): the offset and
// rotation from `load` (the best method's rectangle); the overhang per side the lesser of the
// rectangle's corners' reach and the footprint's (`footprint`: cells of `cell` m, its first
// cell's corner at `origin`, the edge at the outermost cells' centres as the height map's length
// takes it; empty: the corners alone). known = true; no allocation.
[[nodiscard]] Measurement::Placement place_load(const Dimensions& load, imgproc::ConstMask footprint, Eigen::Vector2f origin,
                                                float cell, Eigen::Vector2f pallet_centre, float pallet_yaw_rad,
                                                float pallet_length_m, float pallet_width_m);

// Per-pixel labels, kept for reports (`palvol measure --report`).
enum class PixelLabel : std::uint8_t { NoData, Ground, Outside, Pallet, Reflection, Clutter, Load };

class Pipeline {
 public:
  // Allocates every buffer the measurements need. Fails (at start-up, loudly) on a geometry or
  // configuration it cannot work with.
  [[nodiscard]] static Result<Pipeline> create(const ArchGeometry& geometry, const PipelineConfig& config);

  // New poses or floor (a calibration); resolutions and camera kinds must stay as created.
  [[nodiscard]] Result<> set_geometry(const ArchGeometry& geometry);

  // Measures one frame set (one frame per camera, in the geometry's camera order).
  // No allocation, no exception; everything it has to say is in `out`.
  void measure(std::span<const FrameView> frames, MethodMask methods, Measurement& out);

  [[nodiscard]] const PipelineConfig& config() const { return config_; }
  [[nodiscard]] const ArchGeometry& geometry() const { return geometry_; }

  // Views of the last measurement's intermediate results (valid until the next measure()).
  [[nodiscard]] ImageView<const PixelLabel> labels(int camera) const;
  [[nodiscard]] ImageView<const float> height_map() const;  // metres above floor, NaN = not load
  [[nodiscard]] imgproc::ConstMask footprint() const;       // height-map footprint
  [[nodiscard]] Eigen::Vector2f grid_origin() const { return {config_.working_volume.min.x(), config_.working_volume.min.y()}; }

  Pipeline(Pipeline&&) noexcept;
  Pipeline& operator=(Pipeline&&) noexcept;
  Pipeline(const Pipeline&) = delete;
  Pipeline& operator=(const Pipeline&) = delete;
  ~Pipeline();

  struct Workspace;  // all buffers, sized at create(); defined in src/workspace.hpp

 private:
  Pipeline(const ArchGeometry& g, const PipelineConfig& c);
  PipelineConfig config_;
  ArchGeometry geometry_;
  std::unique_ptr<Workspace> ws_;
};

}  // namespace palvol
