// Step 6b of the pipeline: the method of projecting planes (paper §5.2, Algorithm 3).
#include "steps.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <functional>

namespace palvol {

namespace {

// f(i) for each load point i of the zenithal cameras (every camera that looks down, as the
// paper's Algorithm 3 reads the top view).
template <typename F>
void for_top_points(const ArchGeometry& geo, const Pipeline::Workspace& ws, F&& f) {
  for (int c = 0; c < geo.camera_count; ++c)
    if (ws.cams[static_cast<std::size_t>(c)].looks_down)
      for (const std::size_t i : ws.load_of(c)) f(i);
}

// Algorithm 3's step 2: the planes parallel to the floor in the top points. With the floor normal
// known, a horizontal plane is a peak of the height histogram, which is what a RANSAC with a
// fixed normal converges to. Their heights into `heights` (in height order, at most
// kMaxPlanes); returns how many.
int find_planes(const PipelineConfig& cfg, const ArchGeometry& geo, Pipeline::Workspace& ws,
                std::array<float, kMaxPlanes>& heights) {
  const Cloud& cl = ws.cloud;
  const float z0 = cfg.working_volume.min.z(), bin = cfg.planes_bin_m;
  auto& hist = ws.plane_hist;
  std::fill(hist.begin(), hist.end(), 0);
  const int nb = static_cast<int>(hist.size());
  for_top_points(geo, ws, [&](std::size_t i) {
    const int b = std::clamp(static_cast<int>((cl.z[i] - z0) / bin), 0, nb - 1);
    ++hist[static_cast<std::size_t>(b)];
  });
  // Peaks of the histogram summed over ± tolerance, in height order; a peak within the tolerance
  // of an earlier one replaces it when stronger (at most kMaxPlanes).
  const int half = std::max(1, static_cast<int>(std::lround(cfg.planes_tolerance_m / bin)));
  int planes = 0;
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
  return planes;
}

}  // namespace

// §5.2, Algorithm 3. Planes parallel to the floor are found in the top (zenithal) camera's load
// points (find_planes). From the highest plane down, each plane's points are projected into an
// image (and onto every plane below it), the image is closed by dilation+erosion, and its area is
// integrated by Green's theorem; V += A·(RPH − CPH) and the lowest plane adds A·(RPH − MinDist).
// The paper's Gaussian + Canny step only turns the closed mask into its outline, whose enclosed
// area is the mask's, so the area is taken from the mask.
void planes_method(const PipelineConfig& cfg, const ArchGeometry& geo, Pipeline::Workspace& ws, float min_dist,
                   MethodResult& out) {
  float fx = 0;
  const float cam_z = top_camera_height(geo, ws, fx);
  if (fx <= 0) return;  // needs a zenithal camera
  const Cloud& cl = ws.cloud;
  std::array<float, kMaxPlanes> heights{};
  const int planes = find_planes(cfg, geo, ws, heights);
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
  for_top_points(geo, ws, [&](std::size_t i) {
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
  // Steps 4-16: from the highest plane down; its points stay in the image, so each plane's area
  // includes the planes above it (step 10's projection).
  for (int p = 0; p < planes; ++p) {
    const float rph = heights[static_cast<std::size_t>(p)];
    for_top_points(geo, ws, [&](std::size_t i) {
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

}  // namespace palvol
