// Step 6c of the pipeline, within the fused height map (ours, docs/pipeline.md, "Shadows"): what
// the camera looking down cannot see beyond a tall surface's edge.
#include "steps.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>

namespace palvol {

namespace {

using Rect = Pipeline::Workspace::Rect;

// The cells a shadow crosses, three per step of the walk.
using Crossed = std::array<std::int32_t, 3 * 512>;

struct Walk {
  const Grid2& g;
  const Rect& box;
  Eigen::Vector2f from, dir;  // the edge cell's centre, the unit direction away from the camera

  // The cell `t` metres along the walk and `side` cells across it; false outside the box.
  bool cell(float t, int side, std::size_t& out) const {
    const Eigen::Vector2f q = from + dir * t + Eigen::Vector2f(-dir.y(), dir.x()) * (g.cell * static_cast<float>(side));
    const int ix = static_cast<int>(std::floor((q.x() - g.origin.x()) / g.cell));
    const int iy = static_cast<int>(std::floor((q.y() - g.origin.y()) / g.cell));
    if (ix < box.x0 || iy < box.y0 || ix >= box.x1 || iy >= box.y1) return false;
    out = static_cast<std::size_t>(iy) * g.nx + ix;
    return true;
  }
};

// A cell of the footprint with a height (a speck the footprint dropped is no surface).
inline bool seen(const Pipeline::Workspace& ws, std::size_t c) { return ws.hm_mask[c] && ws.hm_height[c] == ws.hm_height[c]; }

// From an edge cell at height `ha`, away from the camera: the first seen cell, if it is lower by
// more than two steps and no farther than 1.2 times where the edge's shadow on it ends plus `tol`
// (`per_m`: the shadow's length per metre of drop); the cells crossed on the way that are unseen
// and covered by no sample (and those beside them: the rays from neighbouring edge cells diverge,
// and would leave stripes between them) into `crossed`.
std::size_t walk_shadow(const PipelineConfig& cfg, const Pipeline::Workspace& ws, const Walk& w, float ha, float deck,
                        float per_m, float tol, Crossed& crossed, std::size_t& n) {
  const float reach = std::min(1.2f * (ha - deck) * per_m + tol, static_cast<float>(crossed.size() / 3) * w.g.cell);
  n = 0;
  for (float t = w.g.cell; t <= reach; t += w.g.cell) {
    std::size_t o = 0;
    if (!w.cell(t, 0, o)) return SIZE_MAX;
    if (seen(ws, o)) {
      const float h = ws.hm_height[o];
      return h < ha - 2.0f * cfg.heightmap_step_m && t <= 1.2f * (ha - h) * per_m + tol ? o : SIZE_MAX;
    }
    for (int side = -1; side <= 1; ++side) {
      std::size_t q = o;
      if ((side == 0 || w.cell(t, side, q)) && !seen(ws, q) && !ws.hm_top_cover[q] && n < crossed.size())
        crossed[n++] = static_cast<std::int32_t>(q);
    }
  }
  return SIZE_MAX;
}

}  // namespace

// What the camera looking down cannot see beyond a tall surface's edge (its shadow) is the lower
// surface that comes out of the shadow there (§5's no-inner-holes assumption, along the camera's
// rays). From each seen cell whose cell just beyond its sample's cover, away from the camera, is
// neither seen nor covered, a walk away from the camera (walk_shadow); when it meets a lower
// surface where the shadow ends, the cells it crossed take that surface's height and join the
// footprint (inside the gate). The fills wait until every walk is done, so that no walk starts
// from or ends on another's guess; where two walks fill a cell, the higher surface is kept.
// Without it a shadow open to the outside was left out, and one the footprint's hole filling
// closed took its neighbours' mean, the tall surface's height spread into it. A gap between
// stacks wider than the shadow (by more than its margin: 20 % and a sample spacing, at least
// 2 cm) shows the deck beyond it, so the walk meets nothing there; past the goods' outermost face
// it meets nothing either. Returns how many cells it filled.
std::size_t fill_shadows(const PipelineConfig& cfg, const ArchGeometry& geo, Pipeline::Workspace& ws, const Rect& box, float deck,
                         float spacing) {
  const Grid2& g = ws.hmap;
  const CameraWork* top = looking_down_camera(geo, ws);
  if (!top) return 0;
  const Eigen::Vector2f camera(top->t.x(), top->t.y());
  const float cz = top->t.z(), tol = std::max(0.02f, spacing);
  // A sample's cover reaches half a spacing (at most the deck's) from it.
  const float beyond_cover = (std::ceil(0.5f * spacing / g.cell) + 1.0f) * g.cell;
  const int reach = static_cast<int>(std::lround(beyond_cover / g.cell));
  auto inside = [&](int cx, int cy) {
    if (cx < box.x0 || cy < box.y0 || cx >= box.x1 || cy >= box.y1) return false;
    const std::size_t c = static_cast<std::size_t>(cy) * g.nx + cx;
    return seen(ws, c) || ws.hm_top_cover[c] != 0;
  };
  // The fills as (cell, surface) pairs in the queue, free until fill_unobserved().
  std::int32_t* fills = ws.hm_queue.data();
  const std::size_t capacity = ws.hm_queue.size() / 2;
  std::size_t pending = 0;
  Crossed crossed{};
  for (int y = box.y0; y < box.y1; ++y)
    for (int x = box.x0; x < box.x1; ++x) {
      const std::size_t a = static_cast<std::size_t>(y) * g.nx + x;
      const float ha = ws.hm_height[a];
      if (!seen(ws, a) || cz - ha < 0.1f || ha - deck < 2.0f * cfg.heightmap_step_m) continue;
      const Eigen::Vector2f centre = g.centre(x, y);
      // Most cells lie inside a surface: the cells beyond their cover along both axes away from
      // the camera, and the one diagonally between, are seen or covered (cheaper than the ray).
      const int sx = centre.x() >= camera.x() ? reach : -reach, sy = centre.y() >= camera.y() ? reach : -reach;
      if (inside(x + sx, y) && inside(x, y + sy) && inside(x + sx, y + sy)) continue;
      const float r = (centre - camera).norm();
      if (r < 2.0f * g.cell) continue;
      const Walk w{g, box, centre, (centre - camera) / r};
      std::size_t beyond = 0;
      if (!w.cell(beyond_cover, 0, beyond) || seen(ws, beyond) || ws.hm_top_cover[beyond]) continue;
      std::size_t n = 0;
      const std::size_t b = walk_shadow(cfg, ws, w, ha, deck, r / (cz - ha), tol, crossed, n);
      for (std::size_t k = 0; b != SIZE_MAX && k < n && pending < capacity; ++k, ++pending) {
        fills[2 * pending] = crossed[k];
        fills[2 * pending + 1] = static_cast<std::int32_t>(b);
      }
    }
  const bool gated = goods_by_pallet(cfg, ws);
  std::size_t filled = 0;
  for (std::size_t k = 0; k < pending; ++k) {
    const auto o = static_cast<std::size_t>(fills[2 * k]), b = static_cast<std::size_t>(fills[2 * k + 1]);
    const Eigen::Vector2f q = g.centre(o);
    if (gated && !ws.pallet.contains(q.x(), q.y(), cfg.overhang_allowance_m)) continue;
    // Every cell listed was unseen before: seen now, it was filled by another walk, and the
    // higher of the surfaces coming out of the shadows is kept.
    const bool first = !seen(ws, o);
    if (!first && ws.hm_height[b] <= ws.hm_height[o]) continue;
    filled += first;
    ws.hm_height[o] = ws.hm_height[b];
    ws.hm_sigma[o] = ws.hm_sigma[b];
    ws.hm_mask[o] = 1;
  }
  return filled;
}

}  // namespace palvol
