// Internal: the pipeline's buffers, all sized in Pipeline::create() (the steps that use them:
// steps.hpp).
#pragma once

#include "palvol/pipeline/pipeline.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <ranges>
#include <span>
#include <vector>

namespace palvol {

struct CameraWork {
  Eigen::Matrix3f R = Eigen::Matrix3f::Identity();  // camera -> floor frame
  Eigen::Vector3f t = Eigen::Vector3f::Zero();
  std::vector<float> xn, yn;  // (u - cx) / fx, (v - cy) / fy
  bool looks_down = false;    // optical axis within ~25° of straight down: a top camera
  int width = 0, height = 0;
  std::vector<PixelLabel> labels;
  std::vector<float> bottom_edge;          // per image column: lowest height of a vertical run (deck estimate)
  std::vector<float> bottom_x, bottom_y;   // where that lowest point is (the pallet's extent)
  std::vector<std::int32_t> bottom_v;      // ... its image row
  std::vector<float> bottom_dz;            // height one image row spans there (for the edge correction)
  std::vector<std::uint8_t> run;           // per image column: length of the current run
  std::vector<float> row_x, row_y, row_z;  // one row's points (deprojection's first pass)
  std::vector<std::uint8_t> row_keep;      // ... 1 where the point is kept (width rounded up to 8, padding 0)
  float fy = 0;
  std::size_t begin = 0, end = 0;  // this camera's points in the cloud: [begin, end)
  bool mixed = false;              // its points may carry kMixed (a ToF camera with the test on)
};

// The points that survive ground removal and the working volume, structure of arrays.
// After clustering only x, y, z and flags of the load's points (moved to the front, see
// Workspace::load_begin) are kept; the volume methods use pix and vox of those entries as
// per-point scratch (a cell or a layer index).
struct Cloud {
  std::vector<float> x, y, z;
  std::vector<std::uint32_t> pix;   // pixel index in its camera's image (whose points are CameraWork::begin..end)
  std::vector<std::uint8_t> flags;  // kPalletCandidate, kRemoved, kLoad, kMixed, kSnapped, kNoisy
  std::vector<float> sigma;         // a ToF point's depth noise (tof_sigma(), m); 0 for the others
  std::vector<std::int32_t> vox;    // index into the voxel grid's occupied list, -1 = none
  std::size_t size = 0;
};
inline constexpr std::uint8_t kPalletCandidate = 1;  // colour/intensity says pallet
inline constexpr std::uint8_t kRemoved = 2;          // removed by a filter
inline constexpr std::uint8_t kLoad = 4;             // in the load's cluster
inline constexpr std::uint8_t kMixed = 8;            // a ToF mixed (flying) pixel
inline constexpr std::uint8_t kSnapped = 16;         // ... moved to the top face it mostly covers (the height map's)
inline constexpr std::uint8_t kNoisy = 32;           // ... or a jump within its own depth noise (kept well above the deck)

struct VoxelGrid {
  int nx = 0, ny = 0, nz = 0;
  float cell = 0;
  Eigen::Vector3f origin = Eigen::Vector3f::Zero();
  std::vector<std::int32_t> slot;         // voxel -> index in occupied, -1 = empty
  std::vector<std::int32_t> occupied;     // linear voxel index of each occupied voxel
  std::vector<std::int32_t> parent;       // union-find over occupied indices
  std::vector<std::int32_t> points;       // points per occupied voxel, then per root
  std::vector<std::int32_t> over_pallet;  // points over the pallet per occupied voxel, then per root
  std::vector<std::int16_t> z_lo, z_hi;   // voxel layers spanned, per occupied voxel then per root
  std::vector<std::int16_t> z_over;       // the highest layer with points over the pallet (-1: none), likewise
  std::vector<std::uint8_t> is_load;
  std::size_t count = 0;
};

// A fixed-size 2D grid over the working volume's footprint.
struct Grid2 {
  int nx = 0, ny = 0;
  float cell = 0;
  Eigen::Vector2f origin = Eigen::Vector2f::Zero();
  [[nodiscard]] std::size_t size() const { return static_cast<std::size_t>(nx) * ny; }
  [[nodiscard]] int ix(float x) const { return std::clamp(static_cast<int>((x - origin.x()) / cell), 0, nx - 1); }
  [[nodiscard]] int iy(float y) const { return std::clamp(static_cast<int>((y - origin.y()) / cell), 0, ny - 1); }
  // The centre of cell (x, y), and of cell c = y · nx + x.
  [[nodiscard]] Eigen::Vector2f centre(int x, int y) const {
    return origin + Eigen::Vector2f(static_cast<float>(x) + 0.5f, static_cast<float>(y) + 0.5f) * cell;
  }
  [[nodiscard]] Eigen::Vector2f centre(std::size_t c) const {
    return centre(static_cast<int>(c % static_cast<std::size_t>(nx)), static_cast<int>(c / static_cast<std::size_t>(nx)));
  }
};

inline constexpr int kMaxPlanes = 32;

// A pallet's outline on the floor: centre, unit direction of its length, half length and width.
struct PalletPose {
  Eigen::Vector2f centre = Eigen::Vector2f::Zero();
  Eigen::Vector2f axis = Eigen::Vector2f::UnitX();
  float half_l = 0, half_w = 0;
  int type = -1;  // index into PipelineConfig::pallet_types
  bool found = false;
  // (along its length, across it) of a floor point, from the centre.
  [[nodiscard]] Eigen::Vector2f local(float x, float y) const {
    const float dx = x - centre.x(), dy = y - centre.y();
    return {dx * axis.x() + dy * axis.y(), -dx * axis.y() + dy * axis.x()};
  }
  // How far inside the outline a floor point lies (negative outside).
  [[nodiscard]] float inset(float x, float y) const {
    const Eigen::Vector2f q = local(x, y);
    return std::min(half_l - std::abs(q.x()), half_w - std::abs(q.y()));
  }
  // Inside the outline grown by `margin` on every side.
  [[nodiscard]] bool contains(float x, float y, float margin) const { return inset(x, y) >= -margin; }
};

struct Pipeline::Workspace {
  std::array<CameraWork, kMaxCameras> cams;
  Cloud cloud;
  VoxelGrid voxels;
  // After clustering the load's points (kLoad) are the cloud's first points, camera by camera:
  // camera i's are [load_begin[i], load_begin[i + 1]). Only these are valid from then on.
  std::array<std::size_t, kMaxCameras + 1> load_begin{};
  [[nodiscard]] std::ranges::iota_view<std::size_t, std::size_t> load_of(int camera) const {
    return {load_begin[static_cast<std::size_t>(camera)], load_begin[static_cast<std::size_t>(camera) + 1]};
  }
  [[nodiscard]] std::ranges::iota_view<std::size_t, std::size_t> load_all(int cameras) const {
    return {0, load_begin[static_cast<std::size_t>(cameras)]};
  }
  std::vector<float> deck_samples;     // the deck estimate's edges (deck.cpp), one per column at most
  std::vector<std::uint8_t> deck_cam;  // ... each one's camera
  std::vector<std::int32_t> deck_u;    // ... and image column
  // The pallet found by locate_pallet() (locate.cpp) and the occupancy it was found in.
  PalletPose pallet;
  Grid2 occ_grid;                             // 2 cm cells over the working volume's footprint
  std::vector<std::uint8_t> occ;              // per cell, the points 5 cm or more above the floor (mark_occupancy)
  std::vector<std::uint8_t> floor_seen;       // per cell, the floor points (mark_occupancy)
  std::vector<Eigen::Vector2f> occ_points;    // the occupied cells' centres
  std::vector<float> occ_x, occ_y;            // ... their coordinates, for the quartiles
  std::vector<Eigen::Vector2f> floor_points;  // the centres of the cells where only the floor was seen
  std::vector<Eigen::Vector2f> edge_points;   // the pallet's bottom edges seen by side cameras, on their mode
  std::vector<std::uint64_t> fit_table;       // a turned grid's summed-area table (fit_stage)

