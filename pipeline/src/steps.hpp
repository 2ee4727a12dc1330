// Internal: the pipeline's steps, one function each, in the order Pipeline::measure() runs them.
// The sections are the paper's ("Volume Estimation of Merchandise Using Multiple Range Cameras",
// docs/pipeline.md); "ours" marks what it does not have. Every step works in the Workspace's
// buffers and allocates nothing.
#pragma once

#include "workspace.hpp"

#include <cstdint>
#include <span>

namespace palvol {

// Steps 1-2 (deproject.cpp): each camera's depth -> floor-frame points with its calibrated pose
// (§4); floor points (§3.1 ground removal against the calibrated plane) and points outside the
// working volume are dropped; the colour/intensity filters' pallet candidates (§3.2) and the ToF
// mixed pixels (ours) are flagged; each image column's bottom edge is tracked for the deck.
void deproject(const PipelineConfig& cfg, const ArchGeometry& g, std::span<const FrameView> frames, Pipeline::Workspace& ws,
               Measurement& out);

// The pallet located (locate.cpp, ours, extending §3.2): the outline of a configured type that
// best covers what stands on the floor (Workspace::pallet; not found: pallet.found false).
// outline_fit_side() sizes its search's table at create().
void locate_pallet(const PipelineConfig& cfg, const ArchGeometry& g, Pipeline::Workspace& ws, Measurement& out);
inline constexpr float kOccupancyCell = 0.02f;  // the cells of the occupancy it searches
[[nodiscard]] int outline_fit_side(const PipelineConfig& cfg);

// The side cameras' column bottom edges (deck.cpp) into Workspace::deck_samples, deck_cam,
// deck_u (all, those on the pallet's outline, or those on or inside it), and their largest or
// lowest mode.
enum class EdgesWhere : std::uint8_t { Anywhere, OnOutline, InsideOutline };
[[nodiscard]] std::size_t collect_edges(const ArchGeometry& g, Pipeline::Workspace& ws, EdgesWhere where);
[[nodiscard]] bool edge_mode(const PipelineConfig& cfg, const Pipeline::Workspace& ws, std::size_t n, bool lowest, float& centre);
// What stands on the floor under the goods, from the side and end cameras' view of the outline's
// sides in bands above `lift` (underside.cpp): a pallet's blocks with openings between them, one
// face down to the floor (goods on a slip sheet, or on a pallet that returns no depth), or not
// told.
enum class Underside : std::uint8_t { Unknown, Blocks, Flat };
[[nodiscard]] Underside underside(const ArchGeometry& g, Pipeline::Workspace& ws, float lift);

// The deck height (deck.cpp, ours): the pallet's lift from its bottom edge in a side or end
// camera plus its type's height (the face's blocks tell a pallet from a slip sheet), or the deck
// seen from above around the goods; else the type's nominal height with kDeckAssumed. Sets
// out.deck_height_m, deck_source.
[[nodiscard]] float deck_height(const PipelineConfig& cfg, const ArchGeometry& g, Pipeline::Workspace& ws, Measurement& out);

// Step 3 (pallet.cpp, §3.2 pallet removal): the height (deck) filter below `cut` on the plain
// camera (with deck_filter on every camera), and the colour/intensity candidates near the deck of
// every camera but the ToF one, which keeps those for Algorithm 1.
void remove_pallet(const PipelineConfig& cfg, const ArchGeometry& g, Pipeline::Workspace& ws, float cut);

// Step 4 (reflection.cpp, §3.3 Algorithm 1): the reflection filter on each ToF camera with
// intensity, then that camera's candidates (those near the deck, step 3) are removed too.
void remove_reflections(const PipelineConfig& cfg, const ArchGeometry& g, Pipeline::Workspace& ws, Measurement& out);

// Whether the goods are what stands on the pallet found, inside its gate (the outline grown by
// overhang_allowance_m), rather than the paper's largest cluster.
[[nodiscard]] inline bool goods_by_pallet(const PipelineConfig& cfg, const Pipeline::Workspace& ws) {
  return ws.pallet.found && !cfg.load_is_largest_cluster;
}

// Step 5 (cluster.cpp, §3.2 Euclidean cluster extraction): marks the load's voxels and returns
// its points (0 and kNoLoad without one); then gather_load() moves the load's points to the
// cloud's front (Workspace::load_begin), labels every other point and returns the load's lowest
// height (infinity without a load).
[[nodiscard]] int cluster(const PipelineConfig& cfg, Pipeline::Workspace& ws, Measurement& out);
[[nodiscard]] float gather_load(const PipelineConfig& cfg, const ArchGeometry& g, Pipeline::Workspace& ws, Measurement& out);

// Step 6, the volume methods; each fills `out` from the load's points.
// §5.1 Algorithm 2 (voxel_method.cpp).
void voxel_method(const PipelineConfig& cfg, Pipeline::Workspace& ws, float min_dist, MethodResult& out);
// §5.2 Algorithm 3 (planes_method.cpp).
void planes_method(const PipelineConfig& cfg, const ArchGeometry& g, Pipeline::Workspace& ws, float min_dist, MethodResult& out);
// Ours: the fused height map (heightmap_method.cpp), its sides placed on the faces
// (refine_faces, faces.cpp).
void heightmap_method(const PipelineConfig& cfg, const ArchGeometry& g, Pipeline::Workspace& ws, float deck, MethodResult& out,
                      std::uint32_t& reasons);
void refine_faces(Pipeline::Workspace& ws, const ArchGeometry& geo, const Eigen::Vector2f& centre, float deck, float lost_pixels,
                  MethodResult& out);
// Its shadows (shadows.cpp): the cells the camera looking down cannot see beyond a tall surface's
// edge take the height of the surface that comes out of the shadow (`spacing`: the camera's
// sample spacing at the deck). Returns how many cells it filled.
std::size_t fill_shadows(const PipelineConfig& cfg, const ArchGeometry& geo, Pipeline::Workspace& ws,
                         const Pipeline::Workspace::Rect& box, float deck, float spacing);

// Step 6d (placement.cpp, ours): the load's placement on the pallet found (place_load(), from the
// best method's rectangle and the height map's footprint) into out.placement; unknown without a
// pallet (a slip sheet is none) or a result.
void place_on_pallet(const PipelineConfig& cfg, const Pipeline::Workspace& ws, Measurement& out);

// Step 7 (pose_check.cpp, ours, extending §3.1 and §4): each camera's floor pixels against the
// calibrated floor and its load points against the other cameras' surfaces; out.drift, and
// kCalibrationDrift beyond drift_bound_mm. size_pose_check() sizes its buffers at create().
void check_poses(const PipelineConfig& cfg, const ArchGeometry& g, std::span<const FrameView> frames, Pipeline::Workspace& ws,
                 Measurement& out);
void size_pose_check(const PipelineConfig& cfg, const ArchGeometry& g, Pipeline::Workspace& ws);

// ---------------------------------------------------------------------------------------------
// The pallet filter (§3.2), written once. Deprojection flags the candidates; pallet removal and
// the reflection step remove what the rule says.

// The colour filter: the brightest channel at most `dark` is the black pallet.
[[gnu::always_inline]] inline std::uint8_t colour_candidate(Rgb8 c, int dark) {
  return static_cast<std::uint8_t>(((c.r <= dark) & (c.g <= dark) & (c.b <= dark)) * kPalletCandidate);
}
// The intensity filter: a ToF amplitude below `min` is the black pallet.
[[gnu::always_inline]] inline std::uint8_t intensity_candidate(std::uint16_t amplitude, std::uint16_t min) {
  return static_cast<std::uint8_t>((amplitude < min) * kPalletCandidate);
}
// Geometry before colour: a colour or intensity candidate higher than this above the deck cut
// (plus `noise`, twice a ToF point's widening of the cut: its depth noise grows as 1/amplitude,
// and the black pallet's deck is noisy) is not the pallet (a dark carton, a black drum) and stays.
inline constexpr float kCandidateBand = 0.03f;
// The top of that band near the deck.
[[gnu::always_inline]] inline float near_deck_limit(float cut, float noise) { return cut + kCandidateBand + noise; }
[[gnu::always_inline]] inline std::uint8_t candidates_near_deck(std::uint8_t flags, float z, float cut, float noise = 0) {
  return static_cast<std::uint8_t>(flags & ~((z >= near_deck_limit(cut, noise)) * kPalletCandidate));
}
// A ToF point's depth noise at amplitude `a`: σ = ref_sigma · ref_amplitude / a, at most 0.1 m
// (Cloud::sigma). The height filter widens the deck cut for it by three σ.
[[gnu::always_inline]] inline float tof_sigma(const PipelineConfig& cfg, std::uint16_t a) {
  return std::min(0.1f, cfg.tof_noise_ref_m * cfg.tof_noise_ref_amplitude / std::max<float>(1.0f, a));
}
// A structured-light camera's depth noise at `depth` metres (Nguyen et al.'s σz of the Kinect,
// docs/sensors.md).
[[gnu::always_inline]] inline float structured_light_sigma(float depth) {
  return 0.0012f + 0.0019f * (depth - 0.4f) * (depth - 0.4f);
}
// The widest spread of a ToF pixel's eight neighbours' depths that its depth noise σ makes on
// one surface, in mm: six σ (eight samples of N(0, σ) span more than that about once in 1 600).
[[gnu::always_inline]] inline int noise_spread(float sigma) { return static_cast<int>(6000.0f * sigma); }
// A mixed pixel whose neighbours spread within its own noise (kNoisy) and that lies well above the deck
// (as candidates_near_deck() decides) is a noisy surface, a dark carton's, and is kept; near the
// deck it stays mixed, as the black pallet's noisy deck should.
[[gnu::always_inline]] inline std::uint8_t noisy_above_deck(std::uint8_t flags, float z, float cut, float noise) {
  const std::uint8_t high = static_cast<std::uint8_t>(z >= near_deck_limit(cut, noise));
  const std::uint8_t noisy = static_cast<std::uint8_t>((flags & kNoisy) != 0);
  return static_cast<std::uint8_t>(flags & ~((high & noisy) * kMixed));
}
// The height filter's test: below the deck cut widened by the point's depth noise.
[[gnu::always_inline]] inline std::uint8_t below_deck(float z, float cut, float widen) {
  return static_cast<std::uint8_t>(z < cut + widen);
}
// The rule: a point is removed (kRemoved) when it is `below` the deck (1, with the height filter
// on) or a candidate whose removal is due (`drop_candidates` = kPalletCandidate, else 0).
// Branch-free, so the loops that apply it vectorise.
[[gnu::always_inline]] inline std::uint8_t pallet_filter(std::uint8_t flags, std::uint8_t below, std::uint8_t drop_candidates) {
  const std::uint8_t candidate = static_cast<std::uint8_t>((flags & drop_candidates) != 0);
  return static_cast<std::uint8_t>(flags | ((below | candidate) * kRemoved));
}

// ---------------------------------------------------------------------------------------------
// Shared by the volume methods.

// Footprint dimensions of a mask covering part of a grid (`origin`: its first cell's corner):
// minimum-area rectangle, length >= width.
[[nodiscard]] inline Dimensions footprint_dimensions(imgproc::ConstMask mask, Eigen::Vector2f origin, float cell,
                                                     Pipeline::Workspace& ws) {
  const imgproc::RotatedRect r = imgproc::mask_min_area_rect(mask, origin, cell, ws.rect_points, ws.rect_hull);
  Dimensions d;
  d.length_m = r.length;
  d.width_m = r.width;
  d.yaw_rad = r.angle_rad;
  d.center = r.center;
  return d;
}

// The first camera that looks down (the top camera), or none.
[[nodiscard]] inline const CameraWork* looking_down_camera(const ArchGeometry& g, const Pipeline::Workspace& ws) {
  for (int i = 0; i < g.camera_count; ++i)
    if (ws.cams[static_cast<std::size_t>(i)].looks_down) return &ws.cams[static_cast<std::size_t>(i)];
  return nullptr;
}
// Its height above the floor, for its ground sampling distance; `f_px` its fx. 0 and 0 without one.
[[nodiscard]] inline float top_camera_height(const ArchGeometry& g, const Pipeline::Workspace& ws, float& f_px) {
  const CameraWork* top = looking_down_camera(g, ws);
  f_px = top ? static_cast<float>(g.cameras[static_cast<std::size_t>(top - ws.cams.data())].intrinsics.fx) : 0.0f;
  return top ? top->t.z() : 0.0f;
}

}  // namespace palvol
