// Step 5 of the pipeline: Euclidean cluster extraction (paper §3.2), which separates the load
// from what else survives the filters (the truck, the operator, a wall), and the gathering of
// the load's points for the volume methods.
#include "steps.hpp"

#include <algorithm>
#include <array>
#include <bit>
#include <limits>

namespace palvol {

namespace {

// The first pass over the cloud, branch-free so it vectorises: each point's voxel (linear index;
// every point is inside the working volume, which the grid covers) with the over-pallet bit, or
// -1 for points that make no voxel (removed or mixed).
constexpr int kOverPalletBit = 30;
constexpr std::int32_t kVoxelIndexMask = (1 << kOverPalletBit) - 1;
[[gnu::noinline]] void voxel_indices(const float* __restrict x, const float* __restrict y, const float* __restrict z,
                                     const std::uint8_t* __restrict flags, std::int32_t* __restrict out, std::size_t n,
                                     const VoxelGrid& vg, const PalletPose& p, float gate) {
  const float inv = 1.0f / vg.cell, ox = vg.origin.x(), oy = vg.origin.y(), oz = vg.origin.z();
  // In floats: SSE2 has neither a 32-bit integer min/max nor a 32-bit multiply. The cell numbers
  // and the linear index are integers below 2^24, which floats hold exactly.
  const auto mx = static_cast<float>(vg.nx - 1), my = static_cast<float>(vg.ny - 1), mz = static_cast<float>(vg.nz - 1);
  const auto nx = static_cast<float>(vg.nx), nxy = static_cast<float>(vg.nx) * static_cast<float>(vg.ny);
  const float pcx = p.centre.x(), pcy = p.centre.y(), ux = p.axis.x(), uy = p.axis.y(), hl = p.half_l, hw = p.half_w;
  const float gl = hl + gate, gw = hw + gate;
  for (std::size_t i = 0; i < n; ++i) {
    // Rounding can put a point on the volume's far face one cell out: clamp. Clamping before
    // truncating gives what truncating then clamping gives (the cells start at 0).
    const float fx = std::min(std::max((x[i] - ox) * inv, 0.0f), mx);
    const float fy = std::min(std::max((y[i] - oy) * inv, 0.0f), my);
    const float fz = std::min(std::max((z[i] - oz) * inv, 0.0f), mz);
    const auto ix = static_cast<float>(static_cast<std::int32_t>(fx));
    const auto iy = static_cast<float>(static_cast<std::int32_t>(fy));
    const auto iz = static_cast<float>(static_cast<std::int32_t>(fz));
    // In the pallet's frame: over its outline, and inside the gate (the outline grown by the
    // overhang allowance; beyond it nothing is goods).
    const float dx = x[i] - pcx, dy = y[i] - pcy;
    const float along = std::abs(dx * ux + dy * uy), across = std::abs(dy * ux - dx * uy);
    const std::int32_t over = (along <= hl) & (across <= hw);
    const std::int32_t outside = (along > gl) | (across > gw);
    const auto lin = static_cast<std::int32_t>(iz * nxy + iy * nx + ix);
    const std::int32_t skip = ((flags[i] & (kRemoved | kMixed)) != 0) | outside;
    out[i] = (lin | over << kOverPalletBit) | -skip;
  }
}

// Union-find: the root of voxel a's set, halving the path on the way.
inline std::int32_t find_root(VoxelGrid& vg, std::int32_t a) {
  while (vg.parent[static_cast<std::size_t>(a)] != a) {
    vg.parent[static_cast<std::size_t>(a)] = vg.parent[static_cast<std::size_t>(vg.parent[static_cast<std::size_t>(a)])];
    a = vg.parent[static_cast<std::size_t>(a)];
  }
  return a;
}

// The points into voxels of the cluster tolerance: each occupied voxel gets a slot in the books
// (its own set, its points, how many stand over the pallet, its layer); each point its voxel's
// slot in Cloud::vox. True when the books were full before the points were (those points make
// no voxel).
bool bin_points(const PipelineConfig& cfg, Pipeline::Workspace& ws) {
  Cloud& cl = ws.cloud;
  VoxelGrid& vg = ws.voxels;
  vg.count = 0;
  // Mixed (flying) ToF pixels make no voxels of their own, so they cannot bridge a gap between
  // the load and the truck; afterwards they join the voxel they fall in, if it exists. With the
  // pallet found and goods chosen by it, what stands beyond its gate makes no voxel either: the
  // truck's handle, a mast or a person touching the goods cannot join them. Without it, every
  // point counts (a gate wider than the working volume) and none is over the pallet.
  PalletPose pose = ws.pallet;
  float gate = cfg.overhang_allowance_m;
  if (!goods_by_pallet(cfg, ws)) {
    pose.half_l = pose.half_w = -1.0f;
    gate = 1e9f;
  }
  voxel_indices(cl.x.data(), cl.y.data(), cl.z.data(), cl.flags.data(), cl.vox.data(), cl.size, vg, pose, gate);
  bool overflow = false;
  for (std::size_t i = 0; i < cl.size; ++i) {
    const std::int32_t code = cl.vox[i];
    if (code < 0) continue;
    const std::size_t lin = static_cast<std::size_t>(code & kVoxelIndexMask);
    std::int32_t& s = vg.slot[lin];
    if (s < 0) {
      if (vg.count == vg.occupied.size()) {  // the books are full: this point makes no voxel
        cl.vox[i] = -1;
        overflow = true;
        continue;
      }
      const int iz = static_cast<int>(lin / (static_cast<std::size_t>(vg.nx) * vg.ny));
      s = static_cast<std::int32_t>(vg.count);
      vg.occupied[vg.count] = static_cast<std::int32_t>(lin);
      vg.parent[vg.count] = s;
      vg.points[vg.count] = 0;
      vg.over_pallet[vg.count] = 0;
      vg.z_lo[vg.count] = vg.z_hi[vg.count] = static_cast<std::int16_t>(iz);
      vg.z_over[vg.count] = -1;
      ++vg.count;
    }
    ++vg.points[static_cast<std::size_t>(s)];
    vg.over_pallet[static_cast<std::size_t>(s)] += code >> kOverPalletBit;
    if (code >> kOverPalletBit) vg.z_over[static_cast<std::size_t>(s)] = vg.z_lo[static_cast<std::size_t>(s)];
    cl.vox[i] = s;
  }
  return overflow;
}

// Each occupied voxel joined with its occupied 26-neighbours, by union-find.
void join_neighbours(VoxelGrid& vg) {
  const int sx = 1, sy = vg.nx, sz = vg.nx * vg.ny;
  // The 13 neighbours that come before a voxel in memory order (the other 13 see it): all nine
  // one layer down, three one row back, one to the left.
  struct Step {
    int dx, dy, dz, lin;
  };
  std::array<Step, 13> steps{};
  {
    int j = 0;
    for (int dz = -1; dz <= 0; ++dz)
      for (int dy = -1; dy <= 1; ++dy)
        for (int dx = -1; dx <= 1; ++dx)
          if (!(dz == 0 && (dy > 0 || (dy == 0 && dx >= 0))))
            steps[static_cast<std::size_t>(j++)] = {dx, dy, dz, dx * sx + dy * sy + dz * sz};
  }
  for (std::size_t k = 0; k < vg.count; ++k) {
    const int lin = vg.occupied[k];
    const int ix = lin % vg.nx, iy = (lin / vg.nx) % vg.ny, iz = lin / sz;
    // Away from the grid's faces no neighbour needs a bounds check.
    const bool interior = ix > 0 && iy > 0 && iz > 0 && ix + 1 < vg.nx && iy + 1 < vg.ny;
    // Union by the smaller root: a set's root is its smallest index, whatever the order of the
    // unions, so `a` stays this voxel's root after each one.
    std::int32_t a = find_root(vg, static_cast<std::int32_t>(k));
    // The occupied neighbours as a bit set first, without a branch (whether a neighbour is
    // occupied is close to a coin toss, so a branch per neighbour mispredicts often), then the
    // unions over its bits.
    std::array<std::int32_t, 13> neighbour{};
    std::uint32_t occupied = 0;
    for (std::size_t j = 0; j < steps.size(); ++j) {
      const Step& st = steps[j];
      bool inside = true;
      if (!interior) {
        const int x = ix + st.dx, y = iy + st.dy, z = iz + st.dz;
        inside = x >= 0 && y >= 0 && z >= 0 && x < vg.nx && y < vg.ny;
      }
      const std::int32_t o = inside ? vg.slot[static_cast<std::size_t>(lin + st.lin)] : -1;
      neighbour[j] = o;
      occupied |= static_cast<std::uint32_t>(o >= 0) << j;
    }
    for (; occupied != 0; occupied &= occupied - 1) {
      const std::int32_t b = find_root(vg, neighbour[static_cast<std::size_t>(std::countr_zero(occupied))]);
      if (a == b) continue;
      vg.parent[static_cast<std::size_t>(std::max(a, b))] = std::min(a, b);
      a = std::min(a, b);
    }
  }
}

// Every voxel pointed straight at its root, and each root's books the sums over its cluster
// (points, points over the pallet, the layers spanned).
void sum_clusters(VoxelGrid& vg) {
  for (std::size_t k = 0; k < vg.count; ++k) {
    const std::int32_t r = find_root(vg, static_cast<std::int32_t>(k));
    vg.parent[k] = r;
    if (r != static_cast<std::int32_t>(k)) {
      const auto rr = static_cast<std::size_t>(r);
      vg.points[rr] += vg.points[k];
      vg.over_pallet[rr] += vg.over_pallet[k];
      vg.z_lo[rr] = std::min(vg.z_lo[rr], vg.z_lo[k]);
      vg.z_hi[rr] = std::max(vg.z_hi[rr], vg.z_hi[k]);
      vg.z_over[rr] = std::max(vg.z_over[rr], vg.z_over[k]);
      vg.points[k] = 0;
      vg.over_pallet[k] = 0;
    }
  }
}

struct LoadChoice {
  int clusters = 0;                                            // clusters of substance
  std::int32_t best = -1, best_points = 0, second_points = 0;  // the largest candidate, the runner-up
  std::int32_t load_points = 0;
  bool touches_edge = false;  // a load voxel on the working volume's side or top face
};

// Which clusters are the load (VoxelGrid::is_load per voxel). The paper's load is the largest
// cluster (§3.2); ours (`by_pallet`) is every cluster of substance inside the gate that stands over the
// pallet, so gaps between stacks do not lose a stack and the truck, the operator or a wall never
// become the load however large they look.
LoadChoice choose_load(const PipelineConfig& cfg, VoxelGrid& vg, bool by_pallet, float deck) {
  const std::int32_t substantial = std::max(cfg.min_cluster_points / 10, 10);
  // Beside the largest, a cluster is load only if it is a body: enough points, and at least three
  // voxel layers tall or well above the deck (the top of a tower whose sides no camera sees is
  // one layer). A sheet of noise just above the deck cut is neither.
  const int high_layer = static_cast<int>((deck + 0.1f - vg.origin.z()) / vg.cell);
  // Over the pallet: a tenth of its points over the outline itself. All of them are inside the
  // gate, but the faces of goods that overhang lie outside the outline, and a side camera sees
  // far more of them than of the top.
  auto stands_on = [&](std::size_t r) { return vg.over_pallet[r] >= std::max(substantial, vg.points[r] / 10); };
  auto is_body = [&](std::size_t r) {
    return vg.points[r] >= cfg.min_cluster_points && (vg.z_hi[r] - vg.z_lo[r] >= 2 || vg.z_lo[r] >= high_layer) && stands_on(r);
  };
  LoadChoice c;
  for (std::size_t k = 0; k < vg.count; ++k) {
    if (vg.parent[k] != static_cast<std::int32_t>(k)) continue;
    const std::int32_t pts = vg.points[k];
    if (pts >= substantial) ++c.clusters;
    // With the paper's rule a runner-up nearly as large makes the choice ambiguous; over the
    // pallet every body is load, so there is no runner-up to worry about.
    const bool candidate = !by_pallet || (pts >= substantial && stands_on(k));
    if (!candidate) continue;
    if (pts > c.best_points) {
      c.second_points = c.best_points;
      c.best_points = pts, c.best = static_cast<std::int32_t>(k);
    } else {
      c.second_points = std::max(c.second_points, pts);
    }
  }
  const int sz = vg.nx * vg.ny;
  for (std::size_t k = 0; k < vg.count; ++k) {
    const std::int32_t r = vg.parent[k];  // every voxel points at its root (sum_clusters)
    vg.is_load[k] = c.best >= 0 && (r == c.best || (by_pallet && is_body(static_cast<std::size_t>(r))));
    if (!vg.is_load[k]) continue;
    const int lin = vg.occupied[k];
    const int ix = lin % vg.nx, iy = (lin / vg.nx) % vg.ny, iz = lin / sz;
    c.touches_edge = c.touches_edge || ix == 0 || iy == 0 || ix == vg.nx - 1 || iy == vg.ny - 1 || iz == vg.nz - 1;
  }
  for (std::size_t k = 0; k < vg.count; ++k)
    if (vg.parent[k] == static_cast<std::int32_t>(k) && vg.is_load[k]) c.load_points += vg.points[k];
  return c;
}

// Beyond the pallet's outline (within the gate) a load point higher than its cluster reaches over
// the outline is not goods: a truck's handle or a person touching the goods' overhanging face
// rises above them there; an overhanging box does not.
bool above_goods(const PipelineConfig& cfg, const Pipeline::Workspace& ws, const Cloud& cl, std::size_t i) {
  const PalletPose& p = ws.pallet;
  if (!goods_by_pallet(cfg, ws) || p.contains(cl.x[i], cl.y[i], 0.0f)) return false;
  const VoxelGrid& vg = ws.voxels;
  const std::int16_t top = vg.z_over[static_cast<std::size_t>(vg.parent[static_cast<std::size_t>(cl.vox[i])])];
  return (cl.z[i] - vg.origin.z()) / vg.cell > static_cast<float>(top + 2);
}

// Pixel `p` of an image w x h lies within two pixels of its border.
inline bool at_image_border(std::uint32_t p, std::uint32_t w, std::uint32_t h) {
  const std::uint32_t u = p % w, v = p / w;
  return u < 2 || v < 2 || u + 2 >= w || v + 2 >= h;
}

// The mixed (flying) ToF pixels join the voxel they fall in, if it is occupied (only a ToF
// camera's points can be mixed).
void assign_mixed(Pipeline::Workspace& ws) {
  Cloud& cl = ws.cloud;
  const VoxelGrid& vg = ws.voxels;
  const float inv = 1.0f / vg.cell;
  for (const CameraWork& cw : ws.cams) {
    if (!cw.mixed) continue;
    for (std::size_t i = cw.begin; i < cw.end; ++i) {
      if ((cl.flags[i] & (kRemoved | kMixed)) != kMixed) continue;
      const int ix = std::clamp(static_cast<int>((cl.x[i] - vg.origin.x()) * inv), 0, vg.nx - 1);
      const int iy = std::clamp(static_cast<int>((cl.y[i] - vg.origin.y()) * inv), 0, vg.ny - 1);
      const int iz = std::clamp(static_cast<int>((cl.z[i] - vg.origin.z()) * inv), 0, vg.nz - 1);
      cl.vox[i] = vg.slot[(static_cast<std::size_t>(iz) * vg.ny + iy) * vg.nx + ix];
    }
  }
}

}  // namespace

// §3.2 Euclidean cluster extraction. Points are binned into voxels of the cluster tolerance and
// occupied voxels are joined with their 26 neighbours by union-find: Euclidean clustering of the
// voxel-filtered cloud with tolerance √3·cell, in time linear in the points.
int cluster(const PipelineConfig& cfg, Pipeline::Workspace& ws, Measurement& out) {
  VoxelGrid& vg = ws.voxels;
  const bool by_pallet = goods_by_pallet(cfg, ws);
  const bool overflow = bin_points(cfg, ws);
  join_neighbours(vg);
  sum_clusters(vg);
  const LoadChoice c = choose_load(cfg, vg, by_pallet, out.deck_height_m);
  assign_mixed(ws);
  // Leave the grid empty for the next measurement: clear only what was set.
  for (std::size_t k = 0; k < vg.count; ++k) vg.slot[static_cast<std::size_t>(vg.occupied[k])] = -1;
  out.clusters = c.clusters;
  if (overflow) out.reasons |= kTooManyVoxels;
  if (c.best < 0) {
    out.reasons |= kNoLoad;
    return 0;
  }
  if (c.load_points < cfg.min_cluster_points) out.reasons |= kTooFewPoints;
  if (!by_pallet && c.second_points * 2 > c.best_points && c.second_points >= cfg.min_cluster_points)
    out.reasons |= kAmbiguousLoad;
  if (c.touches_edge) out.reasons |= kLoadOutOfView;
  return c.load_points;
}

// The load's points move to the front of the cloud, camera by camera (the volume methods read
// only these, a third of the cloud or less, as contiguous arrays). In place: the write position
// never passes the read position. Every other point is labelled here and not needed again.
float gather_load(const PipelineConfig& cfg, const ArchGeometry& g, Pipeline::Workspace& ws, Measurement& out) {
  Cloud& cl = ws.cloud;
  float min_dist = std::numeric_limits<float>::infinity();
  std::size_t loads = 0;
  bool only_down = true;
  for (int ci = 0; ci < g.camera_count; ++ci) only_down = only_down && ws.cams[static_cast<std::size_t>(ci)].looks_down;
  int leaving = 0;  // the most load points at one camera's image border
  for (int ci = 0; ci < g.camera_count; ++ci) {
    CameraWork& cw = ws.cams[static_cast<std::size_t>(ci)];
    auto& st = out.cameras[static_cast<std::size_t>(ci)];
    ws.load_begin[static_cast<std::size_t>(ci)] = loads;
    int pallet = 0, border = 0;
    const auto w = static_cast<std::uint32_t>(cw.width), h = static_cast<std::uint32_t>(cw.height);
    for (std::size_t i = cw.begin; i < cw.end; ++i) {
      if (cl.flags[i] & kRemoved) {
        // Removed by step 3 or 4: the pallet, unless Algorithm 1 called it a reflection.
        PixelLabel& l = cw.labels[cl.pix[i]];
        if (l != PixelLabel::Reflection) {
          l = PixelLabel::Pallet;
          ++pallet;
        }
        continue;
      }
      if (cl.vox[i] >= 0 && ws.voxels.is_load[static_cast<std::size_t>(cl.vox[i])] && !above_goods(cfg, ws, cl, i)) {
        min_dist = std::min(min_dist, cl.z[i]);
        cl.x[loads] = cl.x[i];
        cl.y[loads] = cl.y[i];
        cl.z[loads] = cl.z[i];
        cl.sigma[loads] = cl.sigma[i];
        cl.flags[loads] = static_cast<std::uint8_t>(cl.flags[i] | kLoad);
        ++loads;
        border += only_down && at_image_border(cl.pix[i], w, h);
      } else {
        cw.labels[cl.pix[i]] = PixelLabel::Clutter;
        ++st.clutter;
      }
    }
    st.load = static_cast<int>(loads - ws.load_begin[static_cast<std::size_t>(ci)]);
    st.pallet += pallet;
    leaving = std::max(leaving, border);
  }
  // With only cameras that look down, goods seen at the edge of one's image go on where no camera
  // sees them: 20 load points or more within two pixels of its border. (With a side or end camera
  // the goods' sides are seen beyond a top camera's image; the working volume's faces bound them.)
  if (only_down && leaving >= 20) out.reasons |= kLoadOutOfView;
  // Entries past the last camera repeat the total, so load_all(kMaxCameras) is every load point.
  for (std::size_t k = static_cast<std::size_t>(g.camera_count); k < ws.load_begin.size(); ++k) ws.load_begin[k] = loads;
  return min_dist;
}

}  // namespace palvol
