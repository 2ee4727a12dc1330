// The deck estimate (ours): the height of the pallet's deck, the threshold of the pallet
// removal's height filter (§3.2), measured on every pass. The paper uses a fixed mean pallet
// height for its plain camera because the truck lifts the pallet by a varying amount; the
// pallet's bottom edge, seen by the side cameras, measures that lift.
#include "steps.hpp"

#include <algorithm>
#include <array>
#include <cmath>

namespace palvol {

namespace {

constexpr std::size_t kMinColumns = 40;

// The mode of the side cameras' column edges (deprojection tracked them), in 5 mm bins: columns
// through the pallet agree; wheels, legs and noise scatter. False with too few columns.
bool edge_mode(const PipelineConfig& cfg, const ArchGeometry& g, Pipeline::Workspace& ws, float& centre) {
  std::size_t n = 0;
  for (int i = 0; i < g.camera_count; ++i) {
    const CameraWork& cw = ws.cams[static_cast<std::size_t>(i)];
    if (cw.looks_down) continue;
    for (std::size_t u = 0; u < cw.bottom_edge.size(); ++u)
      if (cw.bottom_edge[u] == cw.bottom_edge[u]) {
        ws.deck_samples[n++] = cw.bottom_edge[u];
      }
  }
  if (n < kMinColumns) return false;
  constexpr int kBins = 96;
  constexpr float kBin = 0.005f;
  std::array<int, kBins> hist{};
  const float lo = cfg.ground_tolerance_m;
  for (std::size_t i = 0; i < n; ++i) {
    const int b = static_cast<int>((ws.deck_samples[i] - lo) / kBin);
    if (b >= 0 && b < kBins) ++hist[static_cast<std::size_t>(b)];
  }
  int best = 0, best_count = 0;
  for (int b = 0; b < kBins; ++b) {
    const int c = hist[static_cast<std::size_t>(b)] + (b > 0 ? hist[static_cast<std::size_t>(b - 1)] : 0) +
                  (b + 1 < kBins ? hist[static_cast<std::size_t>(b + 1)] : 0);
    if (c > best_count) best_count = c, best = b;
  }
  if (best_count < static_cast<int>(kMinColumns)) return false;
  centre = lo + (static_cast<float>(best) + 0.5f) * kBin;
  return true;
}

// Per side camera, the longest stretch of neighbouring columns on the mode is the pallet's side
// face (the truck's chassis, at a similar height, is a separate stretch beyond a gap); those
// columns give the deck height and the pallet's extent.
bool estimate_deck(const PipelineConfig& cfg, const ArchGeometry& g, Pipeline::Workspace& ws, float& deck) {
  ws.pallet_found = false;
  float centre = 0;
  if (!edge_mode(cfg, g, ws, centre)) return false;
  std::size_t m = 0;
  Eigen::Vector2f lo_xy(1e9f, 1e9f), hi_xy(-1e9f, -1e9f);
  constexpr int kMaxGap = 6;  // columns
  for (int i = 0; i < g.camera_count; ++i) {
    const CameraWork& cw = ws.cams[static_cast<std::size_t>(i)];
    if (cw.looks_down) continue;
    auto on_mode = [&](std::size_t u) { return std::abs(cw.bottom_edge[u] - centre) <= 0.0125f; };
    std::size_t best_begin = 0, best_end = 0, best_len = 0;
    std::size_t begin = 0, len = 0, last = 0;
    for (std::size_t u = 0; u < cw.bottom_edge.size(); ++u) {
      if (!on_mode(u)) continue;
      if (len == 0 || u - last > kMaxGap) begin = u, len = 0;
      ++len;
      last = u;
      if (len > best_len) best_len = len, best_begin = begin, best_end = u;
    }
    if (best_len < 10) continue;
    for (std::size_t u = best_begin; u <= best_end; ++u) {
      if (!on_mode(u)) continue;
      const Eigen::Vector2f q(cw.bottom_x[u], cw.bottom_y[u]);
      lo_xy = lo_xy.cwiseMin(q);
      hi_xy = hi_xy.cwiseMax(q);
      // The lowest pixel with depth sits above the edge by the rows lost at the silhouette plus
      // half a row (the edge falls anywhere within its pixel).
      ws.deck_samples[m++] = cw.bottom_edge[u] - (cfg.edge_lost_pixels + 0.5f) * cw.bottom_dz[u];
    }
  }
  if (m < kMinColumns) return false;
  ws.pallet_min = lo_xy;
  ws.pallet_max = hi_xy;
  auto mid = ws.deck_samples.begin() + static_cast<std::ptrdiff_t>(m / 2);
  std::nth_element(ws.deck_samples.begin(), mid, ws.deck_samples.begin() + static_cast<std::ptrdiff_t>(m));
  float bottom = *mid;
  // A pallet resting on the floor shows no gap: its lowest points are cut at the ground
  // tolerance, and the corrected edge falls below it.
  if (bottom < cfg.ground_tolerance_m) bottom = 0.0f;
  deck = bottom + cfg.pallet_height_m;
  // A deck out of the plausible range is not the pallet: neither it nor its extent is used.
  ws.pallet_found = deck >= cfg.deck_min_m && deck <= cfg.deck_max_m;
  return ws.pallet_found;
}

}  // namespace

float deck_height(const PipelineConfig& cfg, const ArchGeometry& g, Pipeline::Workspace& ws, Measurement& out) {
  float deck = cfg.deck_fallback_m;
  out.deck_estimated = cfg.estimate_deck && estimate_deck(cfg, g, ws, deck);
  if (!out.deck_estimated) {
    deck = cfg.deck_fallback_m;
    out.reasons |= kDeckNotFound;
  }
  out.deck_height_m = deck;
  return deck;
}

}  // namespace palvol
