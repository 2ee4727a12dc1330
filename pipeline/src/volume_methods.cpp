// Step 6 of the pipeline: the paper's two volume methods (§5) and our fused height map.
#include "workspace.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <functional>
#include <limits>

namespace palvol {

namespace {
constexpr float kNaN = std::numeric_limits<float>::quiet_NaN();

// Height of the ToF (top) camera above the floor, for its ground sampling distance.
float top_camera_height(const ArchGeometry& g, const Pipeline::Workspace& ws, float& f_px) {
  for (int i = 0; i < g.camera_count; ++i) {
    const auto& cw = ws.cams[static_cast<std::size_t>(i)];
    if (cw.looks_down) {
      f_px = static_cast<float>(g.cameras[static_cast<std::size_t>(i)].intrinsics.fx);
      return cw.t.z();
    }
  }
  f_px = 0;
  return 0;
}
}  // namespace

Dimensions footprint_dimensions(imgproc::ConstMask mask, const Grid2& grid, Pipeline::Workspace& ws) {
  return footprint_dimensions(mask, grid.origin, grid.cell, ws);
}

Dimensions footprint_dimensions(imgproc::ConstMask mask, Eigen::Vector2f origin, float cell, Pipeline::Workspace& ws) {
  const imgproc::RotatedRect r = imgproc::mask_min_area_rect(mask, origin, cell, ws.rect_points, ws.rect_hull);
  Dimensions d;
  d.length_m = r.length;
  d.width_m = r.width;
  d.yaw_rad = r.angle_rad;
  d.center = r.center;
  return d;
}

// §5.1, Algorithm 2. The cloud is split into voxels of side CS and each voxel is represented by
// its points' centroid (PCL's VoxelGrid, as the paper does). Taking the highest unprocessed
// centroid and marking its column as done adds one prism per occupied column,
// V += CS² · (CPH − MinDist), with CPH the centroid height of the column's top voxel. Three
// passes over the load's points: each point's column and layer (vectorised), each column's top
// layer, the sum of its points' heights in that layer (both without a branch); then the columns
// of the load's bounding box.
void voxel_method(const PipelineConfig& cfg, Pipeline::Workspace& ws, float min_dist, MethodResult& out) {
  const Grid2& g = ws.vcol;
  Cloud& cl = ws.cloud;
  const float cs = cfg.voxel_cell_m, inv = 1.0f / cs, z0 = cfg.working_volume.min.z();
  const std::size_t n = ws.load_begin[kMaxCameras];
  out.computed = true;
  if (n == 0) {
    out.dims.height_m = 0;
    return;
  }
  // The load points' column and layer go into their (no longer needed) voxel and pixel fields.
  std::int32_t* __restrict column = cl.vox.data();
  std::int32_t* __restrict layer = reinterpret_cast<std::int32_t*>(cl.pix.data());
  const float* __restrict xs = cl.x.data();
  const float* __restrict ys = cl.y.data();
  const float* __restrict zs = cl.z.data();
  // Grid2::ix/iy's arithmetic, clamped before truncating (the same cells: they start at 0),
  // and the column index in floats (below 2^24, exact): SSE2 has no 32-bit min, max or multiply.
  const float ox = g.origin.x(), oy = g.origin.y(), cell = g.cell, mx = static_cast<float>(g.nx - 1),
              my = static_cast<float>(g.ny - 1), fnx = static_cast<float>(g.nx);
  std::int32_t x0 = g.nx, x1 = 0, y0 = g.ny, y1 = 0;  // the columns the load touches (half-open)
  for (std::size_t i = 0; i < n; ++i) {
    const auto ix = static_cast<std::int32_t>(std::min(std::max((xs[i] - ox) / cell, 0.0f), mx));
    const auto iy = static_cast<std::int32_t>(std::min(std::max((ys[i] - oy) / cell, 0.0f), my));
    column[i] = static_cast<std::int32_t>(static_cast<float>(iy) * fnx + static_cast<float>(ix));
    layer[i] = static_cast<std::int32_t>(std::min(std::max((zs[i] - z0) * inv, 0.0f), 32000.0f));
    x0 = std::min(x0, ix), x1 = std::max(x1, ix + 1), y0 = std::min(y0, iy), y1 = std::max(y1, iy + 1);
  }
  for (int y = y0; y < y1; ++y) {
    const auto row = static_cast<std::ptrdiff_t>(static_cast<std::size_t>(y) * g.nx);
    std::fill(ws.vcol_top.begin() + row + x0, ws.vcol_top.begin() + row + x1, std::int16_t{-1});
    std::fill(ws.vcol_sum.begin() + row + x0, ws.vcol_sum.begin() + row + x1, 0.0f);
    std::fill(ws.vcol_n.begin() + row + x0, ws.vcol_n.begin() + row + x1, 0);
  }
  std::int16_t* __restrict top = ws.vcol_top.data();
  for (std::size_t i = 0; i < n; ++i)
    top[column[i]] = std::max(top[column[i]], static_cast<std::int16_t>(layer[i]));
  // In the points' order, from 0: the sums the one-pass version (restarting at each higher
  // layer) gives, to the bit.
  float* __restrict sum = ws.vcol_sum.data();
  std::int32_t* __restrict count = ws.vcol_n.data();
  for (std::size_t i = 0; i < n; ++i) {
    const std::int32_t at = layer[i] == top[column[i]];
    sum[column[i]] += zs[i] * static_cast<float>(at);
    count[column[i]] += at;
  }
  double volume = 0;
  float highest = min_dist;
  for (int y = y0; y < y1; ++y)
    for (int x = x0; x < x1; ++x) {
      const std::size_t c = static_cast<std::size_t>(y) * g.nx + x;
      const bool on = top[c] >= 0;
      ws.vcol_mask[c] = on;
      if (!on) continue;
      const float cph = sum[c] / static_cast<float>(count[c]);
      volume += static_cast<double>(cs) * cs * std::max(0.0f, cph - min_dist);
      highest = std::max(highest, cph);
    }
  out.volume_m3 = volume;
  const std::size_t roi0 = static_cast<std::size_t>(y0) * g.nx + x0;
  out.dims = footprint_dimensions(imgproc::ConstMask{ws.vcol_mask.data() + roi0, x1 - x0, y1 - y0, g.nx},
                                  g.origin + Eigen::Vector2f(static_cast<float>(x0), static_cast<float>(y0)) * g.cell,
                                  g.cell, ws);
  out.dims.height_m = highest - min_dist;
}

// §5.2, Algorithm 3. Planes parallel to the floor are found in the top (zenithal) camera's load
// points: with the floor normal known, a horizontal plane is a peak of the height histogram, which
// is what a RANSAC with a fixed normal converges to. From the highest plane down, each plane's
// points are projected into an image (and onto every plane below it), the image is closed by
// dilation+erosion, and its area is integrated by Green's theorem; V += A·(RPH − CPH) and the
// lowest plane adds A·(RPH − MinDist). The paper's Gaussian + Canny step only turns the closed
// mask into its outline, whose enclosed area is the mask's, so the area is taken from the mask.
void planes_method(const PipelineConfig& cfg, const ArchGeometry& geo, Pipeline::Workspace& ws, float min_dist,
                   MethodResult& out) {
  float fx = 0;
  const float cam_z = top_camera_height(geo, ws, fx);
  if (fx <= 0) return;  // needs a zenithal camera
  const Cloud& cl = ws.cloud;
  // The zenithal cameras' load points (every camera that looks down, as the paper's Algorithm 3
  // reads the top view).
  auto for_top_points = [&](auto&& f) {
    for (int c = 0; c < geo.camera_count; ++c)
      if (ws.cams[static_cast<std::size_t>(c)].looks_down)
        for (const std::size_t i : ws.load_of(c)) f(i);
  };
  const float z0 = cfg.working_volume.min.z(), bin = cfg.planes_bin_m;
  auto& hist = ws.plane_hist;
  std::fill(hist.begin(), hist.end(), 0);
  const int nb = static_cast<int>(hist.size());
  for_top_points([&](std::size_t i) {
    const int b = std::clamp(static_cast<int>((cl.z[i] - z0) / bin), 0, nb - 1);
    ++hist[static_cast<std::size_t>(b)];
  });
  // Peaks of the histogram summed over ± tolerance, in height order; a peak within the tolerance
  // of an earlier one replaces it when stronger (at most kMaxPlanes).
  const int half = std::max(1, static_cast<int>(std::lround(cfg.planes_tolerance_m / bin)));
  std::array<float, kMaxPlanes> heights{};
  int planes = 0;
  {
    // Windowed sums, each summed afresh (the window is a few bins wide).
    std::array<int, kMaxPlanes> peak_bin{};
    std::array<int, kMaxPlanes> peak_count{};
    auto window = [&](int b) {
      int s = 0;
      for (int k = std::max(0, b - half); k <= std::min(nb - 1, b + half); ++k) s += hist[static_cast<std::size_t>(k)];
      return s;
    };
    int prev = 0, cur = window(0);
    for (int b = 0; b < nb; ++b) {
      const int next = b + 1 < nb ? window(b + 1) : 0;
      if (cur >= cfg.planes_min_points && cur >= prev && cur > next) {
        // A weaker neighbour within the tolerance of a kept peak is merged into it.
        bool merged = false;
        for (int p = 0; p < planes; ++p)
          if (std::abs(peak_bin[static_cast<std::size_t>(p)] - b) <= half) {
            if (cur > peak_count[static_cast<std::size_t>(p)])
              peak_bin[static_cast<std::size_t>(p)] = b, peak_count[static_cast<std::size_t>(p)] = cur;
            merged = true;
            break;
          }
        if (!merged && planes < kMaxPlanes) {
          peak_bin[static_cast<std::size_t>(planes)] = b;
          peak_count[static_cast<std::size_t>(planes)] = cur;
          ++planes;
        }
      }
      prev = cur;
      cur = next;
    }
    // Each plane's height: mean of the histogram within the tolerance of its peak.
    for (int p = 0; p < planes; ++p) {
      const int b = peak_bin[static_cast<std::size_t>(p)];
      double s = 0, n = 0;
      for (int k = std::max(0, b - half); k <= std::min(nb - 1, b + half); ++k) {
        s += (z0 + (k + 0.5) * bin) * hist[static_cast<std::size_t>(k)];
        n += hist[static_cast<std::size_t>(k)];
      }
      heights[static_cast<std::size_t>(p)] = static_cast<float>(s / n);
    }
  }
  if (planes == 0) return;
  // Step 3: ordered by distance to the camera, i.e. highest first.
  std::sort(heights.begin(), heights.begin() + planes, std::greater<float>());
  const Grid2& g = ws.pimg;
  // The closing bridges the camera's sample spacing at each plane's height (a plane's points are
  // thinned by the tolerance band, so a full spacing); each sample also stands for its pixel's
  // footprint, half a spacing around it (without that the outline runs through the outermost
  // samples' centres and the area comes out short).
  auto spacing_at = [&](float h) { return (cam_z - h) / fx; };
  auto closing_radius = [&](float h) { return std::max(1, static_cast<int>(std::ceil(spacing_at(h) / g.cell))); };
  auto footprint_radius = [&](float h) { return static_cast<int>(std::lround(spacing_at(h) / (2.0f * g.cell))); };
  // The image work runs on the top points' box, grown beyond the reach of the widest closing
  // (at the lowest plane) and dilation: a closing's dilated foreground stays more than its radius
  // from the box's edge, so the box gives the whole grid's result.
  int bx0 = g.nx, bx1 = -1, by0 = g.ny, by1 = -1;
  for_top_points([&](std::size_t i) {
    const int x = g.ix(cl.x[i]), y = g.iy(cl.y[i]);
    bx0 = std::min(bx0, x), bx1 = std::max(bx1, x), by0 = std::min(by0, y), by1 = std::max(by1, y);
  });
  const float lowest = heights[static_cast<std::size_t>(planes - 1)];
  const int pad = 2 * closing_radius(lowest) + std::max(0, footprint_radius(lowest)) + 2;
  const int rx0 = std::max(0, bx0 - pad), rx1 = std::min(g.nx, bx1 + pad + 1);
  const int ry0 = std::max(0, by0 - pad), ry1 = std::min(g.ny, by1 + pad + 1);
  const int rw = rx1 - rx0, rh = ry1 - ry0;
  const std::size_t roi0 = static_cast<std::size_t>(ry0) * g.nx + rx0;
  auto sub = [&](std::vector<std::uint8_t>& v) { return imgproc::Mask{v.data() + roi0, rw, rh, g.nx}; };
  imgproc::Mask raw = sub(ws.plane_mask), closed = sub(ws.plane_closed), scratch = sub(ws.plane_scratch);
  for (int y = 0; y < rh; ++y) std::fill_n(raw.row(y), rw, std::uint8_t{0});
  double volume = 0;
  const float tol = cfg.planes_tolerance_m;
  for (int p = 0; p < planes; ++p) {
    const float rph = heights[static_cast<std::size_t>(p)];
    for_top_points([&](std::size_t i) {
      if (std::abs(cl.z[i] - rph) <= tol) raw.at(g.ix(cl.x[i]) - rx0, g.iy(cl.y[i]) - ry0) = 1;
    });
    imgproc::close(raw, closed, closing_radius(rph), scratch);
    const int footprint_px = footprint_radius(rph);
    if (footprint_px > 0) imgproc::dilate(closed, closed, footprint_px, scratch);
    const double area = static_cast<double>(imgproc::green_area(closed)) * g.cell * g.cell;
    const float below = p + 1 < planes ? heights[static_cast<std::size_t>(p + 1)] : min_dist;
    volume += area * std::max(0.0f, rph - below);
  }
  out.computed = true;
  out.volume_m3 = volume;
  out.dims = footprint_dimensions(closed, g.origin + Eigen::Vector2f(static_cast<float>(rx0), static_cast<float>(ry0)) * g.cell,
                                  g.cell, ws);
  out.dims.height_m = heights[0] - min_dist;
}

namespace {
// The k-th smallest and the k-th largest of v[0, n) (0-based, k < n), exactly what nth_element
// gives, in one pass for a small k: two heaps of the k + 1 extremes so far, which almost every
// value passes with one comparison against each top. A larger k falls back to nth_element
// (which reorders v).
void extreme_order_statistics(float* v, std::size_t n, std::size_t k, float& lo, float& hi) {
  constexpr std::size_t kMaxHeap = 256;
  if (k + 1 > kMaxHeap || k + 1 > n) {
    std::nth_element(v, v + k, v + n);
    lo = v[k];
    std::nth_element(v, v + (n - 1 - k), v + n);
    hi = v[n - 1 - k];
    return;
  }
  std::array<float, kMaxHeap> low{}, high{};  // a max-heap of the smallest, a min-heap of the largest
  const std::size_t m = k + 1;
  std::copy(v, v + m, low.begin());
  std::copy(v, v + m, high.begin());
  std::make_heap(low.begin(), low.begin() + static_cast<std::ptrdiff_t>(m));
  std::make_heap(high.begin(), high.begin() + static_cast<std::ptrdiff_t>(m), std::greater<float>());
  for (std::size_t i = m; i < n; ++i) {
    const float x = v[i];
    if (x < low[0]) {
      std::pop_heap(low.begin(), low.begin() + static_cast<std::ptrdiff_t>(m));
      low[m - 1] = x;
      std::push_heap(low.begin(), low.begin() + static_cast<std::ptrdiff_t>(m));
    }
    if (x > high[0]) {
      std::pop_heap(high.begin(), high.begin() + static_cast<std::ptrdiff_t>(m), std::greater<float>());
      high[m - 1] = x;
      std::push_heap(high.begin(), high.begin() + static_cast<std::ptrdiff_t>(m), std::greater<float>());
    }
  }
  lo = low[0];
  hi = high[0];
}
}  // namespace

// Ours: the sides of the footprint that a side camera sees head-on are placed at the median of
// that camera's points on the face. Cell occupancy puts a side where the face's noise reaches
// (a face's points scatter by the camera's depth noise, half of them outside it); the median of
// a face's points is where the face is.
void refine_faces(Pipeline::Workspace& ws, const ArchGeometry& geo, const Eigen::Vector2f& centre, float deck,
                  float lost_pixels, MethodResult& out) {
  const Cloud& cl = ws.cloud;
  const Grid2& g = ws.hmap;
  Dimensions& d = out.dims;
  if (d.length_m <= 0 || d.width_m <= 0) return;
  const Eigen::Vector2f a(std::cos(d.yaw_rad), std::sin(d.yaw_rad)), b(-a.y(), a.x());
  constexpr float kBand = 0.02f;      // points this close to a side are its face's candidates
  constexpr float kBelowTop = 0.02f;  // ...and this far below the surface above them (not top-face points)
  constexpr std::size_t kMinPoints = 200;
  // Sides +a, -a, +b, -b; each refined by the first side camera that sees it head-on.
  const Eigen::Vector2f normals[4] = {a, -a, b, -b};
  float half[4] = {d.length_m / 2, d.length_m / 2, d.width_m / 2, d.width_m / 2};
  const float original[4] = {half[0], half[1], half[2], half[3]};
  int camera_of[4] = {-1, -1, -1, -1};
  for (int s = 0; s < 4; ++s)
    for (int k = 0; k < geo.camera_count && camera_of[s] < 0; ++k) {
      const CameraWork& cw = ws.cams[static_cast<std::size_t>(k)];
      const Eigen::Vector2f to_cam = Eigen::Vector2f(cw.t.x(), cw.t.y()) - centre;
      if (!cw.looks_down && to_cam.norm() > 1e-3f && normals[s].dot(to_cam.normalized()) >= 0.8f) camera_of[s] = k;
    }
  // One pass over the cloud: each side's candidates (distance across the side, position along
  // it) into its quarter of the scratch buffer.
  const std::size_t quarter = ws.face_points.size() / 4;
  std::size_t count[4] = {0, 0, 0, 0};
  double range_sum[4] = {0, 0, 0, 0};
  // Per side, only the points of the camera that sees it head-on, and of a large load every
  // k-th of them (image order, so an even spatial sample): the median and the 0.2 % quantiles
  // below need thousands of points, not the 100 k a close face gives, and their selection is the
  // costliest step of the height map.
  constexpr std::size_t kSampleTarget = 24'000;
  const float* __restrict xs = cl.x.data();
  const float* __restrict ys = cl.y.data();
  const float* __restrict zs = cl.z.data();
  const std::uint8_t* __restrict flags = cl.flags.data();
  for (int s = 0; s < 4; ++s) {
    if (camera_of[s] < 0) continue;
    const auto points = ws.load_of(camera_of[s]);
    const std::size_t stride = std::max<std::size_t>(1, points.size() / kSampleTarget);
    // Plain locals in the loop (Eigen's members would be reloaded after every store).
    const float nx = normals[s].x(), ny = normals[s].y(), dcx = d.center.x(), dcy = d.center.y(), hs = half[s];
    const Eigen::Vector3f cam = ws.cams[static_cast<std::size_t>(camera_of[s])].t;
    const float camx = cam.x(), camy = cam.y(), camz = cam.z(), z_min = deck + kBelowTop;
    Eigen::Vector2f* __restrict side = ws.face_points.data() + static_cast<std::size_t>(s) * quarter;
    std::size_t m = 0;
    double range = 0;
    for (std::size_t i = *points.begin(); i < *points.end(); i += stride) {
      const float x = xs[i], y = ys[i], z = zs[i];
      const float qx = x - dcx, qy = y - dcy;
      const float across = qx * nx + qy * ny;
      if ((flags[i] & kMixed) || std::abs(across - hs) > kBand) continue;
      const float h = ws.hm_height[static_cast<std::size_t>(g.iy(y - ny * kBand)) * g.nx + g.ix(x - nx * kBand)];
      if (!(h == h) || z > h - kBelowTop || z < z_min) continue;
      if (m >= quarter) break;
      side[m++] = Eigen::Vector2f(across, qx * -ny + qy * nx);
      const float rx = x - camx, ry = y - camy, rz = z - camz;
      range += std::sqrt(rx * rx + ry * ry + rz * rz);
    }
    count[s] = m;
    range_sum[s] = range;
  }
  float extend[4] = {0, 0, 0, 0};
  for (int s = 0; s < 4; ++s) {
    if (count[s] < kMinPoints) continue;
    auto* pts = ws.face_points.data() + static_cast<std::size_t>(s) * quarter;
    auto* vals = ws.face_values.data();
    for (std::size_t k = 0; k < count[s]; ++k) vals[k] = pts[k].x();
    std::nth_element(vals, vals + count[s] / 2, vals + count[s]);
    const float face = vals[count[s] / 2];
    half[s] = face;
    // The face's two vertical edges bound the sides across it: its points' extreme positions
    // along the side (robust quantiles), plus the silhouette pixel the camera loses and half a
    // pixel at the face's range. They can only extend those sides: a face may be shorter than the
    // load, never longer.
    std::size_t e = 0;
    for (std::size_t k = 0; k < count[s]; ++k)
      if (std::abs(pts[k].x() - face) <= 0.5f * kBand) vals[e++] = pts[k].y();
    if (e < kMinPoints) continue;
    float q_lo, q_hi;
    extreme_order_statistics(vals, e, e / 500, q_lo, q_hi);
    const float fx = static_cast<float>(geo.cameras[static_cast<std::size_t>(camera_of[s])].intrinsics.fx);
    const float pad = (lost_pixels + 0.5f) * static_cast<float>(range_sum[s] / static_cast<double>(count[s])) / fx;
    // "Along" is the side's normal turned +90°: +b, -b, -a, +a for the sides +a, -a, +b, -b, so
    // its high end bounds side plus[s] and its low end side minus[s].
    constexpr int plus[4] = {2, 3, 1, 0}, minus[4] = {3, 2, 0, 1};
    extend[plus[s]] = std::max(extend[plus[s]], q_hi + pad);
    extend[minus[s]] = std::max(extend[minus[s]], -q_lo + pad);
  }
  for (int s = 0; s < 4; ++s) half[s] = std::max(half[s], extend[s]);
  const float shift_a = (half[0] - half[1]) - (original[0] - original[1]);
  const float shift_b = (half[2] - half[3]) - (original[2] - original[3]);
  const float length = half[0] + half[1], width = half[2] + half[3];
  if (length <= 0 || width <= 0) return;
  d.center += a * (shift_a / 2) + b * (shift_b / 2);
  d.length_m = std::max(length, width);
  d.width_m = std::min(length, width);
  if (width > length) d.yaw_rad = d.yaw_rad > 0 ? d.yaw_rad - 1.5707963f : d.yaw_rad + 1.5707963f;
}

// Ours: a fused top-surface height map (docs/pipeline.md). Every camera's load points fall into
// 5 mm cells whose height is the centroid of their top band; the footprint is closed over the top
// camera's sample spacing and its holes are filled (an occluded cell under a load is load, as §5
// assumes no inner holes); cells without an observation take their neighbours' height; flat
// surfaces get their median height; the sides seen head-on are placed at their faces' points
// (refine_faces). Volume = Σ cell² · (h − deck) inside the refined rectangle, with the deck
// measured, not the lowest point.
void heightmap_method(const PipelineConfig& cfg, const ArchGeometry& geo, Pipeline::Workspace& ws, float deck,
                      MethodResult& out, std::uint32_t& reasons) {
  const Grid2& g = ws.hmap;
  const Cloud& cl = ws.cloud;
  // Per cell, the centroid of the points in the top band (within kBand of the cell's highest
  // point), from every camera: the top surface as the side cameras see it obliquely and the top
  // camera head-on, without the side faces' lower points. Kept online: a point more than kBand
  // above the running maximum restarts the sum.
  constexpr float kBand = 0.02f;
  // The accumulators were written only inside the last dirty rectangle.
  for (int y = ws.hm_dirty.y0; y < ws.hm_dirty.y1; ++y) {
    const auto a = static_cast<std::ptrdiff_t>(static_cast<std::size_t>(y) * g.nx + ws.hm_dirty.x0);
    std::fill(ws.hm_cells.begin() + a, ws.hm_cells.begin() + a + (ws.hm_dirty.x1 - ws.hm_dirty.x0), Pipeline::Workspace::HmCell{});
  }
  auto* cells = ws.hm_cells.data();
  // A side camera sees the top faces at a grazing angle, so its depth noise moves their points
  // mostly sideways: beyond the far edge they would widen the footprint. Its points count only on
  // its own half of the load, where it sees the faces that bound the load head-on.
  Eigen::Vector2f centre = 0.5f * (ws.pallet_min + ws.pallet_max);
  if (!ws.pallet_found) {
    double sx = 0, sy = 0, k = 0;
    for (const std::size_t i : ws.load_all(geo.camera_count)) sx += cl.x[i], sy += cl.y[i], ++k;
    centre = k > 0 ? Eigen::Vector2f(static_cast<float>(sx / k), static_cast<float>(sy / k)) : Eigen::Vector2f::Zero();
  }
  std::array<Eigen::Vector2f, kMaxCameras> toward{};
  for (int i = 0; i < geo.camera_count; ++i) {
    const auto& cw = ws.cams[static_cast<std::size_t>(i)];
    toward[static_cast<std::size_t>(i)] =
        cw.looks_down ? Eigen::Vector2f(Eigen::Vector2f::Zero()) : Eigen::Vector2f(Eigen::Vector2f(cw.t.x(), cw.t.y()) - centre);
  }
  // The cells the load touches, so the grid work below runs on its box, not on the whole
  // working volume's footprint (a pallet covers a third of it).
  // Per camera, two passes over its load points: each point's cell, or -1 for a mixed pixel or
  // one on the far half (vectorised; clamped in floats, the cell index in floats, below 2^24:
  // SSE2 has no 32-bit min, max or multiply), into the points' spare voxel field; then the
  // accumulation, which visits the cells in the points' order.
  std::int32_t bx0 = g.nx, bx1 = -1, by0 = g.ny, by1 = -1;
  const float inv_cell = 1.0f / g.cell, gx = g.origin.x(), gy = g.origin.y(), ccx = centre.x(), ccy = centre.y();
  const float mx = static_cast<float>(g.nx - 1), my = static_cast<float>(g.ny - 1), fnx = static_cast<float>(g.nx);
  const float* __restrict xs = cl.x.data();
  const float* __restrict ys = cl.y.data();
  const float* __restrict zs = cl.z.data();
  const std::uint8_t* __restrict flags = cl.flags.data();
  std::int32_t* __restrict cell_of = ws.cloud.vox.data();
  for (int ci = 0; ci < geo.camera_count; ++ci) {
    // Per camera, so its half-plane and whether it looks down are decided once.
    const float tx = toward[static_cast<std::size_t>(ci)].x(), ty = toward[static_cast<std::size_t>(ci)].y();
    const std::int32_t down = ws.cams[static_cast<std::size_t>(ci)].looks_down ? 1 : 0;
    const std::size_t first = ws.load_begin[static_cast<std::size_t>(ci)], last = ws.load_begin[static_cast<std::size_t>(ci) + 1];
    for (std::size_t i = first; i < last; ++i) {
      const float x = xs[i], y = ys[i];
      const std::int32_t skip = ((flags[i] & kMixed) != 0) | ((x - ccx) * tx + (y - ccy) * ty < 0);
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
      const float z = zs[i];
      Pipeline::Workspace::HmCell& cell = cells[static_cast<std::size_t>(c)];
      cell.down += down;
      if (z > cell.max + kBand) {
        cell.max = z;
        cell.top_sum = z;
        cell.top_n = 1;
      } else if (z >= cell.max - kBand) {
        cell.max = std::max(cell.max, z);
        cell.top_sum += z;
        ++cell.top_n;
      }
    }
  }
  if (bx1 < 0) return;
  // Footprint closing below: radius from the top camera's sample spacing at the deck.
  float fx = 0;
  const float cam_z = top_camera_height(geo, ws, fx);
  const float spacing = fx > 0 ? (cam_z - deck) / fx : 2 * g.cell;
  // Dilating by half the sample spacing joins neighbouring samples; a gap narrower than one
  // spacing cannot be resolved by the camera anyway.
  const int radius = std::max(1, static_cast<int>(std::ceil(spacing / (2.0f * g.cell))));
  // The box, grown beyond the reach of every morphology step (a closing grows the mask by its
  // radius before it shrinks it), so its rim stays background: morphology, hole filling and
  // region growing on the box give what they give on the whole grid.
  const int pad = 2 * radius + 8;
  const int rx0 = std::max(0, bx0 - pad), rx1 = std::min(g.nx, bx1 + pad + 1);
  const int ry0 = std::max(0, by0 - pad), ry1 = std::min(g.ny, by1 + pad + 1);
  const int rw = rx1 - rx0, rh = ry1 - ry0;
  // Everything this measurement writes lies in the box (the accumulators in its unpadded core).
  ws.hm_dirty = {rx0, rx1, ry0, ry1};
  const std::size_t roi0 = static_cast<std::size_t>(ry0) * g.nx + rx0;
  auto sub = [&](std::vector<std::uint8_t>& v) { return imgproc::Mask{v.data() + roi0, rw, rh, g.nx}; };
  imgproc::Mask mask = sub(ws.hm_mask), scratch = sub(ws.hm_scratch);
  imgproc::Mask observed = sub(ws.hm_observed);
  const Eigen::Vector2f roi_origin = g.origin + Eigen::Vector2f(static_cast<float>(rx0), static_cast<float>(ry0)) * g.cell;
  std::size_t any = 0;
  // A cell is seen when the top camera has a point in it, or when it holds at least two points in
  // its top band and at least half as many as its busiest 4-neighbour: the noise fringe just
  // outside a side face holds a few per cent of the face's points, not half.
  for (int y = ry0; y < ry1; ++y)
    for (int x = rx0; x < rx1; ++x) {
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
      any += seen;
    }
  if (any == 0) return;
  // Footprint: the top camera's samples closed over its sample spacing (at the deck, the
  // sparsest), the side cameras' dense cells closed by one cell only (a wider closing would fuse
  // their noise fringe into a strip), the union opened to drop specks narrower than 3 cells, holes
  // filled (an occluded cell inside the load is load: §5's no-inner-holes assumption).
  imgproc::Mask cover = sub(ws.hm_top_cover);
  for (int y = ry0; y < ry1; ++y)
    for (int x = rx0; x < rx1; ++x) {
      const std::size_t c = static_cast<std::size_t>(y) * g.nx + x;
      ws.hm_top_cover[c] = cells[c].down > 0 && ws.hm_observed[c] != 0;  // a top-camera sample
      ws.hm_observed[c] = ws.hm_observed[c] == 1;
    }
  imgproc::close(cover, cover, radius, scratch);
  imgproc::close(observed, mask, 1, scratch);
  for (int y = 0; y < rh; ++y) {
    std::uint8_t* __restrict m = mask.row(y);
    const std::uint8_t* __restrict t = cover.row(y);
    for (int x = 0; x < rw; ++x) m[x] = m[x] | t[x];
  }
  imgproc::erode(mask, mask, 1, scratch);
  imgproc::dilate(mask, mask, 1, scratch);
  imgproc::fill_holes(mask, ws.hm_queue);
  std::size_t footprint = 0, unseen_top = 0;
  // Cells of the footprint without a height take the mean of their neighbours' (sweeps of 3x3).
  // The sweeps visit only those cells, listed once in raster order: the same order and values as
  // sweeping the whole grid (which skips every other cell), without 16 passes over it. A cell
  // leaves the list once it has a height.
  std::int32_t* todo = ws.hm_queue.data();
  std::size_t pending = 0;
  for (int y = ry0; y < ry1; ++y)
    for (int x = rx0; x < rx1; ++x) {
      const std::size_t c = static_cast<std::size_t>(y) * g.nx + x;
      if (!ws.hm_mask[c]) continue;
      ++footprint;
      if (!(ws.hm_height[c] == ws.hm_height[c])) todo[pending++] = static_cast<std::int32_t>(c);
    }
  for (int sweep = 0; sweep < 16 && pending > 0; ++sweep) {
    bool changed = false;
    std::size_t kept = 0;
    for (std::size_t t = 0; t < pending; ++t) {
      const auto c = static_cast<std::size_t>(todo[t]);
      const int x = static_cast<int>(c % static_cast<std::size_t>(g.nx)), y = static_cast<int>(c / static_cast<std::size_t>(g.nx));
      float sum = 0;
      int k = 0;
      for (int dy = -1; dy <= 1; ++dy)
        for (int dx = -1; dx <= 1; ++dx) {
          const int xx = x + dx, yy = y + dy;
          if (xx < 0 || yy < 0 || xx >= g.nx || yy >= g.ny) continue;
          const float v = ws.hm_height[static_cast<std::size_t>(yy) * g.nx + xx];
          if (v == v) sum += v, ++k;
        }
      if (k > 0) {
        ws.hm_height[c] = sum / static_cast<float>(k);
        changed = true;
        if (sweep > 1) ++unseen_top;  // far from any observation: occluded, not just between samples
      } else {
        todo[kept++] = static_cast<std::int32_t>(c);
      }
    }
    pending = kept;
    if (!changed) break;
  }
  // Surfaces: 4-connected cells whose heights differ by less than the step. Region growing with
  // the queue; each region's median height replaces its cells' values.
  // Outside the box the mask is empty, so no label there is ever read.
  for (int y = ry0; y < ry1; ++y)
    std::fill_n(ws.hm_labels.begin() + static_cast<std::ptrdiff_t>(static_cast<std::size_t>(y) * g.nx + rx0), rw, 0);
  int regions = 0;
  float top = deck;
  // Seeds in raster order over the box (outside it the mask is empty).
  for (std::size_t seed = roi0, row_end = roi0 + static_cast<std::size_t>(rw); seed < static_cast<std::size_t>(ry1 - 1) * g.nx + rx1;
       ++seed) {
    if (seed == row_end) {  // on to the next row of the box
      seed += static_cast<std::size_t>(g.nx - rw);
      row_end += static_cast<std::size_t>(g.nx);
    }
    if (!ws.hm_mask[seed] || ws.hm_labels[seed] || !(ws.hm_height[seed] == ws.hm_height[seed])) continue;
    const int label = ++regions;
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
        if (!(h == h) || std::abs(h - ws.hm_height[c]) >= cfg.heightmap_step_m) continue;
        ws.hm_labels[o] = label;
        ws.hm_queue[tail++] = static_cast<std::int32_t>(o);
      }
    }
    float level;
    if (static_cast<int>(count) >= cfg.heightmap_min_region_cells) {
      const auto first = ws.hm_values.begin(), last = first + static_cast<std::ptrdiff_t>(count);
      auto at = [&](double q) {
        auto it = first + static_cast<std::ptrdiff_t>(q * static_cast<double>(count - 1));
        std::nth_element(first, it, last);
        return *it;
      };
      const float p10 = at(0.10), p90 = at(0.90);
      if (p90 - p10 <= 2.0f * cfg.heightmap_step_m) {
        // A flat surface (a box's top): its median height for every cell.
        level = at(0.5);
        top = std::max(top, level);
        for (std::size_t k = 0; k < count; ++k) ws.hm_height[static_cast<std::size_t>(ws.hm_queue[k])] = level;
      } else {
        // A slanted or curved surface (a leaning box): keep the cells' own heights; its top is
        // a high quantile, not the median.
        top = std::max(top, at(0.99));
      }
    }
  }
  for (int y = ry0; y < ry1; ++y)
    for (int x = rx0; x < rx1; ++x) {
      const std::size_t c = static_cast<std::size_t>(y) * g.nx + x;
      if (!ws.hm_mask[c]) ws.hm_height[c] = kNaN;
    }
  if (footprint > 0 && unseen_top * 10 > footprint) reasons |= kFootprintPartlyUnseen;
  out.computed = true;
  out.dims = footprint_dimensions(mask, roi_origin, g.cell, ws);
  // The rectangle encloses whole cells; the load's edge lies anywhere in the outermost ones, half
  // a cell in on average per side.
  out.dims.length_m = std::max(0.0f, out.dims.length_m - g.cell);
  out.dims.width_m = std::max(0.0f, out.dims.width_m - g.cell);
  out.dims.height_m = top - deck;
  refine_faces(ws, geo, centre, deck, cfg.edge_lost_pixels, out);
  // Volume: Σ cell² · (h − deck) over the footprint, each cell weighted by the part of it that
  // lies inside the refined rectangle, so the sides found from the faces cut the boundary cells
  // where the faces are, not where the cells end.
  const Dimensions& d = out.dims;
  const Eigen::Vector2f a(std::cos(d.yaw_rad), std::sin(d.yaw_rad)), b(-a.y(), a.x());
  const float hl = d.length_m / 2, hw = d.width_m / 2, half_cell = g.cell / 2;
  auto overlap = [half_cell](float centre_coord, float half_extent) {
    return std::clamp((std::min(centre_coord + half_cell, half_extent) - std::max(centre_coord - half_cell, -half_extent)) /
                          (2 * half_cell), 0.0f, 1.0f);
  };
  double volume = 0;
  for (int y = ry0; y < ry1; ++y)
    for (int x = rx0; x < rx1; ++x) {
      const std::size_t c = static_cast<std::size_t>(y) * g.nx + x;
      if (!ws.hm_mask[c]) continue;
      const Eigen::Vector2f q = g.origin + Eigen::Vector2f((static_cast<float>(x) + 0.5f) * g.cell, (static_cast<float>(y) + 0.5f) * g.cell) - d.center;
      const float w = overlap(q.dot(a), hl) * overlap(q.dot(b), hw);
      volume += static_cast<double>(w) * g.cell * g.cell * std::max(0.0f, ws.hm_height[c] - deck);
    }
  out.volume_m3 = volume;
}

}  // namespace palvol
