// Steps 1-2 of the pipeline: deprojection into the floor frame (paper §4: each camera's
// calibrated pose; §3.1: the calibrated floor plane is z = 0) and ground removal (§3.1), in one
// pass over each image. The pallet filter's colour/intensity candidates (§3.2) are flagged on
// the way, and each image column's bottom edge is tracked for the deck estimate (ours, deck.cpp).
#include "steps.hpp"

#include "palvol/base/numeric.hpp"

#include <algorithm>
#include <bit>
#include <cmath>
#include <cstring>

#if defined(__SSE2__)
#include <emmintrin.h>
#elif defined(__ARM_NEON)
#include <arm_neon.h>
#endif

namespace palvol {

namespace {

// A run of this many in-band pixels down an image column is a surface, not noise. Pixels without
// depth neither break nor extend a run (structured light drops single pixels on a face).
constexpr int kEdgeRunPixels = 5;

// The per-camera constants of deprojection's first pass, and the row buffers it fills.
struct RowPass {
  float c0x, c0y, c0z, tx, ty, tz;  // the ray's per-column step, the camera's position
  float x0, x1, y0, y1, z0, z1;     // the working volume (z0 includes the ground tolerance)
  float ground, band_top;           // the floor's tolerance, the top of the pallet band
  int width;
  const float* xn;                // (u - cx) / fx
  float *X, *Y, *Z;               // the row's points
  std::uint8_t* keep;             // 1 where the pixel's point is kept
  std::uint8_t* run;              // per column: length of the current run of band pixels
  float *edge, *edge_x, *edge_y;  // per column: the pallet's bottom edge so far, where it is
  std::int32_t* edge_v;           // ... and its image row
};
struct RowCounts {
  int valid = 0, grounded = 0, outside = 0;
};
constexpr std::uint64_t kLowBits = 0x0101010101010101u;  // bit 0 of each of eight bytes
// The first pass writes labels as byte arithmetic on these values.
static_assert(static_cast<int>(PixelLabel::NoData) == 0 && static_cast<int>(PixelLabel::Ground) == 1 &&
              static_cast<int>(PixelLabel::Outside) == 2 && static_cast<int>(PixelLabel::Load) == 6);

// §3.1 ground removal: in the floor frame z is the height above the calibrated plane, so a point
// below the tolerance is floor. On four float lanes (a lane mask) or on one float alike.
template <typename F>
[[gnu::always_inline]] inline auto is_ground(F z, float tolerance) {
  return z < tolerance;
}
// Inside the working volume (the half-open box; z0 is above the ground tolerance).
template <typename F>
[[gnu::always_inline]] inline auto in_working_volume(F x, F y, F z, float x0, float x1, float y0, float y1, float z0, float z1) {
  return (x >= x0) & (x < x1) & (y >= y0) & (y < y1) & (z >= z0) & (z < z1);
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
    return Masks{d != 0, is_ground(pz, ground), pz < band_top, in_working_volume(px, py, pz, x0, x1, y0, y1, z0, z1),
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
      const u8x16 lower = grow & reinterpret_cast<u8x16>(rb >= kEdgeRunPixels) &
                          narrow_masks(a.below_edge, b.below_edge, c.below_edge, d.below_edge);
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
    const int has = d != 0, floor = is_ground(pz, ground), band = pz < band_top;
    const int box = in_working_volume(px, py, pz, x0, x1, y0, y1, z0, z1);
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

// Ours: a ToF mixed ("flying") pixel's depth d sits strictly between two opposite neighbours a,
// b that differ by a jump. Bitwise, not short-circuit: on noisy depth each && would be a
// mispredicted branch.
[[gnu::always_inline]] inline int between(int a, int d, int b, int jump) {
  return (a != 0) & (b != 0) & (std::abs(a - b) > jump) & ((a > d) == (d > b)) & (a != d) & (d != b) &
         (std::abs(a - d) > jump / 4) & (std::abs(d - b) > jump / 4);
}
// ... across any of the four lines through interior pixel u of row v.
[[gnu::always_inline]] inline bool is_mixed(const FrameView& f, int u, int v, int jump) {
  const std::uint16_t* drow = f.depth.row(v);
  const std::uint16_t* above = f.depth.row(v - 1);
  const std::uint16_t* below = f.depth.row(v + 1);
  const int d = drow[u];
  return between(drow[u - 1], d, drow[u + 1], jump) | between(above[u], d, below[u], jump) |
         between(above[u - 1], d, below[u + 1], jump) | between(above[u + 1], d, below[u - 1], jump);
}

// The nearest and the farthest of the eight neighbours' depths, and where they are: the two
// surfaces a mixed pixel straddles.
struct Straddled {
  int near = 65535, far = 0;
  int near_u = 0, near_v = 0, far_u = 0, far_v = 0;
};
[[gnu::always_inline]] inline Straddled straddled(const FrameView& f, int u, int v) {
  Straddled s;
  for (int dv = -1; dv <= 1; ++dv) {
    const std::uint16_t* row = f.depth.row(v + dv);
    for (int du = -1; du <= 1; du += 1 + (dv == 0)) {
      const int d = row[u + du];
      if (d == 0) continue;
      if (d < s.near) s.near = d, s.near_u = u + du, s.near_v = v + dv;
      if (d > s.far) s.far = d, s.far_u = u + du, s.far_v = v + dv;
    }
  }
  return s;
}

// Two surfaces 10 cm or more apart make an edge; nearer ones are as often depth noise that the
// mixed-pixel test takes for one.
constexpr int kEdgeJumpMm = 100;

// A mixed pixel at an edge (kEdgeJumpMm), mostly on its foreground, and with no foreground again
// two pixels on towards the background (a gap of two pixels between boxes, finer than the camera
// resolves: its pixels are all mixed, and snapped to the foreground they would close it). The
// pixel returns the phase of the two surfaces' signals summed, each weighted by its share c of
// the pixel and its amplitude a (the neighbours' on either side, where the camera gives
// amplitude): for a small phase difference d = (c·a_n·d_n + (1-c)·a_f·d_f) / (c·a_n + (1-c)·a_f),
// so c > 1/2 exactly when a_f·(d_f - d) > a_n·(d - d_n). A dark background (a black pallet)
// weighs little, and the test without amplitude would take a pixel a quarter on the goods for one
// mostly on them.
bool at_edge(const FrameView& f, int u, int v, const Straddled& e) {
  const int d = f.depth.at(u, v);
  if (e.far - e.near < kEdgeJumpMm) return false;
  const float a_near = f.intensity.empty() ? 1.0f : static_cast<float>(f.intensity.at(e.near_u, e.near_v));
  const float a_far = f.intensity.empty() ? 1.0f : static_cast<float>(f.intensity.at(e.far_u, e.far_v));
  if (!(a_far * static_cast<float>(e.far - d) > a_near * static_cast<float>(d - e.near))) return false;
  const int x = u + 2 * (e.far_u - u), y = v + 2 * (e.far_v - v);
  if (x < 0 || y < 0 || x >= f.depth.width || y >= f.depth.height) return true;
  const int beyond = f.depth.at(x, y);
  return beyond == 0 || beyond - e.near > kEdgeJumpMm / 2;
}

// Step 1, ours, for a camera looking down: a mixed pixel straddles the edge of a top face. At an
// edge and mostly on the face (at_edge()), it is moved along its ray to the face's depth and
// counts for the height map (kSnapped). So the footprint ends where the pixels turn from mostly
// face to mostly background, at the edge on average; without them it would end a pixel inside it
// on every side. A weak return (amplitude below `min_amplitude`, where the camera gives it) is
// left alone: its depth noise alone spans more than an edge (the black pallet's). After the rows,
// over the camera's points [first, last): only the mixed ones cost anything.
void snap_mixed(const FrameView& f, const Eigen::Vector3f& t, std::uint16_t min_amplitude, Cloud& cl, std::size_t first,
                std::size_t last) {
  const int w = f.depth.width;
  for (std::size_t i = first; i < last; ++i) {
    if ((cl.flags[i] & (kMixed | kNoisy)) != kMixed) continue;
    const int u = static_cast<int>(cl.pix[i] % static_cast<std::uint32_t>(w)),
              v = static_cast<int>(cl.pix[i] / static_cast<std::uint32_t>(w));
    if (!f.intensity.empty() && f.intensity.at(u, v) < min_amplitude) continue;
    const Straddled e = straddled(f, u, v);
    if (!at_edge(f, u, v, e)) continue;
    const float s = static_cast<float>(e.near) / static_cast<float>(f.depth.at(u, v));
    cl.x[i] = t.x() + (cl.x[i] - t.x()) * s;
    cl.y[i] = t.y() + (cl.y[i] - t.y()) * s;
    cl.z[i] = t.z() + (cl.z[i] - t.z()) * s;
    cl.flags[i] |= kSnapped;
  }
}

// The bottom edge's row height, for the columns that have one. On a vertical face one row spans
// range / (fy · cos(depression)) of height.
void edge_row_heights(CameraWork& cw, const FrameView& f) {
  const Eigen::Vector3f c0 = cw.R.col(0), c1 = cw.R.col(1), c2 = cw.R.col(2);
  for (int u = 0; u < cw.width; ++u) {
    if (!(cw.bottom_edge[static_cast<std::size_t>(u)] == cw.bottom_edge[static_cast<std::size_t>(u)])) continue;
    const int ev = cw.bottom_v[static_cast<std::size_t>(u)];
    const Eigen::Vector3f ray = c1 * cw.yn[static_cast<std::size_t>(ev)] + c2 + c0 * cw.xn[static_cast<std::size_t>(u)];
    cw.bottom_dz[static_cast<std::size_t>(u)] = static_cast<float>(f.depth.at(u, ev)) * 0.001f * ray.squaredNorm() /
                                                (cw.fy * std::sqrt(ray.x() * ray.x() + ray.y() * ray.y()) + 1e-6f);
  }
}

// Counts into a grid of saturating 8-bit cells, held in a register while the cell repeats.
struct CellRun {
  std::uint8_t* __restrict counts;
  std::size_t last = 0;
  int run = 0;
  void add(std::size_t c) {
    if (c == last) {
      ++run;
      return;
    }
    flush();
    last = c;
    run = 1;
  }
  void flush() { counts[last] = static_cast<std::uint8_t>(std::min(255, counts[last] + run)); }
};

// Every `step`-th kept point of a row 5 cm or more above the floor counted into the floor
// occupancy that locate_pallet() searches (the floor's noise reaches a few centimetres at range;
// the pallet's bottom board is all of it that lies lower), and every `step`-th floor point into
// the floor seen (what stands there, if anything, is lower than the ground tolerance). The row
// is in cache; neighbouring points mostly share a 2 cm cell, so they are counted in a register
// until the cell changes.
void mark_occupancy(const RowPass& k, const PixelLabel* labels, const Grid2& og, int step, std::uint8_t* __restrict occ,
                    std::uint8_t* __restrict floor) {
  constexpr float kAboveFloor = 0.05f;
  const float inv = 1.0f / og.cell, ox = og.origin.x(), oy = og.origin.y();
  const float mx = static_cast<float>(og.nx - 1), my = static_cast<float>(og.ny - 1);
  auto cell = [&](int u) {
    const auto cx = static_cast<std::size_t>(std::min(std::max((k.X[u] - ox) * inv, 0.0f), mx));
    const auto cy = static_cast<std::size_t>(std::min(std::max((k.Y[u] - oy) * inv, 0.0f), my));
    return cy * static_cast<std::size_t>(og.nx) + cx;
  };
  CellRun standing{occ}, seen_floor{floor};
  for (int u = 0; u < k.width; u += step) {
    if (labels[u] == PixelLabel::Ground) {
      // Off the grid the floor says nothing about the pallet (and clamped, it would mark an edge).
      if (k.X[u] >= k.x0 && k.X[u] <= k.x1 && k.Y[u] >= k.y0 && k.Y[u] <= k.y1) seen_floor.add(cell(u));
    } else if (k.keep[u] && k.Z[u] >= kAboveFloor) {
      standing.add(cell(u));
    }
  }
  standing.flush();
  seen_floor.flush();
}

// The first pass's constants for one camera, and its row buffers.
RowPass row_pass(const PipelineConfig& cfg, CameraWork& cw) {
  const Eigen::Vector3f c0 = cw.R.col(0);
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
  return k;
}

// Steps 1-2 for one camera (§4, §3.1): depth -> floor-frame points with the camera's calibrated
// pose; floor points and points outside the working volume are dropped. The ray of pixel (u, v)
// is R·[xn(u), yn(v), 1], built from a per-row base plus a per-column step. Per row, the first
// pass (vectorised, above) labels every pixel and marks the kept ones; the second appends the
// kept points to the cloud with their pallet-candidate (§3.2 colour/intensity filters) and
// mixed-pixel flags. One instantiation per camera kind, so the per-pixel loops test neither.
template <bool kTof, bool kColor, bool kIntensity>
void deproject_rows(const PipelineConfig& cfg, CameraWork& cw, const FrameView& f, Cloud& cl, CameraStats& st, const Grid2& og,
                    std::uint8_t* occ, std::uint8_t* floor) {
  static_assert(std::endian::native == std::endian::little, "the keep bytes are read eight at a time, lowest first");
  const Eigen::Vector3f c1 = cw.R.col(1), c2 = cw.R.col(2);
  const RowPass k = row_pass(cfg, cw);
  const int dark = cfg.color_max_value;
  const auto min_intensity = static_cast<std::uint16_t>(std::clamp(cfg.intensity_min, 0, 65535));
  const int jump = static_cast<int>(cfg.flying_pixel_jump_m * 1000.0f);
  const int w = cw.width, h = cw.height;
  const float* X = k.X;
  const float* Y = k.Y;
  const float* Z = k.Z;
  const std::uint8_t* keep = k.keep;
  float* __restrict cx = cl.x.data();
  float* __restrict cy = cl.y.data();
  float* __restrict cz = cl.z.data();
  std::uint32_t* __restrict cpix = cl.pix.data();
  std::uint8_t* __restrict cflags = cl.flags.data();
  float* __restrict csigma = cl.sigma.data();
  const bool amplitude = !f.intensity.empty();  // a ToF camera's depth noise follows it
  std::size_t n = cl.size;
  RowCounts counts;
  // About 30 000 of the camera's pixels for the occupancy (a ToF camera's every one), spread over
  // its whole image.
  const int occ_step = std::max(1, w * h / 30000);
  for (int v = 0; v < h; ++v) {
    const Eigen::Vector3f base = c1 * cw.yn[static_cast<std::size_t>(v)] + c2;
    first_pass(k, v, base.x(), base.y(), base.z(), f.depth.row(v),
               reinterpret_cast<std::uint8_t*>(cw.labels.data() + static_cast<std::size_t>(v) * w), counts);
    mark_occupancy(k, cw.labels.data() + static_cast<std::size_t>(v) * w, og, occ_step, occ, floor);
    const std::uint32_t row_pix = static_cast<std::uint32_t>(v * w);
    // Pixel u's point at the cloud's write position, with its flags and the colour/intensity
    // filters' verdict (§3.2).
    auto put = [&](int u, std::uint8_t flags, float sigma) {
      if constexpr (kColor) flags |= colour_candidate(f.color.at(u, v), dark);
      if constexpr (kIntensity) flags |= intensity_candidate(f.intensity.at(u, v), min_intensity);
      csigma[n] = sigma;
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
          const bool interior = u > 0 && v > 0 && u + 1 < w && v + 1 < h;
          std::uint8_t mixed = interior && jump > 0 && is_mixed(f, u, v, jump) ? kMixed : 0;
          float sigma = 0;
          if (amplitude) {
            sigma = tof_sigma(cfg, f.intensity.at(u, v));
            // Depths spread within the pixel's own noise may be no edge: on a dark carton (σ of
            // several centimetres) neighbours differ by more than 3 cm anyway (kNoisy).
            if (mixed) {
              const Straddled s = straddled(f, u, v);
              if (s.far - s.near < noise_spread(sigma)) mixed |= kNoisy;
            }
          }
          put(u, mixed, sigma);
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
          put(u, 0, 0.0f);
          n += keep[u];
        }
      }
    }
  }
  edge_row_heights(cw, f);
  if constexpr (kTof) {
    if (cw.looks_down) snap_mixed(f, cw.t, kIntensity ? min_intensity : std::uint16_t{0}, cl, cw.begin, n);
  }
  st.valid += counts.valid;
  st.ground += counts.grounded;
  st.outside += counts.outside;
  cl.size = n;
}

void deproject_camera(const PipelineConfig& cfg, const CameraModel& model, CameraWork& cw, const FrameView& f, Cloud& cl,
                      CameraStats& st, const Grid2& og, std::uint8_t* occ, std::uint8_t* floor) {
  std::fill(cw.bottom_edge.begin(), cw.bottom_edge.end(), kNaN);
  std::fill(cw.run.begin(), cw.run.end(), std::uint8_t{0});
  cw.begin = cl.size;
  // A ToF camera's points carry their depth noise (Cloud::sigma); kMixed only with the test on.
  const bool tof = model.technology == Technology::TimeOfFlight;
  cw.mixed = tof && cfg.flying_pixel_jump_m > 0;
  const bool color = cfg.color_filter && model.has_color && !f.color.empty();
  const bool intensity = cfg.intensity_filter && model.has_intensity && !f.intensity.empty();
  // One instantiation per combination, so the per-pixel loop tests none of them.
  const int which = (tof ? 4 : 0) | (color ? 2 : 0) | (intensity ? 1 : 0);
  switch (which) {
    case 0: deproject_rows<false, false, false>(cfg, cw, f, cl, st, og, occ, floor); break;
    case 1: deproject_rows<false, false, true>(cfg, cw, f, cl, st, og, occ, floor); break;
    case 2: deproject_rows<false, true, false>(cfg, cw, f, cl, st, og, occ, floor); break;
    case 3: deproject_rows<false, true, true>(cfg, cw, f, cl, st, og, occ, floor); break;
    case 4: deproject_rows<true, false, false>(cfg, cw, f, cl, st, og, occ, floor); break;
    case 5: deproject_rows<true, false, true>(cfg, cw, f, cl, st, og, occ, floor); break;
    case 6: deproject_rows<true, true, false>(cfg, cw, f, cl, st, og, occ, floor); break;
    default: deproject_rows<true, true, true>(cfg, cw, f, cl, st, og, occ, floor); break;
  }
  cw.end = cl.size;
}

}  // namespace

void deproject(const PipelineConfig& cfg, const ArchGeometry& g, std::span<const FrameView> frames, Pipeline::Workspace& ws,
               Measurement& out) {
  std::fill(ws.occ.begin(), ws.occ.end(), std::uint8_t{0});
  std::fill(ws.floor_seen.begin(), ws.floor_seen.end(), std::uint8_t{0});
  for (int i = 0; i < g.camera_count; ++i) {
    const auto ci = static_cast<std::size_t>(i);
    CameraStats& st = out.cameras[ci];
    deproject_camera(cfg, g.cameras[ci], ws.cams[ci], frames[ci], ws.cloud, st, ws.occ_grid, ws.occ.data(), ws.floor_seen.data());
    if (st.valid < ws.cams[ci].width * ws.cams[ci].height / 100) out.reasons |= kCameraNoData;
  }
}

}  // namespace palvol
