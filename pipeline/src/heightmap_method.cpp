// Step 6c of the pipeline: the fused height map (ours, docs/pipeline.md). Its sides are refined on
// the faces in faces.cpp.
#include "steps.hpp"

#include "palvol/base/numeric.hpp"

#include <algorithm>
#include <array>
#include <cmath>

namespace palvol {

namespace {

using Rect = Pipeline::Workspace::Rect;

// A cell's top band: its points within this of its highest (accumulate_cells()).
constexpr float kTopBand = 0.02f;

// The part `r` of a grid-sized mask buffer, as a strided view.
imgproc::Mask box_of(std::vector<std::uint8_t>& v, const Grid2& g, const Rect& r) {
  return imgproc::Mask{v.data() + static_cast<std::size_t>(r.y0) * g.nx + r.x0, r.x1 - r.x0, r.y1 - r.y0, g.nx};
}

// The load's centre: the pallet's, or without it the mean of the load's points.
Eigen::Vector2f load_centre(const ArchGeometry& geo, const Pipeline::Workspace& ws) {
  const Cloud& cl = ws.cloud;
  Eigen::Vector2f centre = ws.pallet.centre;
  if (!ws.pallet.found) {
    double sx = 0, sy = 0, k = 0;
    for (const std::size_t i : ws.load_all(geo.camera_count)) sx += cl.x[i], sy += cl.y[i], ++k;
    centre = k > 0 ? Eigen::Vector2f(static_cast<float>(sx / k), static_cast<float>(sy / k)) : Eigen::Vector2f::Zero();
  }
  return centre;
}

// Per cell, the centroid of the points in the top band (within kTopBand of the cell's highest
// point), from every camera: the top surface as the side cameras see it obliquely and the top
// camera head-on, without the side faces' lower points. Kept online: a point more than kTopBand
// above the running maximum restarts the sum. A side camera sees the top faces at a grazing
// angle, so its depth noise moves their points mostly sideways: beyond the far edge they would
// widen the footprint. Its points count only on its own half of the load, where it sees the faces
// that bound the load head-on. Returns the touched cells' box, inclusive (x1 < 0: none).
Rect accumulate_cells(const ArchGeometry& geo, Pipeline::Workspace& ws, const Eigen::Vector2f& centre) {
  const Grid2& g = ws.hmap;
  const Cloud& cl = ws.cloud;
  // The accumulators were written only inside the last dirty rectangle.
  for (int y = ws.hm_dirty.y0; y < ws.hm_dirty.y1; ++y) {
    const auto a = static_cast<std::ptrdiff_t>(static_cast<std::size_t>(y) * g.nx + ws.hm_dirty.x0);
    std::fill(ws.hm_cells.begin() + a, ws.hm_cells.begin() + a + (ws.hm_dirty.x1 - ws.hm_dirty.x0),
              Pipeline::Workspace::HmCell{});
  }
  auto* cells = ws.hm_cells.data();
  std::array<Eigen::Vector2f, kMaxCameras> toward{};
  for (int i = 0; i < geo.camera_count; ++i) {
    const auto& cw = ws.cams[static_cast<std::size_t>(i)];
    toward[static_cast<std::size_t>(i)] =
        cw.looks_down ? Eigen::Vector2f(Eigen::Vector2f::Zero()) : Eigen::Vector2f(Eigen::Vector2f(cw.t.x(), cw.t.y()) - centre);
  }
  // Per camera, two passes over its load points: each point's cell, or -1 for a mixed pixel not
  // snapped (deproject) or one on the far half (vectorised; clamped in floats, the cell index in
  // floats, below 2^24: SSE2 has no 32-bit min, max or multiply), into the points' spare voxel
  // field; then the accumulation, which visits the cells in the points' order.
  std::int32_t bx0 = g.nx, bx1 = -1, by0 = g.ny, by1 = -1;
  const float inv_cell = 1.0f / g.cell, gx = g.origin.x(), gy = g.origin.y(), ccx = centre.x(), ccy = centre.y();
  const float mx = static_cast<float>(g.nx - 1), my = static_cast<float>(g.ny - 1), fnx = static_cast<float>(g.nx);
  const float* __restrict xs = cl.x.data();
  const float* __restrict ys = cl.y.data();
  const float* __restrict zs = cl.z.data();
  const std::uint8_t* __restrict flags = cl.flags.data();
  const float* __restrict sigmas = cl.sigma.data();
  std::int32_t* __restrict cell_of = ws.cloud.vox.data();
  for (int ci = 0; ci < geo.camera_count; ++ci) {
    // Per camera, so its half-plane and whether it looks down are decided once.
    const float tx = toward[static_cast<std::size_t>(ci)].x(), ty = toward[static_cast<std::size_t>(ci)].y();
    const std::int32_t down = ws.cams[static_cast<std::size_t>(ci)].looks_down ? 1 : 0;
    const std::size_t first = ws.load_begin[static_cast<std::size_t>(ci)], last = ws.load_begin[static_cast<std::size_t>(ci) + 1];
    for (std::size_t i = first; i < last; ++i) {
      const float x = xs[i], y = ys[i];
      const std::int32_t skip = ((flags[i] & (kMixed | kSnapped)) == kMixed) | ((x - ccx) * tx + (y - ccy) * ty < 0);
      const auto cx = static_cast<std::int32_t>(std::min(std::max((x - gx) * inv_cell, 0.0f), mx));
      const auto cy = static_cast<std::int32_t>(std::min(std::max((y - gy) * inv_cell, 0.0f), my));
      cell_of[i] = static_cast<std::int32_t>(static_cast<float>(cy) * fnx + static_cast<float>(cx)) | -skip;
      // The box of the kept points: a skipped point moves no bound.
      bx0 = std::min(bx0, cx | (skip * 0x3FFFFFFF)), bx1 = std::max(bx1, cx | -skip);
      by0 = std::min(by0, cy | (skip * 0x3FFFFFFF)), by1 = std::max(by1, cy | -skip);
    }
    for (std::size_t i = first; i < last; ++i) {
      const std::int32_t c = cell_of[i];
      if (c < 0) continue;
      const float z = zs[i], var = sigmas[i] * sigmas[i];
      Pipeline::Workspace::HmCell& cell = cells[static_cast<std::size_t>(c)];
      cell.down += down;
      if (z > cell.max + kTopBand) {
        cell.max = z;
        cell.top_sum = z;
        cell.top_n = 1;
        cell.top_var = var;
      } else if (z >= cell.max - kTopBand) {
        cell.max = std::max(cell.max, z);
        cell.top_sum += z;
        ++cell.top_n;
        cell.top_var += var;
      }
    }
  }
  return {bx0, bx1, by0, by1};
}

// Which cells of the box are seen, and their heights (NaN where not). A cell is seen when the top
// camera has a point in it, or when it holds at least two points in its top band and at least
// half as many as its busiest 4-neighbour: the noise fringe just outside a side face holds a few
// per cent of the face's points, not half. Returns how many are seen.
std::size_t observe_cells(Pipeline::Workspace& ws, const Rect& box) {
  const Grid2& g = ws.hmap;
  const auto* cells = ws.hm_cells.data();
  std::size_t any = 0;
  for (int y = box.y0; y < box.y1; ++y)
    for (int x = box.x0; x < box.x1; ++x) {
      const std::size_t c = static_cast<std::size_t>(y) * g.nx + x;
      const std::int32_t cnt = cells[c].top_n;
      bool seen = cells[c].down > 0 && cnt > 0;
      if (!seen && cnt >= 2) {
        std::int32_t busiest = 0;
        if (x > 0) busiest = std::max(busiest, cells[c - 1].top_n);
        if (x + 1 < g.nx) busiest = std::max(busiest, cells[c + 1].top_n);
        if (y > 0) busiest = std::max(busiest, cells[c - static_cast<std::size_t>(g.nx)].top_n);
        if (y + 1 < g.ny) busiest = std::max(busiest, cells[c + static_cast<std::size_t>(g.nx)].top_n);
        seen = 2 * cnt >= busiest;
      }
      // observed: 1 = side cameras' evidence (dense), 2 = top camera only (sparse samples).
      ws.hm_observed[c] = seen ? (cells[c].down > 0 && cnt < 2 ? 2 : 1) : 0;
      ws.hm_height[c] = seen ? cells[c].top_sum / static_cast<float>(cnt) : kNaN;
      ws.hm_sigma[c] = seen ? std::sqrt(cells[c].top_var) / static_cast<float>(cnt) : 0.0f;  // the mean's
      any += seen;
    }
  return any;
}

// What the cameras looking down see of the top (hm_top_cover): each of their samples in its
// cell's top band stands for its pixel's footprint, and covers the cells whose centres lie within
// half a sample spacing (depth / fx) of it. So the cover ends half a spacing beyond the outermost
// samples, where the pixels turn from mostly goods to mostly background: at an edge, to half a
// pixel either way (deproject() keeps a mixed pixel as goods when it mostly is), in whatever
// direction the edge runs (a disc, not the pixel's square, whose corners would stand out from an
// edge turned against the image). Between the samples the discs leave holes at the pixels'
// corners; the closing of the sample cells fills them (build_footprint).
void splat_top_samples(const PipelineConfig& cfg, const ArchGeometry& geo, Pipeline::Workspace& ws, const Rect& box) {
  const Grid2& g = ws.hmap;
  const Cloud& cl = ws.cloud;
  // Goods chosen by the pallet lie inside its gate (cluster()): no footprint reaches beyond it.
  const bool gated = goods_by_pallet(cfg, ws);
  for (int y = box.y0; y < box.y1; ++y)
    std::fill_n(ws.hm_top_cover.begin() + static_cast<std::ptrdiff_t>(static_cast<std::size_t>(y) * g.nx + box.x0),
                box.x1 - box.x0, std::uint8_t{0});
  const float inv = 1.0f / g.cell;
  for (int ci = 0; ci < geo.camera_count; ++ci) {
    const CameraWork& cw = ws.cams[static_cast<std::size_t>(ci)];
    if (!cw.looks_down) continue;
    const float inv_f = 1.0f / static_cast<float>(geo.cameras[static_cast<std::size_t>(ci)].intrinsics.fx);
    const Eigen::Vector3f axis = cw.R.col(2);
    for (std::size_t i = ws.load_begin[static_cast<std::size_t>(ci)]; i < ws.load_begin[static_cast<std::size_t>(ci) + 1]; ++i) {
      const std::int32_t c = cl.vox[i];  // its cell, -1 if skipped (accumulate_cells)
      if (c < 0 || cl.z[i] < ws.hm_cells[static_cast<std::size_t>(c)].max - kTopBand) continue;
      const float half = 0.5f * (Eigen::Vector3f(cl.x[i], cl.y[i], cl.z[i]) - cw.t).dot(axis) * inv_f;
      // The cells whose centres ((k + 0.5) · cell) lie within half a spacing of the sample.
      const float u = (cl.x[i] - g.origin.x()) * inv - 0.5f, v = (cl.y[i] - g.origin.y()) * inv - 0.5f, r = half * inv;
      const int x0 = std::max(box.x0, static_cast<int>(std::ceil(u - r))),
                x1 = std::min(box.x1 - 1, static_cast<int>(std::floor(u + r)));
      const int y0 = std::max(box.y0, static_cast<int>(std::ceil(v - r))),
                y1 = std::min(box.y1 - 1, static_cast<int>(std::floor(v + r)));
      // Well inside the gate, none of its cells can be beyond it.
      const bool near_gate = gated && !ws.pallet.contains(cl.x[i], cl.y[i], cfg.overhang_allowance_m - half - g.cell);
      for (int y = y0; y <= y1; ++y) {
        const float dy = static_cast<float>(y) - v;
        for (int x = x0; x <= x1; ++x) {
          const float dx = static_cast<float>(x) - u;
          if (dx * dx + dy * dy > r * r) continue;
          if (near_gate) {
            const Eigen::Vector2f q = g.centre(x, y);
            if (!ws.pallet.contains(q.x(), q.y(), cfg.overhang_allowance_m)) continue;
          }
          ws.hm_top_cover[static_cast<std::size_t>(y) * g.nx + x] = 1;
        }
      }
    }
  }
}

// The footprint (hm_mask): the top camera's samples' footprints (splat_top_samples) and its
// sample cells closed over its sample spacing at the deck (`radius`), the side cameras' dense
// cells closed by one cell only (a wider closing would fuse their noise fringe into a strip), the
// union opened to drop specks narrower than 3 cells, holes filled (an occluded cell inside the
// load is load: §5's no-inner-holes assumption).
// Without a camera looking down (`side_radius` > 0) the side cameras' cells are all there is: the
// faces they see head-on are lines one or two cells wide, and the tops they see at a grazing
// angle are fragments, so they are closed by side_radius, not opened, and filled across the lane
// between the outermost cells of each column (what lies between the two sides' faces is load).
void build_footprint(Pipeline::Workspace& ws, const Rect& box, int radius, int side_radius) {
  const Grid2& g = ws.hmap;
  imgproc::Mask mask = box_of(ws.hm_mask, g, box), scratch = box_of(ws.hm_scratch, g, box);
  imgproc::Mask observed = box_of(ws.hm_observed, g, box), cover = box_of(ws.hm_top_cover, g, box);
  for (int y = box.y0; y < box.y1; ++y)
    for (int x = box.x0; x < box.x1; ++x) {
      const std::size_t c = static_cast<std::size_t>(y) * g.nx + x;
      ws.hm_observed[c] = ws.hm_observed[c] == 1;
    }
  if (side_radius > 0) {
    imgproc::close(observed, mask, side_radius, scratch);
    // The side cameras look across the lane: between the faces they see, along y, is load.
    for (int x = 0; x < mask.width; ++x) {
      int first = -1, last = -1;
      for (int y = 0; y < mask.height; ++y)
        if (mask.row(y)[x]) last = y, first = first < 0 ? y : first;
      for (int y = first + 1; y < last; ++y) mask.row(y)[x] = 1;
    }
    return;
  }
  // The sample cells closed over the sample spacing at the deck, the sparsest: where a sample is
  // missing (a weak return the camera dropped), its neighbours' footprints leave a hole.
  const auto* cells = ws.hm_cells.data();
  imgproc::Mask samples = box_of(ws.hm_samples, g, box);
  for (int y = box.y0; y < box.y1; ++y)
    for (int x = box.x0; x < box.x1; ++x) {
      const std::size_t c = static_cast<std::size_t>(y) * g.nx + x;
      ws.hm_samples[c] = cells[c].down > 0 && cells[c].top_n > 0;
    }
  imgproc::close(samples, samples, radius, scratch);
  imgproc::close(observed, mask, 1, scratch);
  for (int y = 0; y < mask.height; ++y) {
    std::uint8_t* __restrict m = mask.row(y);
    const std::uint8_t* __restrict t = cover.row(y);
    const std::uint8_t* __restrict k = samples.row(y);
    for (int x = 0; x < mask.width; ++x) m[x] = m[x] | t[x] | k[x];
  }
  imgproc::erode(mask, mask, 1, scratch);
  imgproc::dilate(mask, mask, 1, scratch);
  imgproc::fill_holes(mask, ws.hm_queue);
}

// Cells of the footprint without a height take the mean of their neighbours' (sweeps of 3x3).
// The sweeps visit only those cells, listed once in raster order: the same order and values as
// sweeping the whole grid (which skips every other cell), without 16 passes over it. A cell
// leaves the list once it has a height. Counts the footprint's cells and those far from any
// observation (filled after the second sweep).
void fill_unobserved(Pipeline::Workspace& ws, const Rect& box, int max_sweeps, std::size_t& footprint, std::size_t& unseen_top) {
  const Grid2& g = ws.hmap;
  std::int32_t* todo = ws.hm_queue.data();
  std::size_t pending = 0;
  for (int y = box.y0; y < box.y1; ++y)
    for (int x = box.x0; x < box.x1; ++x) {
      const std::size_t c = static_cast<std::size_t>(y) * g.nx + x;
      if (!ws.hm_mask[c]) continue;
      ++footprint;
      if (!(ws.hm_height[c] == ws.hm_height[c])) todo[pending++] = static_cast<std::int32_t>(c);
    }
  for (int sweep = 0; sweep < max_sweeps && pending > 0; ++sweep) {
    bool changed = false;
    std::size_t kept = 0;
    for (std::size_t t = 0; t < pending; ++t) {
      const auto c = static_cast<std::size_t>(todo[t]);
      const int x = static_cast<int>(c % static_cast<std::size_t>(g.nx)),
                y = static_cast<int>(c / static_cast<std::size_t>(g.nx));
      float sum = 0, var = 0;
      int k = 0;
      for (int dy = -1; dy <= 1; ++dy)
        for (int dx = -1; dx <= 1; ++dx) {
          const int xx = x + dx, yy = y + dy;
          if (xx < 0 || yy < 0 || xx >= g.nx || yy >= g.ny) continue;
          const std::size_t o = static_cast<std::size_t>(yy) * g.nx + xx;
          const float v = ws.hm_height[o];
          if (v == v) sum += v, var += ws.hm_sigma[o] * ws.hm_sigma[o], ++k;
        }
      if (k > 0) {
        ws.hm_height[c] = sum / static_cast<float>(k);
        // The noise of their mean, as if they were independent (cells filled from filled cells
        // share their noise, so it is low there).
        ws.hm_sigma[c] = std::sqrt(var) / static_cast<float>(k);
        changed = true;
        if (sweep > 1) ++unseen_top;  // far from any observation: occluded, not just between samples
      } else {
        todo[kept++] = static_cast<std::int32_t>(c);
      }
    }
    pending = kept;
    if (!changed) break;
  }
}

// Region growing with the queue from `seed`: its 4-connected cells whose heights differ by less
// than the step plus twice their noise (2 √(σ₁² + σ₂²)) get `label`, their heights into
// hm_values and the cells into hm_queue, in the same order. Returns how many.
std::size_t grow_surface(const PipelineConfig& cfg, Pipeline::Workspace& ws, std::size_t seed, int label) {
  const Grid2& g = ws.hmap;
  std::size_t head = 0, tail = 0, count = 0;
  ws.hm_queue[tail++] = static_cast<std::int32_t>(seed);
  ws.hm_labels[seed] = label;
  while (head < tail) {
    const auto c = static_cast<std::size_t>(ws.hm_queue[head++]);
    ws.hm_values[count++] = ws.hm_height[c];
    const int x = static_cast<int>(c % g.nx), y = static_cast<int>(c / g.nx);
    const int nxs[4] = {x - 1, x + 1, x, x}, nys[4] = {y, y, y - 1, y + 1};
    for (int k = 0; k < 4; ++k) {
      if (nxs[k] < 0 || nys[k] < 0 || nxs[k] >= g.nx || nys[k] >= g.ny) continue;
      const std::size_t o = static_cast<std::size_t>(nys[k]) * g.nx + nxs[k];
      if (!ws.hm_mask[o] || ws.hm_labels[o]) continue;
      const float h = ws.hm_height[o];
      // Two cells of one surface differ by their noise too: by N(0, √(σo² + σc²)).
      const float so = ws.hm_sigma[o], sc = ws.hm_sigma[c];
      const float step = cfg.heightmap_step_m + 2.0f * std::sqrt(so * so + sc * sc);
      if (!(h == h) || std::abs(h - ws.hm_height[c]) >= step) continue;
      ws.hm_labels[o] = label;
      ws.hm_queue[tail++] = static_cast<std::int32_t>(o);
    }
  }
  return count;
}

// Surfaces: 4-connected cells whose heights differ by less than the step plus their noise
// (grow_surface). A flat one (p90 − p10 within twice the step plus its noise's spread) gets its
// median height in every cell; a slanted or curved one keeps its cells' heights.
// Returns the highest surface's height (the deck without one).
float flatten_surfaces(const PipelineConfig& cfg, Pipeline::Workspace& ws, const Rect& box, float deck) {
  const Grid2& g = ws.hmap;
  // Outside the box the mask is empty, so no label there is ever read.
  const int rw = box.x1 - box.x0;
  for (int y = box.y0; y < box.y1; ++y)
    std::fill_n(ws.hm_labels.begin() + static_cast<std::ptrdiff_t>(static_cast<std::size_t>(y) * g.nx + box.x0), rw, 0);
  int regions = 0;
  float top = deck;
  // Seeds in raster order over the box (outside it the mask is empty).
  const std::size_t roi0 = static_cast<std::size_t>(box.y0) * g.nx + box.x0;
  for (std::size_t seed = roi0, row_end = roi0 + static_cast<std::size_t>(rw);
       seed < static_cast<std::size_t>(box.y1 - 1) * g.nx + box.x1; ++seed) {
    if (seed == row_end) {  // on to the next row of the box
      seed += static_cast<std::size_t>(g.nx - rw);
      row_end += static_cast<std::size_t>(g.nx);
    }
    if (!ws.hm_mask[seed] || ws.hm_labels[seed] || !(ws.hm_height[seed] == ws.hm_height[seed])) continue;
    const std::size_t count = grow_surface(cfg, ws, seed, ++regions);
    if (static_cast<int>(count) < cfg.heightmap_min_region_cells) continue;
    const auto first = ws.hm_values.begin(), last = first + static_cast<std::ptrdiff_t>(count);
    auto at = [&](double q) {
      auto it = first + static_cast<std::ptrdiff_t>(q * static_cast<double>(count - 1));
      std::nth_element(first, it, last);
      return *it;
    };
    const float p10 = at(0.10), p90 = at(0.90);
    // The surface's own depth noise (RMS of its cells') spreads it too: p90 − p10 of N(0, σ) is 2.56 σ.
    double var = 0;
    for (std::size_t k = 0; k < count; ++k) {
      const float s = ws.hm_sigma[static_cast<std::size_t>(ws.hm_queue[k])];
      var += static_cast<double>(s) * s;
    }
    const auto noise = static_cast<float>(std::sqrt(var / static_cast<double>(count)));
    if (p90 - p10 <= 2.0f * cfg.heightmap_step_m + 2.56f * noise) {
      // A flat surface (a box's top): its median height for every cell.
      const float level = at(0.5);
      top = std::max(top, level);
      for (std::size_t k = 0; k < count; ++k) ws.hm_height[static_cast<std::size_t>(ws.hm_queue[k])] = level;
    } else {
      // A slanted or curved surface (a leaning box): keep the cells' own heights; its top is
      // a high quantile, not the median, of the heights less their noise's (2.33 σ: its 99th
      // percentile), so that a noisy surface's top is not its highest noise.
      for (std::size_t k = 0; k < count; ++k) {
        const auto c = static_cast<std::size_t>(ws.hm_queue[k]);
        ws.hm_values[k] = ws.hm_height[c] - 2.33f * ws.hm_sigma[c];
      }
      top = std::max(top, at(0.99));
    }
  }
  return top;
}

// Volume: Σ cell² · (h − deck) over the footprint, each cell weighted by the part of it that lies
// inside the refined rectangle `d`, so the sides found from the faces cut the boundary cells where
// the faces are, not where the cells end.
double integrate_volume(const Pipeline::Workspace& ws, const Rect& box, const Dimensions& d, float deck) {
  const Grid2& g = ws.hmap;
  const Eigen::Vector2f a(std::cos(d.yaw_rad), std::sin(d.yaw_rad)), b(-a.y(), a.x());
  const float hl = d.length_m / 2, hw = d.width_m / 2, half_cell = g.cell / 2;
  auto overlap = [half_cell](float centre_coord, float half_extent) {
    return std::clamp(
        (std::min(centre_coord + half_cell, half_extent) - std::max(centre_coord - half_cell, -half_extent)) / (2 * half_cell),
        0.0f, 1.0f);
  };
  double volume = 0;
  for (int y = box.y0; y < box.y1; ++y)
    for (int x = box.x0; x < box.x1; ++x) {
      const std::size_t c = static_cast<std::size_t>(y) * g.nx + x;
      if (!ws.hm_mask[c]) continue;
      const Eigen::Vector2f q =
          g.origin + Eigen::Vector2f((static_cast<float>(x) + 0.5f) * g.cell, (static_cast<float>(y) + 0.5f) * g.cell) - d.center;
      const float w = overlap(q.dot(a), hl) * overlap(q.dot(b), hw);
      volume += static_cast<double>(w) * g.cell * g.cell * std::max(0.0f, ws.hm_height[c] - deck);
    }
  return volume;
}

}  // namespace

// Ours: a fused top-surface height map (docs/pipeline.md). Every camera's load points fall into
// 5 mm cells whose height is the centroid of their top band; the footprint is closed over the top
// camera's sample spacing and its holes are filled (an occluded cell under a load is load, as §5
// assumes no inner holes); cells without an observation take their neighbours' height; flat
// surfaces get their median height; the sides seen head-on are placed at their faces' points
// (refine_faces). Volume = Σ cell² · (h − deck) inside the refined rectangle, with the deck
// measured, not the lowest point. All grid work runs on the box of the cells the load touches,
// not on the whole working volume's footprint (a pallet covers a third of it).
void heightmap_method(const PipelineConfig& cfg, const ArchGeometry& geo, Pipeline::Workspace& ws, float deck, MethodResult& out,
                      std::uint32_t& reasons) {
  const Grid2& g = ws.hmap;
  const Eigen::Vector2f centre = load_centre(geo, ws);
  const Rect touched = accumulate_cells(geo, ws, centre);  // inclusive
  if (touched.x1 < 0) return;
  // Without a camera looking down, the side cameras' view of the top is all there is: its gaps
  // are closed over 4 cm and filled from their rims however far they reach.
  float fx = 0;
  const float cam_z = top_camera_height(geo, ws, fx);
  const bool top_view = fx > 0;
  const int side_radius = top_view ? 0 : static_cast<int>(std::ceil(0.04f / g.cell));
  // The box, grown beyond the reach of every morphology step (a closing grows the mask by its
  // radius before it shrinks it; a sample's footprint reaches half its spacing, at most `radius`),
  // so its rim stays background: morphology, hole filling and region growing on the box give what
  // they give on the whole grid.
  const float spacing = top_view ? (cam_z - deck) / fx : 0.0f;  // the top camera's, at the deck
  const int radius = top_view ? std::max(1, static_cast<int>(std::ceil(spacing / (2.0f * g.cell)))) : 0;
  const int pad = 2 * std::max(radius, side_radius) + 8;
  const Rect box{std::max(0, touched.x0 - pad), std::min(g.nx, touched.x1 + pad + 1), std::max(0, touched.y0 - pad),
                 std::min(g.ny, touched.y1 + pad + 1)};
  // Everything this measurement writes lies in the box (the accumulators in its unpadded core).
  ws.hm_dirty = box;
  if (observe_cells(ws, box) == 0) return;
  splat_top_samples(cfg, geo, ws, box);
  build_footprint(ws, box, radius, side_radius);
  std::size_t footprint = 0, unseen_top = 0;
  if (top_view) unseen_top += fill_shadows(cfg, geo, ws, box, deck, spacing);  // shadows are unseen too
  fill_unobserved(ws, box, top_view ? 16 : g.nx + g.ny, footprint, unseen_top);
  const float top = flatten_surfaces(cfg, ws, box, deck);
  for (int y = box.y0; y < box.y1; ++y)
    for (int x = box.x0; x < box.x1; ++x) {
      const std::size_t c = static_cast<std::size_t>(y) * g.nx + x;
      if (!ws.hm_mask[c]) ws.hm_height[c] = kNaN;
    }
  if (footprint > 0 && unseen_top * 10 > footprint) reasons |= kFootprintPartlyUnseen;
  out.computed = true;
  const Eigen::Vector2f box_origin = g.origin + Eigen::Vector2f(static_cast<float>(box.x0), static_cast<float>(box.y0)) * g.cell;
  out.dims = footprint_dimensions(box_of(ws.hm_mask, g, box), box_origin, g.cell, ws);
  // The rectangle encloses whole cells; the load's edge lies anywhere in the outermost ones, half
  // a cell in on average per side.
  out.dims.length_m = std::max(0.0f, out.dims.length_m - g.cell);
  out.dims.width_m = std::max(0.0f, out.dims.width_m - g.cell);
  out.dims.height_m = top - deck;
  refine_faces(ws, geo, centre, deck, cfg.edge_lost_pixels, out);
  out.volume_m3 = integrate_volume(ws, box, out.dims, deck);
}

}  // namespace palvol
