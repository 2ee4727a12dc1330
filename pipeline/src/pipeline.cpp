#include "palvol/pipeline/pipeline.hpp"

#include "workspace.hpp"

#include <algorithm>
#include <bit>
#include <chrono>
#include <cmath>
#include <cstring>
#include <limits>

#if defined(__SSE2__)
#include <emmintrin.h>
#elif defined(__ARM_NEON)
#include <arm_neon.h>
#endif

namespace palvol {

namespace {

using Clock = std::chrono::steady_clock;
float ms_since(Clock::time_point t0) {
  return std::chrono::duration<float, std::milli>(Clock::now() - t0).count();
}

constexpr float kNaN = std::numeric_limits<float>::quiet_NaN();

// A run of this many in-band pixels down an image column is a surface, not noise. Pixels without
// depth neither break nor extend a run (structured light drops single pixels on a face).
constexpr int kEdgeRunPixels = 5;

Grid2 make_grid(const Box3& wv, float cell) {
  Grid2 g;
  g.cell = cell;
  g.origin = Eigen::Vector2f(wv.min.x(), wv.min.y());
  g.nx = static_cast<int>(std::ceil((wv.max.x() - wv.min.x()) / cell));
  g.ny = static_cast<int>(std::ceil((wv.max.y() - wv.min.y()) / cell));
  return g;
}

}  // namespace

const char* method_name(VolumeMethod m) {
  switch (m) {
    case VolumeMethod::Voxel: return "voxel";
    case VolumeMethod::Planes: return "planes";
    case VolumeMethod::HeightMap: return "heightmap";
  }
  return "?";
}

const char* quality_text(std::uint32_t reasons, std::span<char> buf) {
  static constexpr struct {
    std::uint32_t bit;
    const char* name;
  } kNames[] = {{kNoLoad, "no-load"},
                {kTooFewPoints, "too-few-points"},
                {kLoadOutOfView, "load-out-of-view"},
                {kFootprintPartlyUnseen, "footprint-partly-unseen"},
                {kDeckNotFound, "deck-not-found"},
                {kCameraNoData, "camera-no-data"},
                {kAmbiguousLoad, "ambiguous-load"},
                {kFrameMismatch, "frame-mismatch"},
                {kTooManyVoxels, "too-many-voxels"}};
  if (buf.empty()) return "";
  std::size_t n = 0;
  buf[0] = '\0';
  for (const auto& e : kNames) {
    if (!(reasons & e.bit)) continue;
    const std::size_t len = std::strlen(e.name);
    if (n + len + 2 >= buf.size()) break;
    if (n > 0) buf[n++] = ',';
    std::memcpy(buf.data() + n, e.name, len);
    n += len;
    buf[n] = '\0';
  }
  return buf.data();
}

Pipeline::Pipeline(const ArchGeometry& g, const PipelineConfig& c) : config_(c), geometry_(g), ws_(std::make_unique<Workspace>()) {}
Pipeline::Pipeline(Pipeline&&) noexcept = default;
Pipeline& Pipeline::operator=(Pipeline&&) noexcept = default;
Pipeline::~Pipeline() = default;

Result<Pipeline> Pipeline::create(const ArchGeometry& g, const PipelineConfig& c) {
  if (g.camera_count <= 0 || g.camera_count > kMaxCameras)
    return fail("pipeline: expected 1 to " + std::to_string(kMaxCameras) + " cameras, got " + std::to_string(g.camera_count));
  const Box3& wv = c.working_volume;
  for (int i = 0; i < 3; ++i)
    if (!(wv.max[i] > wv.min[i])) return fail("pipeline: working_volume: max must exceed min on every axis");
  auto positive = [](float v) { return std::isfinite(v) && v > 0; };
  if (!positive(c.cluster_tolerance_m) || !positive(c.voxel_cell_m) || !positive(c.planes_pixel_m) ||
      !positive(c.heightmap_cell_m) || !positive(c.planes_bin_m) || !positive(c.pallet_height_m))
    return fail("pipeline: cell sizes and the pallet height must be positive");
  if (c.planes_min_points < 1 || c.min_cluster_points < 1 || c.heightmap_min_region_cells < 1)
    return fail("pipeline: planes_min_points, min_cluster_points and heightmap_min_region_cells must be at least 1");
  if (c.cluster_tolerance_m < 0.005f || c.voxel_cell_m < 0.002f || c.planes_pixel_m < 0.001f || c.heightmap_cell_m < 0.001f)
    return fail("pipeline: a cell size is below its minimum (cluster 5 mm, voxel 2 mm, pixels 1 mm)");
  Pipeline p(g, c);
  Workspace& ws = *p.ws_;
  std::size_t total_pixels = 0;
  int widest_top = 0, tallest_top = 0;
  for (int i = 0; i < g.camera_count; ++i) {
    const Intrinsics& k = g.cameras[static_cast<std::size_t>(i)].intrinsics;
    if (k.width <= 0 || k.height <= 0 || k.width > 16384 || k.height > 16384)
      return fail("pipeline: camera " + g.cameras[static_cast<std::size_t>(i)].name + ": bad image size");
    CameraWork& cw = ws.cams[static_cast<std::size_t>(i)];
    cw.width = k.width;
    cw.height = k.height;
    const std::size_t n = static_cast<std::size_t>(k.width) * k.height;
    cw.labels.assign(n, PixelLabel::NoData);
    cw.bottom_edge.assign(static_cast<std::size_t>(k.width), kNaN);
    cw.bottom_x.assign(static_cast<std::size_t>(k.width), 0.0f);
    cw.bottom_y.assign(static_cast<std::size_t>(k.width), 0.0f);
    cw.bottom_v.assign(static_cast<std::size_t>(k.width), 0);
    cw.bottom_dz.assign(static_cast<std::size_t>(k.width), 0.0f);
    cw.run.assign(static_cast<std::size_t>(k.width), 0);
    cw.row_x.resize(static_cast<std::size_t>(k.width));
    cw.row_y.resize(static_cast<std::size_t>(k.width));
    cw.row_z.resize(static_cast<std::size_t>(k.width));
    cw.row_keep.assign((static_cast<std::size_t>(k.width) + 7) / 8 * 8, 0);
    cw.xn.resize(static_cast<std::size_t>(k.width));
    cw.yn.resize(static_cast<std::size_t>(k.height));
    total_pixels += n;
    ws.deck_samples.resize(ws.deck_samples.size() + static_cast<std::size_t>(k.width));
    if (g.cameras[static_cast<std::size_t>(i)].technology == Technology::TimeOfFlight) {
      widest_top = std::max(widest_top, k.width);
      tallest_top = std::max(tallest_top, k.height);
    }
  }
  Cloud& cl = ws.cloud;
  cl.x.resize(total_pixels);
  cl.y.resize(total_pixels);
  cl.z.resize(total_pixels);
  cl.pix.resize(total_pixels);
  cl.flags.resize(total_pixels);
  cl.vox.resize(total_pixels);

  VoxelGrid& vg = ws.voxels;
  vg.cell = c.cluster_tolerance_m;
  vg.origin = wv.min;
  vg.nx = static_cast<int>(std::ceil((wv.max.x() - wv.min.x()) / vg.cell));
  vg.ny = static_cast<int>(std::ceil((wv.max.y() - wv.min.y()) / vg.cell));
  vg.nz = static_cast<int>(std::ceil((wv.max.z() - wv.min.z()) / vg.cell));
  const std::size_t nvox = static_cast<std::size_t>(vg.nx) * vg.ny * vg.nz;
  // At most 2^24 voxels: their linear indices are computed in floats (voxel_indices), exact to 2^24.
  if (nvox > (std::size_t{1} << 24))
    return fail("pipeline: working volume / cluster_tolerance_m gives " + std::to_string(nvox) +
                " voxels; at most 16777216 (a larger cluster_tolerance_m or a smaller working_volume)");
  vg.slot.assign(nvox, -1);
  if (c.max_voxels < 1024) return fail("pipeline: max_voxels must be at least 1024");
  const std::size_t max_occ = std::min({nvox, total_pixels, static_cast<std::size_t>(c.max_voxels)});
  vg.occupied.resize(max_occ);
  vg.parent.resize(max_occ);
  vg.points.resize(max_occ);
  vg.is_load.resize(max_occ);
  vg.over_pallet.resize(max_occ);
  vg.z_lo.resize(max_occ);
  vg.z_hi.resize(max_occ);

  const std::size_t tof_n = static_cast<std::size_t>(widest_top) * tallest_top;
  ws.refl_low.resize(tof_n);
  ws.refl_closed.resize(tof_n);
  ws.refl_scratch.resize(tof_n);

  ws.vcol = make_grid(wv, c.voxel_cell_m);
  ws.vcol_top.resize(ws.vcol.size());
  ws.vcol_sum.resize(ws.vcol.size());
  ws.vcol_n.resize(ws.vcol.size());
  ws.vcol_mask.resize(ws.vcol.size());

  ws.pimg = make_grid(wv, c.planes_pixel_m);
  ws.plane_hist.resize(static_cast<std::size_t>(std::ceil((wv.max.z() - wv.min.z()) / c.planes_bin_m)) + 2);
  ws.plane_mask.resize(ws.pimg.size());
  ws.plane_closed.resize(ws.pimg.size());
  ws.plane_scratch.resize(ws.pimg.size());

  ws.hmap = make_grid(wv, c.heightmap_cell_m);
  const std::size_t hn = ws.hmap.size();
  ws.hm_cells.assign(hn, Pipeline::Workspace::HmCell{});
  ws.hm_height.resize(hn);
  ws.hm_mask.resize(hn);
  ws.hm_scratch.resize(hn);
  ws.hm_observed.resize(hn);
  ws.hm_top_cover.resize(hn);
  ws.hm_labels.resize(hn);
  ws.hm_queue.resize(hn);
  ws.hm_values.resize(hn);
  ws.hm_dirty = {0, ws.hmap.nx, 0, ws.hmap.ny};
  ws.face_points.resize(4u << 16);
  ws.face_values.resize(1u << 16);

  const int tallest = std::max({ws.vcol.ny, ws.pimg.ny, ws.hmap.ny});
  ws.rect_points.resize(static_cast<std::size_t>(4 * tallest + 1));
  ws.rect_hull.resize(static_cast<std::size_t>(4 * tallest + 2));

  if (auto r = p.set_geometry(g); !r) return std::unexpected(r.error());
  return p;
}

Result<> Pipeline::set_geometry(const ArchGeometry& g) {
  if (g.camera_count != geometry_.camera_count) return fail("pipeline: the new geometry has a different number of cameras");
  const Eigen::Isometry3d floor = g.ground.floor_from_world();
  for (int i = 0; i < g.camera_count; ++i) {
    const CameraModel& m = g.cameras[static_cast<std::size_t>(i)];
    const CameraModel& old = geometry_.cameras[static_cast<std::size_t>(i)];
    if (m.intrinsics.width != old.intrinsics.width || m.intrinsics.height != old.intrinsics.height ||
        m.technology != old.technology)
      return fail("pipeline: camera " + m.name + " changed its resolution or technology");
    if (!(m.intrinsics.fx > 0) || !(m.intrinsics.fy > 0)) return fail("pipeline: camera " + m.name + ": fx, fy must be positive");
  }
  // Every camera checked: only now change anything, so a refused geometry leaves the old one whole.
  for (int i = 0; i < g.camera_count; ++i) {
    const CameraModel& m = g.cameras[static_cast<std::size_t>(i)];
    CameraWork& cw = ws_->cams[static_cast<std::size_t>(i)];
    const Eigen::Isometry3d T = floor * m.camera_to_world;
    cw.R = T.linear().cast<float>();
    cw.t = T.translation().cast<float>();
    cw.looks_down = cw.R(2, 2) < -0.9f;
    cw.fy = static_cast<float>(m.intrinsics.fy);
    for (int u = 0; u < m.intrinsics.width; ++u)
      cw.xn[static_cast<std::size_t>(u)] = static_cast<float>((u - m.intrinsics.cx) / m.intrinsics.fx);
    for (int v = 0; v < m.intrinsics.height; ++v)
      cw.yn[static_cast<std::size_t>(v)] = static_cast<float>((v - m.intrinsics.cy) / m.intrinsics.fy);
  }
  geometry_ = g;
  return {};
}

ImageView<const PixelLabel> Pipeline::labels(int camera) const {
  const CameraWork& cw = ws_->cams[static_cast<std::size_t>(camera)];
  return {cw.labels.data(), cw.width, cw.height, cw.width};
}
ImageView<const float> Pipeline::height_map() const {
  return {ws_->hm_height.data(), ws_->hmap.nx, ws_->hmap.ny, ws_->hmap.nx};
}
imgproc::ConstMask Pipeline::footprint() const { return {ws_->hm_mask.data(), ws_->hmap.nx, ws_->hmap.ny, ws_->hmap.nx}; }

namespace {

// The per-camera constants of deprojection's first pass, and the row buffers it fills.
struct RowPass {
  float c0x, c0y, c0z, tx, ty, tz;  // the ray's per-column step, the camera's position
  float x0, x1, y0, y1, z0, z1;     // the working volume (z0 includes the ground tolerance)
  float ground, band_top;           // the floor's tolerance, the top of the pallet band
  int width;
  const float* xn;                  // (u - cx) / fx
  float *X, *Y, *Z;                 // the row's points
  std::uint8_t* keep;               // 1 where the pixel's point is kept
  std::uint8_t* run;                // per column: length of the current run of band pixels
  float *edge, *edge_x, *edge_y;    // per column: the pallet's bottom edge so far, where it is
  std::int32_t* edge_v;             // ... and its image row
};
struct RowCounts {
  int valid = 0, grounded = 0, outside = 0;
};
constexpr std::uint64_t kLowBits = 0x0101010101010101u;  // bit 0 of each of eight bytes
// The first pass writes labels as byte arithmetic on these values.
static_assert(static_cast<int>(PixelLabel::NoData) == 0 && static_cast<int>(PixelLabel::Ground) == 1 &&
              static_cast<int>(PixelLabel::Outside) == 2 && static_cast<int>(PixelLabel::Load) == 6);

// §3.2 colour filter: the brightest channel at most `dark` -> a pallet candidate.
inline std::uint8_t dark_colour(Rgb8 c, int dark) {
  return static_cast<std::uint8_t>(((c.r <= dark) & (c.g <= dark) & (c.b <= dark)) * kPalletCandidate);
}

// A column's new lowest bottom-edge pixel (deprojection's first pass found it).
inline void lower_edge(const RowPass& k, int u, int v) {
  const auto uc = static_cast<std::size_t>(u);
  k.edge[uc] = k.Z[uc];
  k.edge_x[uc] = k.X[uc];
  k.edge_y[uc] = k.Y[uc];
  k.edge_v[uc] = v;
}

// Four lanes of GCC's portable vector extension: SSE2 on x86-64, NEON on aarch64.
using f32x4 = float __attribute__((vector_size(16)));
using i32x4 = std::int32_t __attribute__((vector_size(16)));
using u16x4 = std::uint16_t __attribute__((vector_size(8)));
using u8x16 = std::uint8_t __attribute__((vector_size(16)));

// Sixteen lane masks (0 or all ones, four groups of four 32-bit lanes) as sixteen byte masks.
// The compiler narrows lane by lane when left to itself.
inline u8x16 narrow_masks(i32x4 a, i32x4 b, i32x4 c, i32x4 d) {
#if defined(__SSE2__)
  // Signed saturation keeps -1 as -1 at each step.
  const __m128i ab = _mm_packs_epi32(reinterpret_cast<__m128i>(a), reinterpret_cast<__m128i>(b));
  const __m128i cd = _mm_packs_epi32(reinterpret_cast<__m128i>(c), reinterpret_cast<__m128i>(d));
  return reinterpret_cast<u8x16>(_mm_packs_epi16(ab, cd));
#elif defined(__ARM_NEON)
  const uint16x8_t ab = vcombine_u16(vmovn_u32(reinterpret_cast<uint32x4_t>(a)), vmovn_u32(reinterpret_cast<uint32x4_t>(b)));
  const uint16x8_t cd = vcombine_u16(vmovn_u32(reinterpret_cast<uint32x4_t>(c)), vmovn_u32(reinterpret_cast<uint32x4_t>(d)));
  return reinterpret_cast<u8x16>(vcombine_u8(vmovn_u16(ab), vmovn_u16(cd)));
#else
  u8x16 r;
  for (int l = 0; l < 4; ++l) {
    r[l] = static_cast<std::uint8_t>(a[l]);
    r[4 + l] = static_cast<std::uint8_t>(b[l]);
    r[8 + l] = static_cast<std::uint8_t>(c[l]);
    r[12 + l] = static_cast<std::uint8_t>(d[l]);
  }
  return r;
#endif
}

// Deprojection's first pass over one image row, sixteen pixels at a time, without a branch but
// two: sixteen pixels without depth (structured light's shadows, out of range) are labelled and
// skipped, and the rare new bottom edges are written one by one. Otherwise, in four groups of
// four float lanes, each pixel's point and whether it has depth, is on the floor, in the pallet
// band, in the working volume and below its column's bottom edge so far, as lane masks; then, on
// sixteen byte lanes at once, its label (NoData 0, Ground 1, Outside 2, provisionally Load 6),
// its keep byte, and its column's run of band pixels (ours, for the deck estimate): a pixel with
// depth on the floor or above the band ends it, a band pixel above the floor extends it (to at
// most 255), a pixel without depth does neither. Down the column the heights fall along the
// pallet's side face, so the lowest pixel of a run of kEdgeRunPixels or more is the pallet's
// bottom edge (the first such pixel at that height). The row's last width % 16 pixels go one at
// a time, with the same arithmetic.
[[gnu::noinline]] void first_pass(const RowPass& k, int v, float bx, float by, float bz, const std::uint16_t* drow,
                                  std::uint8_t* lrow, RowCounts& counts) {
  // Locals, not k's fields: the stores below could alias those, and the compiler would reload them.
  const float c0x = k.c0x, c0y = k.c0y, c0z = k.c0z, tx = k.tx, ty = k.ty, tz = k.tz;
  const float x0 = k.x0, x1 = k.x1, y0 = k.y0, y1 = k.y1, z0 = k.z0, z1 = k.z1, ground = k.ground, band_top = k.band_top;
  const float* const xn = k.xn;
  float* const X = k.X;
  float* const Y = k.Y;
  float* const Z = k.Z;
  const float* const edge = k.edge;
  std::uint8_t* const keep = k.keep;
  std::uint8_t* const run = k.run;
  const int w = k.width;
  struct Masks {
    i32x4 has, floor, band, box, below_edge;
  };
  auto group = [&](int u) {
    u16x4 d16;
    std::memcpy(&d16, drow + u, sizeof d16);
    const i32x4 d = __builtin_convertvector(d16, i32x4);
    f32x4 xv, ev;
    std::memcpy(&xv, xn + u, sizeof xv);
    std::memcpy(&ev, edge + u, sizeof ev);
    const f32x4 z = __builtin_convertvector(d, f32x4) * 0.001f;
    const f32x4 px = (bx + c0x * xv) * z + tx, py = (by + c0y * xv) * z + ty, pz = (bz + c0z * xv) * z + tz;
    std::memcpy(X + u, &px, sizeof px);
    std::memcpy(Y + u, &py, sizeof py);
    std::memcpy(Z + u, &pz, sizeof pz);
    // "Below the edge so far" is !(edge <= pz): a column without an edge yet holds NaN.
    return Masks{d != 0, pz < ground, pz < band_top, (px >= x0) & (px < x1) & (py >= y0) & (py < y1) & (pz >= z0) & (pz < z1),
                 ~(ev <= pz)};
  };
  int nv = 0, ng = 0, no = 0;
  int u = 0;
  while (u + 16 <= w) {
    // Byte-lane counters, emptied before they can overflow.
    u8x16 valid{}, grounded{}, outside{};
    for (int i = 0; i < 255 && u + 16 <= w; ++i, u += 16) {
      std::uint64_t any[4];
      std::memcpy(any, drow + u, sizeof any);
      if ((any[0] | any[1] | any[2] | any[3]) == 0) {
        std::memset(keep + u, 0, 16);
        std::memset(lrow + u, 0, 16);
        continue;
      }
      const Masks a = group(u), b = group(u + 4), c = group(u + 8), d = group(u + 12);
      const u8x16 has = narrow_masks(a.has, b.has, c.has, d.has);
      const u8x16 floor = narrow_masks(a.floor, b.floor, c.floor, d.floor);
      const u8x16 band = narrow_masks(a.band, b.band, c.band, d.band);
      const u8x16 box = narrow_masks(a.box, b.box, c.box, d.box);
      const u8x16 up = has & ~floor;  // a point above the floor
      valid += has & 1;
      grounded += has & floor & 1;
      outside += up & ~box & 1;
      const u8x16 kb = up & box & 1;
      const u8x16 lb = has & ((floor & 1) | (~floor & (2 | (box & 4))));
      const u8x16 grow = up & band;
      u8x16 rb;
      std::memcpy(&rb, run + u, sizeof rb);
      rb = (rb + (grow & reinterpret_cast<u8x16>(rb != 255) & 1)) & ~(has & (floor | ~band));
      const u8x16 lower =
          grow & reinterpret_cast<u8x16>(rb >= kEdgeRunPixels) & narrow_masks(a.below_edge, b.below_edge, c.below_edge, d.below_edge);
      std::memcpy(keep + u, &kb, sizeof kb);
      std::memcpy(lrow + u, &lb, sizeof lb);
      std::memcpy(run + u, &rb, sizeof rb);
      std::uint64_t lw[2];
      std::memcpy(lw, &lower, sizeof lw);
      for (int half = 0; half < 2; ++half)
        for (std::uint64_t bits = lw[half] & kLowBits; bits != 0; bits &= bits - 1)
          lower_edge(k, u + 8 * half + (std::countr_zero(bits) >> 3), v);
    }
    for (int l = 0; l < 16; ++l) nv += valid[l], ng += grounded[l], no += outside[l];
  }
  for (; u < w; ++u) {
    const std::int32_t d = drow[u];
    const float z = static_cast<float>(d) * 0.001f;
    const float px = (bx + c0x * xn[u]) * z + tx, py = (by + c0y * xn[u]) * z + ty, pz = (bz + c0z * xn[u]) * z + tz;
    X[u] = px;
    Y[u] = py;
    Z[u] = pz;
    const int has = d != 0, floor = pz < ground, band = pz < band_top;
    const int box = (px >= x0) & (px < x1) & (py >= y0) & (py < y1) & (pz >= z0) & (pz < z1);
    const int up = has & (floor ^ 1);
    nv += has;
    ng += has & floor;
    no += up & (box ^ 1);
    keep[u] = static_cast<std::uint8_t>(up & box);
    lrow[u] = static_cast<std::uint8_t>(!has ? 0 : floor ? 1 : box ? 6 : 2);
    if (up & band) {
      run[u] = static_cast<std::uint8_t>(run[u] + (run[u] < 255));
      if (run[u] >= kEdgeRunPixels && !(edge[u] <= pz)) lower_edge(k, u, v);
    } else if (has) {
      run[u] = 0;
    }
  }
  counts.valid += nv;
  counts.grounded += ng;
  counts.outside += no;
}

// Steps 1-2 for one camera (§4, §3.1): depth -> floor-frame points with the camera's calibrated
// pose; floor points and points outside the working volume are dropped. The ray of pixel (u, v)
// is R·[xn(u), yn(v), 1], built from a per-row base plus a per-column step. Per row, the first
// pass (vectorised, above) labels every pixel and marks the kept ones; the second appends the
// kept points to the cloud with their pallet-candidate (§3.2 colour/intensity filters) and
// mixed-pixel flags. One instantiation per camera kind, so the per-pixel loops test neither.
template <bool kTof, bool kColor, bool kIntensity>
void deproject_rows(const PipelineConfig& cfg, CameraWork& cw, const FrameView& f, Cloud& cl, CameraStats& st) {
  static_assert(std::endian::native == std::endian::little, "the keep bytes are read eight at a time, lowest first");
  const Eigen::Vector3f c0 = cw.R.col(0), c1 = cw.R.col(1), c2 = cw.R.col(2);
  const Box3& wv = cfg.working_volume;
  RowPass k{};
  k.c0x = c0.x(), k.c0y = c0.y(), k.c0z = c0.z();
  k.tx = cw.t.x(), k.ty = cw.t.y(), k.tz = cw.t.z();
  k.x0 = wv.min.x(), k.x1 = wv.max.x(), k.y0 = wv.min.y(), k.y1 = wv.max.y(), k.z1 = wv.max.z();
  // Above the ground tolerance and inside the working volume's floor is one test: the higher of
  // the two bounds.
  k.ground = cfg.ground_tolerance_m, k.z0 = std::max(k.ground, wv.min.z());
  k.band_top = cfg.deck_max_m;
  k.width = cw.width;
  k.xn = cw.xn.data();
  k.X = cw.row_x.data(), k.Y = cw.row_y.data(), k.Z = cw.row_z.data();
  k.keep = cw.row_keep.data();  // padded to whole 8-byte words, padding 0
  k.run = cw.run.data();
  k.edge = cw.bottom_edge.data(), k.edge_x = cw.bottom_x.data(), k.edge_y = cw.bottom_y.data(), k.edge_v = cw.bottom_v.data();
  const float* edge = k.edge;
  const int dark = cfg.color_max_value;
  const auto min_intensity = static_cast<std::uint16_t>(std::clamp(cfg.intensity_min, 0, 65535));
  const int jump = static_cast<int>(cfg.flying_pixel_jump_m * 1000.0f);
  const int w = cw.width, h = cw.height;
  // Mixed pixel: the depth sits strictly between two opposite neighbours that differ by a jump.
  // Bitwise, not short-circuit: on noisy depth each && would be a mispredicted branch.
  auto between = [jump](int a, int d, int b) {
    return (a != 0) & (b != 0) & (std::abs(a - b) > jump) & ((a > d) == (d > b)) & (a != d) & (d != b) &
           (std::abs(a - d) > jump / 4) & (std::abs(d - b) > jump / 4);
  };
  const float* X = k.X;
  const float* Y = k.Y;
  const float* Z = k.Z;
  const std::uint8_t* keep = k.keep;
  float* __restrict cx = cl.x.data();
  float* __restrict cy = cl.y.data();
  float* __restrict cz = cl.z.data();
  std::uint32_t* __restrict cpix = cl.pix.data();
  std::uint8_t* __restrict cflags = cl.flags.data();
  std::size_t n = cl.size;
  RowCounts counts;
  for (int v = 0; v < h; ++v) {
    const Eigen::Vector3f base = c1 * cw.yn[static_cast<std::size_t>(v)] + c2;
    const std::uint16_t* drow = f.depth.row(v);
    first_pass(k, v, base.x(), base.y(), base.z(), drow,
               reinterpret_cast<std::uint8_t*>(cw.labels.data() + static_cast<std::size_t>(v) * w), counts);
    const std::uint32_t row_pix = static_cast<std::uint32_t>(v * w);
    // Pixel u's point at the cloud's write position, with its flags and the colour/intensity
    // filters' verdict (§3.2).
    auto put = [&](int u, std::uint8_t flags) {
      if constexpr (kColor) flags |= dark_colour(f.color.at(u, v), dark);
      if constexpr (kIntensity) flags |= static_cast<std::uint8_t>((f.intensity.at(u, v) < min_intensity) * kPalletCandidate);
      cx[n] = X[u];
      cy[n] = Y[u];
      cz[n] = Z[u];
      cpix[n] = row_pix + static_cast<std::uint32_t>(u);
      cflags[n] = flags;
    };
    for (int u0 = 0; u0 < w; u0 += 8) {
      std::uint64_t word;
      std::memcpy(&word, keep + u0, sizeof word);
      if (word == 0) continue;
      if constexpr (kTof) {
        // A ToF camera's kept pixels one at a time: they are few, and the mixed-pixel test is
        // the costly part.
        for (std::uint64_t kept = word; kept != 0; kept &= kept - 1) {
          const int u = u0 + (std::countr_zero(kept) >> 3);
          std::uint8_t flags = 0;
          if (u > 0 && v > 0 && u + 1 < w && v + 1 < h) {
            const int d = drow[u];
            const std::uint16_t* above = f.depth.row(v - 1);
            const std::uint16_t* below = f.depth.row(v + 1);
            if (between(drow[u - 1], d, drow[u + 1]) | between(above[u], d, below[u]) |
                between(above[u - 1], d, below[u + 1]) | between(above[u + 1], d, below[u - 1]))
              flags = kMixed;
          }
          put(u, flags);
          ++n;
        }
      } else {
        // A structured-light camera's: all eight pixels written, the kept ones kept. No branch
        // per pixel: whether a pixel is kept changes at every ragged edge of the load, and the
        // mispredictions cost more than the stores (the write position never passes the pixel,
        // so the cloud has room).
        const int count = std::min(8, w - u0);
        for (int b = 0; b < count; ++b) {
          const int u = u0 + b;
          put(u, 0);
          n += keep[u];
        }
      }
    }
  }
  // The bottom edge's row height, for the columns that have one. On a vertical face one row
  // spans range / (fy · cos(depression)) of height.
  for (int u = 0; u < w; ++u) {
    if (!(edge[u] == edge[u])) continue;
    const int ev = cw.bottom_v[static_cast<std::size_t>(u)];
    const Eigen::Vector3f ray = c1 * cw.yn[static_cast<std::size_t>(ev)] + c2 + c0 * k.xn[u];
    cw.bottom_dz[static_cast<std::size_t>(u)] = static_cast<float>(f.depth.at(u, ev)) * 0.001f * ray.squaredNorm() /
                                                (cw.fy * std::sqrt(ray.x() * ray.x() + ray.y() * ray.y()) + 1e-6f);
  }
  st.valid += counts.valid;
  st.ground += counts.grounded;
  st.outside += counts.outside;
  cl.size = n;
}

// Step 3 on a structured-light camera's points: below the deck cut, widened by three of Nguyen's
// σz at the point's depth (the pallet's noise must not become load), or a colour/intensity
// candidate -> removed. Branch-free over plain arrays, so it vectorises.
[[gnu::noinline]] void cut_deck_structured_light(const float* __restrict x, const float* __restrict y,
                                                 const float* __restrict z, std::uint8_t* __restrict flags, std::size_t n,
                                                 const Eigen::Vector3f& origin, const Eigen::Vector3f& axis, float cut,
                                                 bool height_filter, std::uint8_t drop_candidates) {
  const float ox = origin.x(), oy = origin.y(), oz = origin.z(), ax = axis.x(), ay = axis.y(), az = axis.z();
  const std::uint8_t filter = height_filter ? 1 : 0;
  for (std::size_t i = 0; i < n; ++i) {
    const float depth = (x[i] - ox) * ax + (y[i] - oy) * ay + (z[i] - oz) * az;
    const float widen = 3.0f * (0.0012f + 0.0019f * (depth - 0.4f) * (depth - 0.4f));
    const std::uint8_t below = filter & static_cast<std::uint8_t>(z[i] < cut + widen);
    const std::uint8_t candidate = static_cast<std::uint8_t>((flags[i] & drop_candidates) != 0);
    flags[i] = static_cast<std::uint8_t>(flags[i] | ((below | candidate) * kRemoved));
  }
}

void deproject_camera(const PipelineConfig& cfg, const CameraModel& model, CameraWork& cw,
                      const FrameView& f, Cloud& cl, CameraStats& st) {
  std::fill(cw.bottom_edge.begin(), cw.bottom_edge.end(), kNaN);
  std::fill(cw.run.begin(), cw.run.end(), std::uint8_t{0});
  cw.begin = cl.size;
  cw.mixed = model.technology == Technology::TimeOfFlight && cfg.flying_pixel_jump_m > 0;
  const bool color = cfg.color_filter && model.has_color && !f.color.empty();
  const bool intensity = cfg.intensity_filter && model.has_intensity && !f.intensity.empty();
  const bool tof = model.technology == Technology::TimeOfFlight && cfg.flying_pixel_jump_m > 0;
  // One instantiation per combination, so the per-pixel loop tests none of them.
  const int which = (tof ? 4 : 0) | (color ? 2 : 0) | (intensity ? 1 : 0);
  switch (which) {
    case 0: deproject_rows<false, false, false>(cfg, cw, f, cl, st); break;
    case 1: deproject_rows<false, false, true>(cfg, cw, f, cl, st); break;
    case 2: deproject_rows<false, true, false>(cfg, cw, f, cl, st); break;
    case 3: deproject_rows<false, true, true>(cfg, cw, f, cl, st); break;
    case 4: deproject_rows<true, false, false>(cfg, cw, f, cl, st); break;
    case 5: deproject_rows<true, false, true>(cfg, cw, f, cl, st); break;
    case 6: deproject_rows<true, true, false>(cfg, cw, f, cl, st); break;
    default: deproject_rows<true, true, true>(cfg, cw, f, cl, st); break;
  }
  cw.end = cl.size;
}

// Deck height (ours): the pallet's bottom edge seen by the side cameras, plus the pallet's
// height. The paper uses a fixed mean pallet height for its plain camera (§3.2) because the
// truck lifts the pallet by a varying amount; the edge measures that lift on every pass.
bool estimate_deck(const PipelineConfig& cfg, const ArchGeometry& g, Pipeline::Workspace& ws, float& deck) {
  ws.pallet_found = false;
  std::size_t n = 0;
  for (int i = 0; i < g.camera_count; ++i) {
    const CameraWork& cw = ws.cams[static_cast<std::size_t>(i)];
    if (cw.looks_down) continue;
    for (std::size_t u = 0; u < cw.bottom_edge.size(); ++u)
      if (cw.bottom_edge[u] == cw.bottom_edge[u]) {
        ws.deck_samples[n++] = cw.bottom_edge[u];
      }
  }
  constexpr std::size_t kMinColumns = 40;
  if (n < kMinColumns) return false;
  // The mode of the columns' edges, in 5 mm bins: columns through the pallet agree; wheels,
  // legs and noise scatter.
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
  const float centre = lo + (static_cast<float>(best) + 0.5f) * kBin;
  // Per side camera, the longest stretch of neighbouring columns on the mode is the pallet's side
  // face (the truck's chassis, at a similar height, is a separate stretch beyond a gap); those
  // columns give the deck height and the pallet's extent.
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
  if (bottom < lo) bottom = 0.0f;
  deck = bottom + cfg.pallet_height_m;
  // A deck out of the plausible range is not the pallet: neither it nor its extent is used.
  ws.pallet_found = deck >= cfg.deck_min_m && deck <= cfg.deck_max_m;
  return ws.pallet_found;
}

// §3.3, Algorithm 1. Works on the ToF image: the pallet's (low-intensity) pixels are closed by
// dilation+erosion so the reflection's hole fills (step 2); kept pixels inside the closed
// pallet region (step 3) that are near the image centre and at the pallet's height (step 4) are
// the reflection.
void reflection_filter(const PipelineConfig& cfg, CameraWork& cw, Pipeline::Workspace& ws, Cloud& cl,
                       CameraStats& st) {
  const int w = cw.width, h = cw.height;
  const std::size_t n = static_cast<std::size_t>(w) * h;
  std::uint8_t* low = ws.refl_low.data();
  std::fill(low, low + n, std::uint8_t{0});
  double pallet_sum = 0;
  int pallet_n = 0;
  for (std::size_t i = cw.begin; i < cw.end; ++i) {
    if (!(cl.flags[i] & kPalletCandidate)) continue;
    low[cl.pix[i]] = 1;
    pallet_sum += cl.z[i];
    ++pallet_n;
  }
  if (pallet_n == 0) return;  // no dark pallet in view: nothing can reflect
  const float pallet_z = static_cast<float>(pallet_sum / pallet_n);
  imgproc::close({low, w, h, w}, {ws.refl_closed.data(), w, h, w}, cfg.reflection_closing_px, {ws.refl_scratch.data(), w, h, w});
  const float cx = 0.5f * static_cast<float>(w - 1), cy = 0.5f * static_cast<float>(h - 1);
  const float r2 = cfg.reflection_centre_fraction * cfg.reflection_centre_fraction * (cx * cx + cy * cy);
  for (std::size_t i = cw.begin; i < cw.end; ++i) {
    if (cl.flags[i] & (kPalletCandidate | kRemoved)) continue;
    const std::uint32_t p = cl.pix[i];
    if (!ws.refl_closed[p]) continue;
    const float du = static_cast<float>(p % static_cast<std::uint32_t>(w)) - cx;
    const float dv = static_cast<float>(p / static_cast<std::uint32_t>(w)) - cy;
    if (du * du + dv * dv > r2 || cl.z[i] > pallet_z + cfg.reflection_height_m) continue;
    cl.flags[i] |= kRemoved;
    cw.labels[p] = PixelLabel::Reflection;
    ++st.reflection;
  }
}

// Step 5's first pass over the cloud, branch-free so it vectorises: each point's voxel (linear
// index; every point is inside the working volume, which the grid covers) with the over-pallet
// bit, or -1 for points that make no voxel (removed or mixed).
constexpr int kOverPalletBit = 30;
constexpr std::int32_t kVoxelIndexMask = (1 << kOverPalletBit) - 1;
[[gnu::noinline]] void voxel_indices(const float* __restrict x, const float* __restrict y, const float* __restrict z,
                                     const std::uint8_t* __restrict flags, std::int32_t* __restrict out, std::size_t n,
                                     const VoxelGrid& vg, Eigen::Vector2f pmin, Eigen::Vector2f pmax) {
  const float inv = 1.0f / vg.cell, ox = vg.origin.x(), oy = vg.origin.y(), oz = vg.origin.z();
  // In floats: SSE2 has neither a 32-bit integer min/max nor a 32-bit multiply. The cell numbers
  // and the linear index are integers below 2^24, which floats hold exactly.
  const auto mx = static_cast<float>(vg.nx - 1), my = static_cast<float>(vg.ny - 1), mz = static_cast<float>(vg.nz - 1);
  const auto nx = static_cast<float>(vg.nx), nxy = static_cast<float>(vg.nx) * static_cast<float>(vg.ny);
  const float ax = pmin.x(), ay = pmin.y(), bx = pmax.x(), by = pmax.y();
  for (std::size_t i = 0; i < n; ++i) {
    // Rounding can put a point on the volume's far face one cell out: clamp. Clamping before
    // truncating gives what truncating then clamping gives (the cells start at 0).
    const float fx = std::min(std::max((x[i] - ox) * inv, 0.0f), mx);
    const float fy = std::min(std::max((y[i] - oy) * inv, 0.0f), my);
    const float fz = std::min(std::max((z[i] - oz) * inv, 0.0f), mz);
    const auto ix = static_cast<float>(static_cast<std::int32_t>(fx));
    const auto iy = static_cast<float>(static_cast<std::int32_t>(fy));
    const auto iz = static_cast<float>(static_cast<std::int32_t>(fz));
    const std::int32_t over = (x[i] >= ax) & (x[i] <= bx) & (y[i] >= ay) & (y[i] <= by);
    const auto lin = static_cast<std::int32_t>(iz * nxy + iy * nx + ix);
    const std::int32_t skip = (flags[i] & (kRemoved | kMixed)) != 0;
    out[i] = (lin | over << kOverPalletBit) | -skip;
  }
}

// §3.2 Euclidean cluster extraction. Points are binned into voxels of the cluster tolerance and
// occupied voxels are joined with their 26 neighbours by union-find: Euclidean clustering of the
// voxel-filtered cloud with tolerance √3·cell, in time linear in the points.
int cluster(const PipelineConfig& cfg, Pipeline::Workspace& ws, Measurement& out) {
  Cloud& cl = ws.cloud;
  VoxelGrid& vg = ws.voxels;
  vg.count = 0;
  const float inv = 1.0f / vg.cell;
  const Eigen::Vector2f pmin = ws.pallet_min - Eigen::Vector2f::Constant(cfg.pallet_overhang_m);
  const Eigen::Vector2f pmax = ws.pallet_max + Eigen::Vector2f::Constant(cfg.pallet_overhang_m);
  const bool by_pallet = ws.pallet_found && !cfg.load_is_largest_cluster;
  // Mixed (flying) ToF pixels make no voxels of their own, so they cannot bridge a gap between
  // the load and the truck; afterwards they join the voxel they fall in, if it exists.
  voxel_indices(cl.x.data(), cl.y.data(), cl.z.data(), cl.flags.data(), cl.vox.data(), cl.size, vg, pmin, pmax);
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
      ++vg.count;
    }
    ++vg.points[static_cast<std::size_t>(s)];
    vg.over_pallet[static_cast<std::size_t>(s)] += code >> kOverPalletBit;
    cl.vox[i] = s;
  }
  auto find = [&](std::int32_t a) {
    while (vg.parent[static_cast<std::size_t>(a)] != a) {
      vg.parent[static_cast<std::size_t>(a)] = vg.parent[static_cast<std::size_t>(vg.parent[static_cast<std::size_t>(a)])];
      a = vg.parent[static_cast<std::size_t>(a)];
    }
    return a;
  };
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
          if (!(dz == 0 && (dy > 0 || (dy == 0 && dx >= 0)))) steps[static_cast<std::size_t>(j++)] = {dx, dy, dz, dx * sx + dy * sy + dz * sz};
  }
  for (std::size_t k = 0; k < vg.count; ++k) {
    const int lin = vg.occupied[k];
    const int ix = lin % vg.nx, iy = (lin / vg.nx) % vg.ny, iz = lin / sz;
    // Away from the grid's faces no neighbour needs a bounds check.
    const bool interior = ix > 0 && iy > 0 && iz > 0 && ix + 1 < vg.nx && iy + 1 < vg.ny;
    // Union by the smaller root: a set's root is its smallest index, whatever the order of the
    // unions, so `a` stays this voxel's root after each one.
    std::int32_t a = find(static_cast<std::int32_t>(k));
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
      const std::int32_t b = find(neighbour[static_cast<std::size_t>(std::countr_zero(occupied))]);
      if (a == b) continue;
      vg.parent[static_cast<std::size_t>(std::max(a, b))] = std::min(a, b);
      a = std::min(a, b);
    }
  }
  // Points per root. The paper's load is the largest cluster (§3.2); ours is every cluster of
  // substance that stands mostly over the pallet, so gaps between stacks do not lose a stack and
  // the truck, the operator or a wall never become the load however large they look.
  for (std::size_t k = 0; k < vg.count; ++k) {
    const std::int32_t r = find(static_cast<std::int32_t>(k));
    vg.parent[k] = r;  // from here on every voxel points straight at its root
    if (r != static_cast<std::int32_t>(k)) {
      const auto rr = static_cast<std::size_t>(r);
      vg.points[rr] += vg.points[k];
      vg.over_pallet[rr] += vg.over_pallet[k];
      vg.z_lo[rr] = std::min(vg.z_lo[rr], vg.z_lo[k]);
      vg.z_hi[rr] = std::max(vg.z_hi[rr], vg.z_hi[k]);
      vg.points[k] = 0;
      vg.over_pallet[k] = 0;
    }
  }
  const std::int32_t substantial = std::max(cfg.min_cluster_points / 10, 10);
  // Beside the largest, a cluster is load only if it is a body: enough points and at least three
  // voxel layers tall. A sheet of noise just above the deck cut is neither.
  auto is_body = [&](std::size_t r) {
    return vg.points[r] >= cfg.min_cluster_points && vg.z_hi[r] - vg.z_lo[r] >= 2 && 2 * vg.over_pallet[r] > vg.points[r];
  };
  int clusters = 0;
  std::int32_t best = -1, best_points = 0, second_points = 0, load_points = 0;
  for (std::size_t k = 0; k < vg.count; ++k) {
    if (vg.parent[k] != static_cast<std::int32_t>(k)) continue;
    const std::int32_t pts = vg.points[k];
    if (pts >= substantial) ++clusters;
    // With the paper's rule a runner-up nearly as large makes the choice ambiguous; over the
    // pallet every body is load, so there is no runner-up to worry about.
    const bool candidate = !by_pallet || (pts >= substantial && 2 * vg.over_pallet[k] > pts);
    if (!candidate) continue;
    if (pts > best_points) {
      second_points = best_points;
      best_points = pts, best = static_cast<std::int32_t>(k);
    } else {
      second_points = std::max(second_points, pts);
    }
  }
  bool touches_edge = false;
  for (std::size_t k = 0; k < vg.count; ++k) {
    const std::int32_t r = vg.parent[k];  // every voxel points at its root since the pass above
    vg.is_load[k] = best >= 0 && (r == best || (by_pallet && is_body(static_cast<std::size_t>(r))));
    if (!vg.is_load[k]) continue;
    const int lin = vg.occupied[k];
    const int ix = lin % vg.nx, iy = (lin / vg.nx) % vg.ny, iz = lin / sz;
    touches_edge = touches_edge || ix == 0 || iy == 0 || ix == vg.nx - 1 || iy == vg.ny - 1 || iz == vg.nz - 1;
  }
  for (std::size_t k = 0; k < vg.count; ++k)
    if (vg.parent[k] == static_cast<std::int32_t>(k) && vg.is_load[k]) load_points += vg.points[k];
  // Only a ToF camera's points can be mixed.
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
  // Leave the grid empty for the next measurement: clear only what was set.
  for (std::size_t k = 0; k < vg.count; ++k) vg.slot[static_cast<std::size_t>(vg.occupied[k])] = -1;
  out.clusters = clusters;
  if (overflow) out.reasons |= kTooManyVoxels;
  if (best < 0) {
    out.reasons |= kNoLoad;
    return 0;
  }
  if (load_points < cfg.min_cluster_points) out.reasons |= kTooFewPoints;
  if (!by_pallet && second_points * 2 > best_points && second_points >= cfg.min_cluster_points) out.reasons |= kAmbiguousLoad;
  if (touches_edge) out.reasons |= kLoadOutOfView;
  return load_points;
}

}  // namespace

