// The deck estimate (ours): the height of the pallet's deck, the threshold of the pallet removal's
// height filter (§3.2) and the base of every volume, measured on every pass from whatever sees
// it. The paper uses a fixed mean pallet height because the truck lifts the pallet by a varying
// amount; a side or end camera sees the pallet's bottom edge, which measures that lift, and the
// face above it, whose blocks and openings tell a pallet from a slip sheet; a camera looking
// down sees the deck itself where the goods leave a rim of it free.
#include "steps.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <limits>
#include <span>

namespace palvol {

// The bottom edges of the side cameras' columns (deprojection tracked them), with their camera
// and column: on the pallet's outline only those within 3 cm outside it and 6 cm inside, where
// its bottom board is (wheels, legs and the truck's chassis stand elsewhere); inside it, those
// from 3 cm outside in.
std::size_t collect_edges(const ArchGeometry& g, Pipeline::Workspace& ws, EdgesWhere where) {
  const PalletPose& p = ws.pallet;
  std::size_t n = 0;
  for (int i = 0; i < g.camera_count; ++i) {
    const CameraWork& cw = ws.cams[static_cast<std::size_t>(i)];
    if (cw.looks_down) continue;
    for (std::size_t u = 0; u < cw.bottom_edge.size(); ++u) {
      // A run that reaches the image's last rows goes on out of view: its end is no edge.
      if (!(cw.bottom_edge[u] == cw.bottom_edge[u]) || cw.bottom_v[u] >= cw.height - 3) continue;
      if (where != EdgesWhere::Anywhere) {
        const float inside = p.inset(cw.bottom_x[u], cw.bottom_y[u]);
        if (inside < -0.03f || (where == EdgesWhere::OnOutline && inside > 0.06f)) continue;
      }
      ws.deck_samples[n] = cw.bottom_edge[u];
      ws.deck_cam[n] = static_cast<std::uint8_t>(i);
      ws.deck_u[n++] = static_cast<std::int32_t>(u);
    }
  }
  return n;
}

// A mode of the first n edges in 5 mm bins (columns through the pallet agree; noise scatters):
// the largest, or (`lowest`) the lowest with a quarter of its columns. On the pallet's outline
// its bottom board is the lowest thing; above it the goods' bottom edges can form a larger mode
// where the pallet's own face returns little depth (black plastic). Everywhere, what stands on
// the floor beside it (wheels, feet, cartons) is lower still, and the pallet the largest. False
// with too few columns.
bool edge_mode(const PipelineConfig& cfg, const Pipeline::Workspace& ws, std::size_t n, bool lowest, float& centre) {
  constexpr std::size_t kMinColumns = 40;
  if (n < kMinColumns) return false;
  constexpr int kBins = 96;
  constexpr float kBin = 0.005f;
  std::array<int, kBins> hist{};
  const float lo = cfg.ground_tolerance_m;
  for (std::size_t i = 0; i < n; ++i) {
    const int b = static_cast<int>((ws.deck_samples[i] - lo) / kBin);
    if (b >= 0 && b < kBins) ++hist[static_cast<std::size_t>(b)];
  }
  auto three = [&](int b) {
    return hist[static_cast<std::size_t>(b)] + (b > 0 ? hist[static_cast<std::size_t>(b - 1)] : 0) +
           (b + 1 < kBins ? hist[static_cast<std::size_t>(b + 1)] : 0);
  };
  int largest = 0;
  for (int b = 0; b < kBins; ++b) largest = std::max(largest, three(b));
  if (largest < static_cast<int>(kMinColumns)) return false;
  const int enough = lowest ? std::max(static_cast<int>(kMinColumns), largest / 4) : largest;
  int best = 0;
  while (best + 1 < kBins && (three(best) < enough || three(best + 1) > three(best))) ++best;
  centre = lo + (static_cast<float>(best) + 0.5f) * kBin;
  return true;
}

namespace {

// The pallet's lift: the lowest mode of the edges `where` (collect_edges()), then the median of
// the edges on the mode, each corrected for the rows a structured-light camera loses at a
// silhouette plus half a row. False with too few columns.
bool side_lift(const PipelineConfig& cfg, const ArchGeometry& g, Pipeline::Workspace& ws, EdgesWhere where, float& lift) {
  const std::size_t n = collect_edges(g, ws, where);
  float centre = 0;
  if (!edge_mode(cfg, ws, n, true, centre)) return false;
  std::size_t m = 0;
  for (std::size_t i = 0; i < n; ++i) {
    if (std::abs(ws.deck_samples[i] - centre) > 0.0125f) continue;
    const CameraWork& cw = ws.cams[ws.deck_cam[i]];
    ws.deck_samples[m++] =
        ws.deck_samples[i] - (cfg.edge_lost_pixels + 0.5f) * cw.bottom_dz[static_cast<std::size_t>(ws.deck_u[i])];
  }
  auto mid = ws.deck_samples.begin() + static_cast<std::ptrdiff_t>(m / 2);
  std::nth_element(ws.deck_samples.begin(), mid, ws.deck_samples.begin() + static_cast<std::ptrdiff_t>(m));
  // A pallet resting on the floor shows no gap: its lowest points are cut at the ground
  // tolerance, and the corrected edge falls below it.
  const float found = *mid < cfg.ground_tolerance_m ? 0.0f : *mid;
  if (found > cfg.deck_max_m) return false;
  lift = found;
  return true;
}

// The deck seen from above: the lowest horizontal surface a camera looking down sees inside the
// outline within 20 cm of its edge, in 5 mm bins, that runs along three of the outline's sides,
// or two opposite ones when it is the lowest of all (a low box at a corner meets two that meet);
// at most 6 cm above that lowest (below), and 5 cm or more below the highest point seen inside
// (a single layer of boxes is not its own deck). The mean of its points is the deck.
bool top_rim(const PipelineConfig& cfg, const ArchGeometry& g, const Pipeline::Workspace& ws, float& rim) {
  const PalletPose& p = ws.pallet;
  const Cloud& cl = ws.cloud;
  constexpr int kBins = 96;
  constexpr float kBin = 0.005f;
  std::array<int, kBins> hist{};
  std::array<std::array<int, 4>, kBins> side{};  // per bin, its points within 5 cm of each side
  const float lo = cfg.ground_tolerance_m;
  float highest = -1.0f;
  for (int ci = 0; ci < g.camera_count; ++ci) {
    const CameraWork& cw = ws.cams[static_cast<std::size_t>(ci)];
    if (!cw.looks_down) continue;
    for (std::size_t i = cw.begin; i < cw.end; ++i) {
      if (cl.flags[i] & kMixed) continue;
      const Eigen::Vector2f q = p.local(cl.x[i], cl.y[i]);
      const float dx = p.half_l - std::abs(q.x()), dy = p.half_w - std::abs(q.y());
      if (std::min(dx, dy) < 0.005f) continue;
      highest = std::max(highest, cl.z[i]);
      const int b = static_cast<int>((cl.z[i] - lo) / kBin);
      if (b < 0 || b >= kBins || std::min(dx, dy) > 0.2f) continue;
      ++hist[static_cast<std::size_t>(b)];
      auto& sb = side[static_cast<std::size_t>(b)];
      if (dx < 0.05f) ++sb[q.x() < 0 ? 0 : 1];
      if (dy < 0.05f) ++sb[q.y() < 0 ? 2 : 3];
    }
  }
  auto three = [&](int b) {
    return hist[static_cast<std::size_t>(b)] + (b > 0 ? hist[static_cast<std::size_t>(b - 1)] : 0) +
           (b + 1 < kBins ? hist[static_cast<std::size_t>(b + 1)] : 0);
  };
  // Peaks from the lowest up: the first that runs along the outline is the deck. Just below the
  // deck a peak can run along none or one side (a wooden pallet's stringers through the gaps of
  // its top boards, 22 mm down; its faces seen edge-on); above such a peak, and within
  // kAboveLowest of it, the deck must run along three sides (a row of boxes along two opposite
  // sides is a common first layer, and further up a layer of goods is more likely than a deck).
  constexpr float kAboveLowest = 0.06f;
  float zc = 0, lowest = 0;
  bool found = false;
  for (int b = 0, peaks = 0; b < kBins && !found; ++b) {
    if (three(b) < 30 || (b + 1 < kBins && three(b + 1) > three(b)) || (b > 0 && three(b - 1) >= three(b))) continue;
    std::array<bool, 4> seen{};
    for (int k = 0; k < 4; ++k) {
      int n = 0;
      for (int j = std::max(0, b - 1); j <= std::min(kBins - 1, b + 1); ++j)
        n += side[static_cast<std::size_t>(j)][static_cast<std::size_t>(k)];
      seen[static_cast<std::size_t>(k)] = n >= 5;
    }
    const int sides = seen[0] + seen[1] + seen[2] + seen[3];
    zc = lo + (static_cast<float>(b) + 0.5f) * kBin;
    if (peaks == 0) lowest = zc;
    if (zc > highest - 0.05f || zc > lowest + kAboveLowest) return false;
    found = sides >= 3 || (peaks == 0 && ((seen[0] && seen[1]) || (seen[2] && seen[3])));
    ++peaks;
  }
  if (!found) return false;
  double sum = 0;
  int k = 0;
  for (int ci = 0; ci < g.camera_count; ++ci) {
    const CameraWork& cw = ws.cams[static_cast<std::size_t>(ci)];
    if (!cw.looks_down) continue;
    for (std::size_t i = cw.begin; i < cw.end; ++i) {
      if (std::abs(cl.z[i] - zc) > 1.5f * kBin || (cl.flags[i] & kMixed)) continue;
      const float d = p.inset(cl.x[i], cl.y[i]);
      if (d < 0.005f || d > 0.2f) continue;
      sum += cl.z[i];
      ++k;
    }
  }
  rim = static_cast<float>(sum / std::max(k, 1));
  return true;
}

// The first type with the outline of type `t` that is (`sheet`) or is not a slip sheet, else the
// first of that kind with any outline (a sheet's outline matters less than its being one); `t`
// itself when the site has none of that kind.
int same_outline(const PipelineConfig& cfg, int t, bool sheet) {
  const PalletType& a = cfg.pallet_types[static_cast<std::size_t>(t)];
  int any = -1;
  for (int i = 0; i < cfg.pallet_type_count; ++i) {
    const PalletType& b = cfg.pallet_types[static_cast<std::size_t>(i)];
    if ((b.height_m < kSlipSheetMaxHeight) != sheet) continue;
    if (std::abs(a.length_m - b.length_m) < 0.01f && std::abs(a.width_m - b.width_m) < 0.01f) return i;
    if (any < 0) any = i;
  }
  return any >= 0 ? any : t;
}

}  // namespace

float deck_height(const PipelineConfig& cfg, const ArchGeometry& g, Pipeline::Workspace& ws, Measurement& out) {
  int type = ws.pallet.found ? ws.pallet.type : 0;
  float lift = 0, rim = 0;
  out.deck_source = DeckSource::Assumed;
  bool side = cfg.estimate_deck && side_lift(cfg, g, ws, ws.pallet.found ? EdgesWhere::OnOutline : EdgesWhere::Anywhere, lift);
  bool inner_flat = false;  // underside() already said flat there
  if (!side && cfg.estimate_deck && ws.pallet.found) {
    // Edges further in: a lifted pallet's inner bottom boards where its outer ones are hidden
    // (a black pallet's face returns little depth), or goods on a slip sheet, which stand where
    // the outline says little (the sheet itself is floor). On the floor, only with the goods'
    // face down to the edges: a truck's wheels and rollers stand on the floor under a lifted
    // pallet, with no such face above them.
    float inner = 0;
    if (side_lift(cfg, g, ws, EdgesWhere::InsideOutline, inner)) {
      inner_flat = inner < 0.01f && underside(g, ws, inner) == Underside::Flat;
      side = inner >= 0.01f || inner_flat;
    }
    if (side) lift = inner;
  }
  if (side) {
    // A side or end camera: the lift, and whether a pallet or a sheet stands there. Something
    // lifted off the floor is a pallet; on the floor its face tells.
    // The edge is a goods' face's bottom where that face runs down to it without blocks: on the
    // floor, goods on a slip sheet; higher than a pallet's height, goods on a pallet whose face
    // returns no depth (black plastic), so the edge is its deck.
    out.deck_source = DeckSource::SideFaces;
    type = same_outline(cfg, type, false);
    const float height = cfg.pallet_types[static_cast<std::size_t>(type)].height_m;
    const bool on_floor = lift < 0.01f, above_a_pallet = lift >= height - 0.02f;
    if (ws.pallet.found && (on_floor || above_a_pallet)) {
      const Underside u = inner_flat ? Underside::Flat : underside(g, ws, lift);
      if (u == Underside::Flat) {
        if (on_floor) type = same_outline(cfg, type, true);
        if (above_a_pallet) lift -= height;
      } else if (u == Underside::Unknown && on_floor) {
        // On the floor with neither blocks nor one face seen: a pallet is assumed, and said so.
        out.reasons |= kDeckAssumed;
      }
    }
  } else if (cfg.estimate_deck && ws.pallet.found && top_rim(cfg, g, ws, rim) && rim <= cfg.deck_max_m) {
    // Only a camera looking down: the deck itself around the goods, on a pallet of that outline.
    out.deck_source = DeckSource::TopRim;
    type = same_outline(cfg, type, false);
    lift = rim - cfg.pallet_types[static_cast<std::size_t>(type)].height_m;
  }
  const float deck = lift + cfg.pallet_types[static_cast<std::size_t>(type)].height_m;
  if (!out.deck_estimated()) out.reasons |= kDeckAssumed;
  if (ws.pallet.found) {
    ws.pallet.type = type;
    out.pallet_type = type;
  }
  out.deck_height_m = deck;
  return deck;
}

}  // namespace palvol
