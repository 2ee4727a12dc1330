// Step 6a of the pipeline: the voxel method (paper §5.1, Algorithm 2).
#include "steps.hpp"

#include <algorithm>

namespace palvol {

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
  for (std::size_t i = 0; i < n; ++i) top[column[i]] = std::max(top[column[i]], static_cast<std::int16_t>(layer[i]));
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
  out.dims =
      footprint_dimensions(imgproc::ConstMask{ws.vcol_mask.data() + roi0, x1 - x0, y1 - y0, g.nx},
                           g.origin + Eigen::Vector2f(static_cast<float>(x0), static_cast<float>(y0)) * g.cell, g.cell, ws);
  out.dims.height_m = highest - min_dist;
}

}  // namespace palvol