void Pipeline::measure(std::span<const FrameView> frames, MethodMask methods, Measurement& out) {
  const auto t0 = Clock::now();
  out = Measurement{};
  out.camera_count = geometry_.camera_count;
  Workspace& ws = *ws_;
  // The report views must never show a previous load: the height map starts empty.
  // Only where the last measurements wrote: the rest is still empty.
  for (int y = ws.hm_dirty.y0; y < ws.hm_dirty.y1; ++y) {
    const std::size_t row = static_cast<std::size_t>(y) * ws.hmap.nx;
    std::fill(ws.hm_height.begin() + static_cast<std::ptrdiff_t>(row + ws.hm_dirty.x0),
              ws.hm_height.begin() + static_cast<std::ptrdiff_t>(row + ws.hm_dirty.x1), kNaN);
    std::fill(ws.hm_mask.begin() + static_cast<std::ptrdiff_t>(row + ws.hm_dirty.x0),
              ws.hm_mask.begin() + static_cast<std::ptrdiff_t>(row + ws.hm_dirty.x1), std::uint8_t{0});
  }
  Cloud& cl = ws.cloud;
  cl.size = 0;
  ws.load_begin.fill(0);
  if (static_cast<int>(frames.size()) != geometry_.camera_count) {
    out.reasons |= kFrameMismatch;
    return;
  }
  for (int i = 0; i < geometry_.camera_count; ++i) {
    const FrameView& f = frames[static_cast<std::size_t>(i)];
    const CameraWork& cw = ws.cams[static_cast<std::size_t>(i)];
    if (f.depth.width != cw.width || f.depth.height != cw.height || f.depth.data == nullptr ||
        (!f.color.empty() && (f.color.width != cw.width || f.color.height != cw.height)) ||
        (!f.intensity.empty() && (f.intensity.width != cw.width || f.intensity.height != cw.height))) {
      out.reasons |= kFrameMismatch;
      return;
    }
  }

  // Steps 1-2.
  for (int i = 0; i < geometry_.camera_count; ++i) {
    auto& st = out.cameras[static_cast<std::size_t>(i)];
    deproject_camera(config_, geometry_.cameras[static_cast<std::size_t>(i)], ws.cams[static_cast<std::size_t>(i)],
                     frames[static_cast<std::size_t>(i)], cl, st);
    if (st.valid < ws.cams[static_cast<std::size_t>(i)].width * ws.cams[static_cast<std::size_t>(i)].height / 100)
      out.reasons |= kCameraNoData;
  }
  auto t1 = Clock::now();
  out.times.deproject_ms = std::chrono::duration<float, std::milli>(t1 - t0).count();

  // Step 3: deck estimate, then the paper's colour/intensity filters and the height filter.
  float deck = config_.deck_fallback_m;
  out.deck_estimated = config_.estimate_deck && estimate_deck(config_, geometry_, ws, deck);
  if (!out.deck_estimated) {
    deck = config_.deck_fallback_m;
    out.reasons |= kDeckNotFound;
  }
  out.deck_height_m = deck;
  const float cut = deck + config_.deck_margin_m;
  // Per camera over its own points, so what depends on the camera is decided once.
  for (int ci = 0; ci < geometry_.camera_count; ++ci) {
    const CameraModel& m = geometry_.cameras[static_cast<std::size_t>(ci)];
    CameraWork& cw = ws.cams[static_cast<std::size_t>(ci)];
    const FrameView& f = frames[static_cast<std::size_t>(ci)];
    const bool plain = !m.has_color && !m.has_intensity;  // §3.2: the camera with neither gets the height filter
    const bool tof = m.technology == Technology::TimeOfFlight;
    if (!plain && !config_.deck_filter && tof) continue;  // nothing to decide before Algorithm 1
    const bool height_filter = plain || config_.deck_filter;
    // Colour/intensity candidates are removed here except on the ToF camera, whose dark pixels
    // Algorithm 1 needs first.
    const std::uint8_t drop_candidates = tof ? 0 : kPalletCandidate;
    float* __restrict z = cl.z.data();
    std::uint8_t* __restrict flags = cl.flags.data();
    if (!tof) {
      // A structured-light camera's deck points scatter by its depth noise: widen the cut by three
      // of Nguyen's σz at the point's depth (the pallet's noise must not become load).
      cut_deck_structured_light(cl.x.data() + cw.begin, cl.y.data() + cw.begin, z + cw.begin, flags + cw.begin,
                                cw.end - cw.begin, cw.t, cw.R.col(2), cut, height_filter, drop_candidates);
    } else {
      // A ToF camera's noise follows its amplitude, which it reports per pixel.
      const bool amplitude = m.has_intensity && !f.intensity.empty();
      const auto w = static_cast<std::uint32_t>(cw.width);
      for (std::size_t i = cw.begin; i < cw.end; ++i) {
        float widen = 0;
        if (amplitude) {
          const float a = std::max<float>(1.0f, f.intensity.at(static_cast<int>(cl.pix[i] % w), static_cast<int>(cl.pix[i] / w)));
          widen = std::min(0.3f, 3.0f * config_.tof_noise_ref_m * config_.tof_noise_ref_amplitude / a);
        }
        if (height_filter && z[i] < cut + widen) flags[i] |= kRemoved;
      }
    }
  }
  auto t2 = Clock::now();
  out.times.pallet_ms = std::chrono::duration<float, std::milli>(t2 - t1).count();

  // Step 4: the reflection filter on each ToF camera, then its dark pixels go too. What is
  // removed by now is the pallet, unless Algorithm 1 called it a reflection.
  for (int ci = 0; ci < geometry_.camera_count; ++ci) {
    const CameraModel& m = geometry_.cameras[static_cast<std::size_t>(ci)];
    CameraWork& cw = ws.cams[static_cast<std::size_t>(ci)];
    auto& st = out.cameras[static_cast<std::size_t>(ci)];
    if (m.technology == Technology::TimeOfFlight) {
      if (config_.reflection_filter && m.has_intensity) reflection_filter(config_, cw, ws, cl, st);
      for (std::size_t i = cw.begin; i < cw.end; ++i)
        if (cl.flags[i] & kPalletCandidate) cl.flags[i] |= kRemoved;
    }
  }
  auto t3 = Clock::now();
  out.times.reflection_ms = std::chrono::duration<float, std::milli>(t3 - t2).count();

  // Step 5.
  out.load_points = cluster(config_, ws, out);
  // The load's points move to the front of the cloud, camera by camera (the volume methods read
  // only these, a third of the cloud or less, as contiguous arrays). In place: the write position
  // never passes the read position. Every other point is labelled here and not needed again.
  float min_dist = std::numeric_limits<float>::infinity();
  std::size_t loads = 0;
  for (int ci = 0; ci < geometry_.camera_count; ++ci) {
    CameraWork& cw = ws.cams[static_cast<std::size_t>(ci)];
    auto& st = out.cameras[static_cast<std::size_t>(ci)];
    ws.load_begin[static_cast<std::size_t>(ci)] = loads;
    int pallet = 0;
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
      if (cl.vox[i] >= 0 && ws.voxels.is_load[static_cast<std::size_t>(cl.vox[i])]) {
        min_dist = std::min(min_dist, cl.z[i]);
        cl.x[loads] = cl.x[i];
        cl.y[loads] = cl.y[i];
        cl.z[loads] = cl.z[i];
        cl.flags[loads] = static_cast<std::uint8_t>(cl.flags[i] | kLoad);
        ++loads;
      } else {
        cw.labels[cl.pix[i]] = PixelLabel::Clutter;
        ++st.clutter;
      }
    }
    st.load = static_cast<int>(loads - ws.load_begin[static_cast<std::size_t>(ci)]);
    st.pallet += pallet;
  }
  // Entries past the last camera repeat the total, so load_all(kMaxCameras) is every load point.
  for (std::size_t k = static_cast<std::size_t>(geometry_.camera_count); k < ws.load_begin.size(); ++k) ws.load_begin[k] = loads;
  auto t4 = Clock::now();
  out.times.cluster_ms = std::chrono::duration<float, std::milli>(t4 - t3).count();

  // Step 6. MinDist of Algorithms 2 and 3 is "the face of the pallet where the merchandise is
  // stacked", which the paper finds as the lowest remaining point; with the deck measured we take
  // the deck itself, since the noise-aware cut leaves the lowest point 2-3 cm above it.
  const float base = out.deck_estimated ? deck : min_dist;
  if (!(out.reasons & kNoLoad)) {
    if (methods & method_bit(VolumeMethod::Voxel)) {
      const auto s = Clock::now();
      voxel_method(config_, ws, base, out.methods[0]);
      out.methods[0].time_ms = ms_since(s);
    }
    if (methods & method_bit(VolumeMethod::Planes)) {
      const auto s = Clock::now();
      planes_method(config_, geometry_, ws, base, out.methods[1]);
      out.methods[1].time_ms = ms_since(s);
    }
    if (methods & method_bit(VolumeMethod::HeightMap)) {
      const auto s = Clock::now();
      heightmap_method(config_, geometry_, ws, deck, out.methods[2], out.reasons);
      out.methods[2].time_ms = ms_since(s);
    }
  }
  for (int m = kMethodCount - 1; m >= 0; --m)
    if (out.methods[static_cast<std::size_t>(m)].computed) {
      out.best = static_cast<VolumeMethod>(m);
      break;
    }
  const auto t5 = Clock::now();
  out.times.volume_ms = std::chrono::duration<float, std::milli>(t5 - t4).count();
  out.times.total_ms = std::chrono::duration<float, std::milli>(t5 - t0).count();
}

}  // namespace palvol