  int fit_side = 0;  // ... its cells per side (the table has one more)

  // Reflection filter images (the pixel grid of the largest ToF camera).
  std::vector<std::uint8_t> refl_low, refl_closed, refl_scratch;
  // A ToF camera's cloud index per pixel (-1: no point), for the height filter's neighbourhoods.
  std::vector<std::int32_t> tof_point;

  // Voxel method (Algorithm 2) columns.
  Grid2 vcol;
  std::vector<std::int16_t> vcol_top;
  std::vector<float> vcol_sum;
  std::vector<std::int32_t> vcol_n;
  std::vector<std::uint8_t> vcol_mask;

  // Projecting planes (Algorithm 3).
  Grid2 pimg;
  std::vector<std::int32_t> plane_hist;
  std::vector<std::uint8_t> plane_mask, plane_closed, plane_scratch;

  // Height map (ours).
  Grid2 hmap;
  // The cells the last measurements may have written (half-open): only these are cleared for the
  // next one. The whole grid after create().
  struct Rect {
    int x0 = 0, x1 = 0, y0 = 0, y1 = 0;
  } hm_dirty;
  // Per cell, what the load's points leave there, kept together: the accumulation visits the
  // cells in the points' order, and one cache line per point instead of four is what its time
  // is made of.
  struct HmCell {
    float max = -1.0f;       // highest point
    float top_sum = 0.0f;    // sum of the points within the top band of it
    std::int32_t top_n = 0;  // how many
    float top_var = 0.0f;    // the sum of their depth noises' variances (Cloud::sigma²)
    std::int32_t down = 0;   // points of the top (looking-down) camera
  };
  std::vector<HmCell> hm_cells;
  std::vector<float> hm_height;
  std::vector<float> hm_sigma;  // the noise (σ) of each cell's height
  std::vector<std::uint8_t> hm_mask, hm_scratch, hm_observed, hm_top_cover, hm_samples;
  std::vector<std::int32_t> hm_labels, hm_queue;
  std::vector<float> hm_values;
  std::vector<Eigen::Vector2f> face_points;  // per side: (across, along) of its face's points (refine_faces)
  std::vector<float> face_values;

