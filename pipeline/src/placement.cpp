// Step 6d (ours; the paper measures the load, not where it stands): the load's placement on the
// pallet found, in the pallet's frame — its centre's offset, its rotation and how far it reaches
// beyond each side of the outline (docs/pipeline.md, "Where the load stands on the pallet").
#include "steps.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <numbers>

namespace palvol {

namespace {

constexpr float kPi = std::numbers::pi_v<float>;

// An angle between two undirected lines, in (-pi/2, pi/2].
float fold_half_turn(float a) {
  const float r = std::remainder(a, kPi);
  return r <= -kPi / 2 ? r + kPi : r;
}

// The extent of a set of points in a frame: the largest and smallest coordinate on each axis.
struct Extent {
  float hi_x = -std::numeric_limits<float>::infinity(), lo_x = std::numeric_limits<float>::infinity();
  float hi_y = -std::numeric_limits<float>::infinity(), lo_y = std::numeric_limits<float>::infinity();
  void add(Eigen::Vector2f q) {
    hi_x = std::max(hi_x, q.x()), lo_x = std::min(lo_x, q.x());
    hi_y = std::max(hi_y, q.y()), lo_y = std::min(lo_y, q.y());
  }
  [[nodiscard]] bool empty() const { return hi_x < lo_x; }
  [[nodiscard]] Extent tighter(const Extent& o) const {
    return {std::min(hi_x, o.hi_x), std::max(lo_x, o.lo_x), std::min(hi_y, o.hi_y), std::max(lo_y, o.lo_y)};
  }
};

}  // namespace

Measurement::Placement place_load(const Dimensions& load, imgproc::ConstMask footprint, Eigen::Vector2f origin, float cell,
                                  Eigen::Vector2f pallet_centre, float pallet_yaw_rad, float pallet_length_m,
                                  float pallet_width_m) {
  PalletPose pallet;
  pallet.centre = pallet_centre;
  pallet.axis = Eigen::Vector2f(std::cos(pallet_yaw_rad), std::sin(pallet_yaw_rad));
  pallet.half_l = 0.5f * pallet_length_m, pallet.half_w = 0.5f * pallet_width_m;
  auto local = [&](Eigen::Vector2f q) { return pallet.local(q.x(), q.y()); };
  Measurement::Placement p;
  p.known = true;
  p.offset_m = local(load.center);
  p.rotation_rad = fold_half_turn(load.yaw_rad - pallet_yaw_rad);
  // Two estimates of how far the load reaches, both erring outward: the rectangle's corners (which
  // the load need not fill: a drum, a stack with a corner missing) and the footprint's outermost
  // cells (the depth noise at its edge). Each side takes the lesser.
  Extent rect, cells;
  const Eigen::Vector2f u = 0.5f * load.length_m * Eigen::Vector2f(std::cos(load.yaw_rad), std::sin(load.yaw_rad));
  const Eigen::Vector2f v = 0.5f * load.width_m * Eigen::Vector2f(-std::sin(load.yaw_rad), std::cos(load.yaw_rad));
  for (const float su : {-1.0f, 1.0f})
    for (const float sv : {-1.0f, 1.0f}) rect.add(local(load.center + su * u + sv * v));
  // Along a row of cells each coordinate of the pallet's frame is linear, so its extremes over the
  // row's footprint lie at the row's first and last footprint cells.
  for (int y = 0; y < footprint.height; ++y) {
    const std::uint8_t* row = footprint.row(y);
    int first = 0, last = footprint.width - 1;
    while (first <= last && !row[first]) ++first;
    if (first > last) continue;
    while (!row[last]) --last;
    const float cy = origin.y() + (static_cast<float>(y) + 0.5f) * cell;
    cells.add(local({origin.x() + (static_cast<float>(first) + 0.5f) * cell, cy}));
    cells.add(local({origin.x() + (static_cast<float>(last) + 0.5f) * cell, cy}));
  }
  const Extent e = cells.empty() ? rect : rect.tighter(cells);
  const float hl = pallet.half_l, hw = pallet.half_w;
  p.overhang_m = {std::max(0.0f, e.hi_x - hl), std::max(0.0f, -e.lo_x - hl), std::max(0.0f, e.hi_y - hw),
                  std::max(0.0f, -e.lo_y - hw)};
  return p;
}

void place_on_pallet(const PipelineConfig& cfg, const Pipeline::Workspace& ws, Measurement& out) {
  const MethodResult& best = out.result(out.best);
  if (!ws.pallet.found || !best.computed) return;
  const PalletType& t = cfg.pallet_types[static_cast<std::size_t>(ws.pallet.type)];
  // A slip sheet's outline is the goods' own (no camera sees a 2 mm sheet): nothing to place them on.
  if (t.height_m < kSlipSheetMaxHeight) return;
  // The height map's footprint where its last measurement wrote (hm_dirty); none without it.
  imgproc::ConstMask mask;
  Eigen::Vector2f origin = ws.hmap.origin;
  const Pipeline::Workspace::Rect& b = ws.hm_dirty;
  if (out.result(VolumeMethod::HeightMap).computed && b.x1 > b.x0 && b.y1 > b.y0) {
    mask = {ws.hm_mask.data() + static_cast<std::size_t>(b.y0) * ws.hmap.nx + b.x0, b.x1 - b.x0, b.y1 - b.y0, ws.hmap.nx};
    origin += Eigen::Vector2f(static_cast<float>(b.x0), static_cast<float>(b.y0)) * ws.hmap.cell;
  }
  out.placement = place_load(best.dims, mask, origin, ws.hmap.cell, out.pallet_centre, out.pallet_yaw_rad, t.length_m, t.width_m);
}

}  // namespace palvol
