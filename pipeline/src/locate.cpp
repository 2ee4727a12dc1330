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
constexpr float kCoarseWindow = 0.25f;                    // centres searched about the occupancy's median
constexpr float kFineWindow = 0.05f, kFineYaw = 2.5f, kFineYawStep = 1.25f;
// The score of an outline, in cells: what it covers, less half of what it leaves empty (an
// outline too large for the load covers as much and explains less), less what stands in a ring
// around it (an outline too small leaves the goods' edge there). The ring starts kRingGap out,
// past the depth noise of the faces on the outline, and is as wide as the overhang allowance.
constexpr float kEmptyWeight = 1.0f, kRingWeight = 2.0f, kRingGap = 0.03f;
// The pallet's bottom edges, where side cameras see them, lie on its outline: each on the rim
// (from 4 cm inside to kRingGap outside) adds what a 2 cm cell does, each further inside takes
// it away (an outline too large has the pallet's sides inside it).
constexpr float kEdgeWeight = 1.0f, kEdgeRim = 0.04f;
// The search's table packs both counts in 16 bits each: at most this many edge points, and a
// stage's grid below 256 cells a side (its types are at most 2.5 m long, stage_side()).
constexpr std::size_t kMaxEdges = 30000;
// Found: the outline covers at least a tenth of its cells and 0.04 m².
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
      if (2 * c >= busiest)
        ws.occ_points[n++] =
            og.origin + Eigen::Vector2f((static_cast<float>(x) + 0.5f) * og.cell, (static_cast<float>(y) + 0.5f) * og.cell);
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
  std::int32_t covered = 0, area = 0;  // cells
};

// One stage of the search: the occupied cells turned by -yaw about `pivot` into a grid of `cell`
// (its summed-area table), for each yaw from yaw0 to yaw1; every type, lengthwise and turned a
// quarter, centred on each grid corner within `window` of the pivot, scored in O(1).
void fit_stage(const PipelineConfig& cfg, Pipeline::Workspace& ws, std::size_t points, std::size_t edges, float cell,
               Eigen::Vector2f pivot, float window, float yaw0, float yaw1, float yaw_step, Outline& best) {
  const int n = stage_side(cfg, window, cell);
  const int row = n + 1;
  // One table for both: the occupied cells in the low 16 bits, the edge points above them (the
  // sums stay below 2^15 each; a rect's sum of the packed values is the packed rect sums).
  std::int32_t* t = ws.fit_table.data();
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
    for (std::size_t k = 0; k < edges; ++k)
      if (const std::ptrdiff_t at = cell_of(ws.edge_points[k] - pivot); at >= 0) t[at] += 1 << 16;
    for (int r = 1; r <= n; ++r)
      for (int q = 1; q <= n; ++q) {
        const std::size_t at = static_cast<std::size_t>(r) * row + q;
        t[at] += t[at - 1] + t[at - row] - t[at - row - 1];
      }
    // Cells [u0, u1) x [v0, v1): packed, occupied cells, edge points.
    auto packed = [&](int u0, int u1, int v0, int v1) {
      return t[static_cast<std::size_t>(v1) * row + u1] - t[static_cast<std::size_t>(v0) * row + u1] -
             t[static_cast<std::size_t>(v1) * row + u0] + t[static_cast<std::size_t>(v0) * row + u0];
    };
    auto sum = [&](int u0, int u1, int v0, int v1) { return packed(u0, u1, v0, v1) & 0xFFFF; };
    auto edge_sum = [&](int u0, int u1, int v0, int v1) { return packed(u0, u1, v0, v1) >> 16; };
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
            float score = (1 + kEmptyWeight) * static_cast<float>(in) - kEmptyWeight * static_cast<float>(area) -
                          kRingWeight * static_cast<float>(outer - near);
            if (edges > 0) {
              const int iu = std::max(0, hl - rim), iv = std::max(0, hw - rim);
              const std::int32_t inner = edge_sum(ku - iu, ku + iu, kv - iv, kv + iv);
              const std::int32_t on_rim = edge_sum(ku - hl - gap, ku + hl + gap, kv - hw - gap, kv + hw + gap) - inner;
              score += edge_weight * static_cast<float>(on_rim - inner);
            }
            if (score <= best.score) continue;
            best.score = score;
            best.yaw = yaw + (turned ? kPi / 2 : 0.0f);
            const float u = static_cast<float>(ku) * cell - half, v = static_cast<float>(kv) * cell - half;
            best.centre = pivot + Eigen::Vector2f(c * u - s * v, s * u + c * v);
            best.type = ti;
            best.covered = in;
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
  // The side cameras' bottom edges on their largest mode: the pallet's bottom board.
  std::size_t edges = 0;
  float mode = 0;
  if (const std::size_t n = collect_edges(g, ws, false); edge_mode(cfg, ws, n, false, mode))
    for (std::size_t i = 0; i < n && edges < kMaxEdges; ++i) {
      if (std::abs(ws.deck_samples[i] - mode) > 0.0125f) continue;
      const CameraWork& cw = ws.cams[ws.deck_cam[i]];
      const auto u = static_cast<std::size_t>(ws.deck_u[i]);
      ws.edge_points[edges++] = Eigen::Vector2f(cw.bottom_x[u], cw.bottom_y[u]);
    }
  // The coarse stage about the middle of what stands there (the median of the occupied cells:
  // a truck or a person beside the pallet moves it less than the mean).
  for (std::size_t k = 0; k < points; ++k) ws.occ_x[k] = ws.occ_points[k].x(), ws.occ_y[k] = ws.occ_points[k].y();
  const Eigen::Vector2f middle(median_inplace(std::span<float>(ws.occ_x.data(), points)),
                               median_inplace(std::span<float>(ws.occ_y.data(), points)));
  Outline coarse;
  fit_stage(cfg, ws, points, edges, kCoarseCell, middle, kCoarseWindow, -kMaxYaw, kMaxYaw, kCoarseYawStep, coarse);
  if (coarse.type < 0) return;
  // The fine stage about the coarse outline, in its own frame (yaw 0 = the coarse yaw, less the
  // quarter turn the coarse outline may carry: the fine stage tries both again).
  const float base = std::remainder(coarse.yaw, kPi / 2) * 180.0f / kPi;
  Outline fine;
  fit_stage(cfg, ws, points, edges, kFineCell, coarse.centre, kFineWindow, base - kFineYaw, base + kFineYaw, kFineYawStep, fine);
  if (fine.type < 0 || fine.area == 0) return;
  const float covered_m2 = static_cast<float>(fine.covered) * kFineCell * kFineCell;
  if (static_cast<float>(fine.covered) < kMinCover * static_cast<float>(fine.area) || covered_m2 < kMinArea) return;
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