  // The pose check (pose_check.cpp): one camera's floor samples at a time, and a coarse voxel grid
  // of every camera's load points, each voxel's moments kept per camera.
  struct PoseMoments {
    float n = 0;
    Eigen::Vector3f sum = Eigen::Vector3f::Zero();  // about the voxel's centre
    Eigen::Matrix3f outer = Eigen::Matrix3f::Zero();
  };
  struct PosePlane {
    Eigen::Vector3f mean = Eigen::Vector3f::Zero(), normal = Eigen::Vector3f::UnitZ();
    float var = -1;  // the thickness² (smallest eigenvalue); < 0: not a plane
  };
  std::vector<float> floor_x, floor_y, floor_z, floor_r;  // as many as the largest camera's samples
  std::vector<std::uint8_t> pose_busy, pose_scratch;      // the occupancy grid's cells near what stands
  int pose_nx = 0, pose_ny = 0, pose_nz = 0;
  float pose_cell = 0;
  Eigen::Vector3f pose_origin = Eigen::Vector3f::Zero();
  std::vector<std::int32_t> pose_slot;       // voxel -> slot, -1 = empty
  std::vector<std::int32_t> pose_voxel;      // slot -> voxel
  std::vector<Eigen::Vector3f> pose_centre;  // ... and its centre
  std::vector<PoseMoments> pose_moments;     // slot · cameras + camera
  std::vector<PosePlane> pose_planes;        // slot -> the other cameras' plane there, for pose_plane_for
  std::vector<std::int8_t> pose_plane_for;   // ... the camera it leaves out (-1: not computed)
  std::size_t pose_slots = 0;

  // min-area-rectangle scratch, sized for the tallest grid.
  std::vector<Eigen::Vector2f> rect_points, rect_hull;
};

}  // namespace palvol
