// The pallet located (ours; it extends §3.2, whose filters take the pallet's place as known): the
// outline of a configured pallet type that best explains what stands on the floor under the
// arch, from whatever the cameras see of the pallet and its goods. Everything later measures
// against it: the deck (deck.cpp), and which points may be goods (cluster.cpp).
#include "steps.hpp"

#include "palvol/base/numeric.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <numbers>

namespace palvol {

namespace {

constexpr float kPi = std::numbers::pi_v<float>;

constexpr float kCoarseCell = 0.05f, kFineCell = 0.025f;  // the two stages' grids
constexpr float kCoarseYawStep = 5.0f, kMaxYaw = 15.0f;   // degrees; the pallet within ±15° of the lane
constexpr float kCoarseWindow = 0.25f;                    // centres searched about the occupancy's middle
constexpr float kFineWindow = 0.05f, kFineYaw = 2.5f, kFineYawStep = 1.25f;
// The score of an outline, in cells: what it covers, less the cells inside it where the floor is
// seen (an outline too large for the load), less a share of those no camera sees (the inside of
// goods seen only from the sides is hidden, not empty: an outline too small would explain as
// much and cut them), less twice what stands in a ring around it (an outline too small leaves
// the goods' edge there). The ring starts kRingGap out, past the depth noise of the faces on the
// outline, and is as wide as the overhang allowance.
constexpr float kFloorWeight = 1.0f, kUnseenWeight = 0.3f, kRingWeight = 2.0f, kRingGap = 0.03f;
// The pallet's bottom edges, where side cameras see them, lie on its outline: each on the rim
// (from 4 cm inside to kRingGap outside) adds what a 2 cm cell does, each further inside takes
// it away (an outline too large has the pallet's sides inside it). A side of the outline along
// which a camera sees the bottom board over at least a quarter of its length should have it all
// along: each cell of its length without costs a strip kMissingDepth deep (an outline too long
// reaches over a forklift's mast or a truck's foot, which stand on the floor).
constexpr float kEdgeWeight = 1.0f, kEdgeRim = 0.04f, kSeenSide = 0.25f, kMissingDepth = 0.25f;
// The search's table packs four counts in 16 bits each (occupied cells, edge points, cells of
// floor, cells with an edge): at most this many edge points, and a stage's grid below 256 cells
// a side (its types are at most 2.5 m long, stage_side()).
constexpr std::size_t kMaxEdges = 30000;
constexpr std::uint64_t kEdgeBit = std::uint64_t{1} << 16, kFloorBit = std::uint64_t{1} << 32,
                        kEdgeCellBit = std::uint64_t{1} << 48;
// Found: what stands in the outline is at least a tenth of what is seen in it, and 0.04 m².
constexpr float kMinCover = 0.10f, kMinArea = 0.04f;

// The occupied cells of the floor occupancy (deprojection counted the points in them) listed by
// their centres; returns how many.
std::size_t list_occupied(Pipeline::Workspace& ws) {
  const Grid2& og = ws.occ_grid;
  const int nx = og.nx, ny = og.ny;
  const std::uint8_t* occ = ws.occ.data();
  // A cell counts with two points or more and at least half as many as its busiest 4-neighbour:
  // the noise fringe beside a face seen along its depth holds a few per cent of the face's points.
  std::size_t n = 0;
  for (int y = 0; y < ny; ++y)
    for (int x = 0; x < nx; ++x) {
      const std::size_t i = static_cast<std::size_t>(y) * nx + x;
      const int c = occ[i];
      if (c < 2) continue;
      const int busiest =
          std::max({x > 0 ? occ[i - 1] : 0, x + 1 < nx ? occ[i + 1] : 0, y > 0 ? occ[i - nx] : 0, y + 1 < ny ? occ[i + nx] : 0});
      if (2 * c >= busiest) ws.occ_points[n++] = og.centre(x, y);
    }
  return n;
}

// The cells where the floor was seen and nothing stands, listed by their centres; returns how many.
std::size_t list_floor(Pipeline::Workspace& ws) {
  const Grid2& og = ws.occ_grid;
  std::size_t n = 0;
  for (int y = 0; y < og.ny; ++y)
    for (int x = 0; x < og.nx; ++x) {
      const std::size_t i = static_cast<std::size_t>(y) * og.nx + x;
      if (ws.floor_seen[i] >= 2 && ws.occ[i] == 0) ws.floor_points[n++] = og.centre(x, y);
    }
  return n;
}

// The cells per side a stage's turned grid needs: its window, the largest type's half diagonal
// and the ring around it, and two cells of margin each way.
int stage_side(const PipelineConfig& cfg, float window, float cell) {
  float diag = 0;
  for (int i = 0; i < cfg.pallet_type_count; ++i) {
    const PalletType& t = cfg.pallet_types[static_cast<std::size_t>(i)];
    diag = std::max(diag, 0.5f * std::hypot(t.length_m, t.width_m));
  }
  return 2 * static_cast<int>(std::ceil((window + diag + kRingGap + cfg.overhang_allowance_m) / cell)) + 4;
}

struct Outline {
  float score = -std::numeric_limits<float>::infinity();
  float yaw = 0;  // of the type's length, radians
  Eigen::Vector2f centre = Eigen::Vector2f::Zero();
  int type = -1;
  std::int32_t covered = 0, floor = 0, area = 0;  // cells
};

// One stage of the search: the occupied cells, the cells of floor and the edge points turned by
// -yaw about `pivot` into a grid of `cell` (its summed-area table), for each yaw from yaw0 to
// yaw1; every type, lengthwise and turned a quarter, centred on each grid corner within `window`
// of the pivot, scored in O(1).
void fit_stage(const PipelineConfig& cfg, Pipeline::Workspace& ws, std::size_t points, std::size_t floors, std::size_t edges,
               float cell, Eigen::Vector2f pivot, float window, float yaw0, float yaw1, float yaw_step, Outline& best) {
  const int n = stage_side(cfg, window, cell);
  const int row = n + 1;
  // One table for all four counts, 16 bits each (a rect's sum of the packed values is the packed
  // rect sums, each below 2^16). A grid cell holding both an occupied and a floor cell counts
  // as occupied.
  std::uint64_t* t = ws.fit_table.data();
  const float edge_weight = kEdgeWeight * (kOccupancyCell / cell) * (kOccupancyCell / cell);
  const int rim = std::max(1, static_cast<int>(std::lround(kEdgeRim / cell)));
  const float half = 0.5f * static_cast<float>(n) * cell;  // the grid spans [-half, half) about the pivot
  const int centre_k = n / 2;
  const int wk = static_cast<int>(window / cell);
  const int gap = static_cast<int>(std::lround(kRingGap / cell));
  const int ring = gap + std::max(1, static_cast<int>(std::lround(cfg.overhang_allowance_m / cell)));
  for (float yaw_deg = yaw0; yaw_deg <= yaw1 + 1e-3f; yaw_deg += yaw_step) {
    const float yaw = yaw_deg * kPi / 180.0f, c = std::cos(yaw), s = std::sin(yaw);
    std::fill(t, t + static_cast<std::size_t>(row) * row, 0);
    const float inv = 1.0f / cell;
    // The grid's cell of a point, or -1 off it (its coordinates from `half`, truncated: the
    // negative ones are off the grid anyway).
    auto cell_of = [&](Eigen::Vector2f d) {
      const float u = (c * d.x() + s * d.y() + half) * inv, v = (-s * d.x() + c * d.y() + half) * inv;
      if (!(u >= 0 && v >= 0 && u < static_cast<float>(n) && v < static_cast<float>(n))) return std::ptrdiff_t{-1};
      return static_cast<std::ptrdiff_t>((static_cast<int>(v) + 1) * row + static_cast<int>(u) + 1);
    };
    for (std::size_t k = 0; k < points; ++k)
      if (const std::ptrdiff_t at = cell_of(ws.occ_points[k] - pivot); at >= 0) t[at] = 1;
    for (std::size_t k = 0; k < floors; ++k)
      if (const std::ptrdiff_t at = cell_of(ws.floor_points[k] - pivot); at >= 0 && t[at] == 0) t[at] = kFloorBit;
    for (std::size_t k = 0; k < edges; ++k)
      if (const std::ptrdiff_t at = cell_of(ws.edge_points[k] - pivot); at >= 0)
        t[at] += kEdgeBit + ((t[at] >> 48) == 0 ? kEdgeCellBit : 0);
    for (int r = 1; r <= n; ++r)
      for (int q = 1; q <= n; ++q) {
        const std::size_t at = static_cast<std::size_t>(r) * row + q;
        t[at] += t[at - 1] + t[at - row] - t[at - row - 1];
      }
    // Cells [u0, u1) x [v0, v1): the count packed at bit `shift` (0 occupied cells, 16 edge
    // points, 32 cells of floor, 48 cells with an edge).
    auto count = [&](int shift, int u0, int u1, int v0, int v1) {
      const std::uint64_t p = t[static_cast<std::size_t>(v1) * row + u1] - t[static_cast<std::size_t>(v0) * row + u1] -
                              t[static_cast<std::size_t>(v1) * row + u0] + t[static_cast<std::size_t>(v0) * row + u0];
      return static_cast<std::int32_t>((p >> shift) & 0xFFFF);
    };
    auto sum = [&](int u0, int u1, int v0, int v1) { return count(0, u0, u1, v0, v1); };
    auto edge_sum = [&](int u0, int u1, int v0, int v1) { return count(16, u0, u1, v0, v1); };
    // The cells of a side `along` long without the bottom board, of which `with` have it: none
    // unless a camera sees it there over a kSeenSide share of the side. (`with` counts the cells
    // of the rim strip, two or three deep, that hold an edge: a board seen over part of a side
    // whose edges fall in two of its rows counts up to twice, and a corner's cells for both
    // sides; so a side is taken as less missing than it is, never more.)
    auto missing = [&](int along, std::int32_t with) {
      return static_cast<float>(with) >= kSeenSide * static_cast<float>(along) ? static_cast<float>(std::max(0, along - with))
                                                                               : 0.0f;
    };
    for (int ti = 0; ti < cfg.pallet_type_count; ++ti) {
      const PalletType& pt = cfg.pallet_types[static_cast<std::size_t>(ti)];
      for (int turned = 0; turned < 2; ++turned) {
        const float l = turned ? pt.width_m : pt.length_m, w = turned ? pt.length_m : pt.width_m;
        const int hl = static_cast<int>(std::lround(0.5f * l / cell)), hw = static_cast<int>(std::lround(0.5f * w / cell));
        const int reach_u = hl + ring, reach_v = hw + ring;
        const std::int32_t area = 4 * hl * hw;
        for (int kv = std::max(centre_k - wk, reach_v); kv <= std::min(centre_k + wk, n - reach_v); ++kv)
          for (int ku = std::max(centre_k - wk, reach_u); ku <= std::min(centre_k + wk, n - reach_u); ++ku) {
            const std::int32_t in = sum(ku - hl, ku + hl, kv - hw, kv + hw);
            const std::int32_t near = sum(ku - hl - gap, ku + hl + gap, kv - hw - gap, kv + hw + gap);
            const std::int32_t outer = sum(ku - reach_u, ku + reach_u, kv - reach_v, kv + reach_v);
            const std::int32_t fl = count(32, ku - hl, ku + hl, kv - hw, kv + hw);
            float score = static_cast<float>(in) - kFloorWeight * static_cast<float>(fl) -
                          kUnseenWeight * static_cast<float>(area - in - fl) - kRingWeight * static_cast<float>(outer - near);
            if (edges > 0) {
              const int iu = std::max(0, hl - rim), iv = std::max(0, hw - rim);
              const std::int32_t inner = edge_sum(ku - iu, ku + iu, kv - iv, kv + iv);
              const std::int32_t on_rim = edge_sum(ku - hl - gap, ku + hl + gap, kv - hw - gap, kv + hw + gap) - inner;
              score += edge_weight * static_cast<float>(on_rim - inner);
              // Each side's rim strip, from `rim` inside to `gap` outside.
              const float m = missing(2 * hl, count(48, ku - hl, ku + hl, kv + hw - rim, kv + hw + gap)) +
                              missing(2 * hl, count(48, ku - hl, ku + hl, kv - hw - gap, kv - hw + rim)) +
                              missing(2 * hw, count(48, ku + hl - rim, ku + hl + gap, kv - hw, kv + hw)) +
                              missing(2 * hw, count(48, ku - hl - gap, ku - hl + rim, kv - hw, kv + hw));
              score -= m * kMissingDepth / cell;
            }
            if (score <= best.score) continue;
            best.score = score;
            best.yaw = yaw + (turned ? kPi / 2 : 0.0f);
            const float u = static_cast<float>(ku) * cell - half, v = static_cast<float>(kv) * cell - half;
            best.centre = pivot + Eigen::Vector2f(c * u - s * v, s * u + c * v);
            best.type = ti;
            best.covered = in;
            best.floor = fl;
            best.area = area;
          }
      }
    }
  }
}

}  // namespace

int outline_fit_side(const PipelineConfig& cfg) {
  return std::max(stage_side(cfg, kCoarseWindow, kCoarseCell), stage_side(cfg, kFineWindow, kFineCell));
}

void locate_pallet(const PipelineConfig& cfg, const ArchGeometry& g, Pipeline::Workspace& ws, Measurement& out) {
  ws.pallet = PalletPose{};
  if (cfg.pallet_type_count <= 0) return;
  const std::size_t points = list_occupied(ws);
  if (points == 0) return;
  const std::size_t floors = list_floor(ws);
  // The side cameras' bottom edges on their largest mode: the pallet's bottom board.
  std::size_t edges = 0;
  float mode = 0;
  if (const std::size_t n = collect_edges(g, ws, EdgesWhere::Anywhere); edge_mode(cfg, ws, n, false, mode))
    for (std::size_t i = 0; i < n && edges < kMaxEdges; ++i) {
      if (std::abs(ws.deck_samples[i] - mode) > 0.0125f) continue;
      const CameraWork& cw = ws.cams[ws.deck_cam[i]];
      const auto u = static_cast<std::size_t>(ws.deck_u[i]);
      ws.edge_points[edges++] = Eigen::Vector2f(cw.bottom_x[u], cw.bottom_y[u]);
    }
  // The coarse stage about the middle of what stands there: halfway between the occupied cells'
  // quartiles on each axis. A truck or a person beside the pallet moves it less than the mean; and
  // where the side cameras see only the goods' two long faces, it lies between them, where a
  // median would fall on one.
  for (std::size_t k = 0; k < points; ++k) ws.occ_x[k] = ws.occ_points[k].x(), ws.occ_y[k] = ws.occ_points[k].y();
  auto middle_of = [points](std::vector<float>& v) {
    const std::span<float> s(v.data(), points);
    const float lo = quantile_inplace(s, 0.25), hi = quantile_inplace(s, 0.75);
    return 0.5f * (lo + hi);
  };
  const Eigen::Vector2f middle(middle_of(ws.occ_x), middle_of(ws.occ_y));
  Outline coarse;
  fit_stage(cfg, ws, points, floors, edges, kCoarseCell, middle, kCoarseWindow, -kMaxYaw, kMaxYaw, kCoarseYawStep, coarse);
  if (coarse.type < 0) return;
  // The fine stage about the coarse outline, in its own frame (yaw 0 = the coarse yaw, less the
  // quarter turn the coarse outline may carry: the fine stage tries both again).
  const float base = std::remainder(coarse.yaw, kPi / 2) * 180.0f / kPi;
  Outline fine;
  fit_stage(cfg, ws, points, floors, edges, kFineCell, coarse.centre, kFineWindow, base - kFineYaw, base + kFineYaw, kFineYawStep,
            fine);
  if (fine.type < 0 || fine.area == 0) return;
  const float covered_m2 = static_cast<float>(fine.covered) * kFineCell * kFineCell;
  if (static_cast<float>(fine.covered) < kMinCover * static_cast<float>(fine.covered + fine.floor) || covered_m2 < kMinArea)
    return;
  const PalletType& pt = cfg.pallet_types[static_cast<std::size_t>(fine.type)];
  PalletPose& p = ws.pallet;
  p.centre = fine.centre;
  p.axis = Eigen::Vector2f(std::cos(fine.yaw), std::sin(fine.yaw));
  p.half_l = 0.5f * pt.length_m;
  p.half_w = 0.5f * pt.width_m;
  p.type = fine.type;
  p.found = true;
  out.pallet_type = fine.type;
  out.pallet_centre = p.centre;
  out.pallet_yaw_rad = std::remainder(fine.yaw, 2 * kPi);
}

}  // namespace palvol
