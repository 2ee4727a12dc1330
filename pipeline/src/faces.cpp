// Step 6c of the pipeline, the height map's last step (ours): its footprint's sides placed on the
// faces the side cameras see head-on.
#include "steps.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <functional>

namespace palvol {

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

constexpr float kBand = 0.02f;      // points this close to a side are its face's candidates
constexpr float kBelowTop = 0.02f;  // ...and this far below the surface above them (not top-face points)
constexpr std::size_t kMinPoints = 200;

// One side's candidates, from the camera that sees it head-on: (distance across the side,
// position along it) into `side` (at most `room`); returns how many, and the sum of their ranges
// from the camera. Of a large load every k-th point only (image order, so an even spatial
// sample): the median and the 0.2 % quantiles below need thousands of points, not the 100 k a
// close face gives, and their selection is the costliest step of the height map.
std::size_t face_candidates(const Pipeline::Workspace& ws, int camera, const Eigen::Vector2f& normal, const Dimensions& d,
                            float half_side, float deck, Eigen::Vector2f* __restrict side, std::size_t room, double& range_sum) {
  constexpr std::size_t kSampleTarget = 24'000;
  const Cloud& cl = ws.cloud;
  const Grid2& g = ws.hmap;
  const float* __restrict xs = cl.x.data();
  const float* __restrict ys = cl.y.data();
  const float* __restrict zs = cl.z.data();
  const std::uint8_t* __restrict flags = cl.flags.data();
  const auto points = ws.load_of(camera);
  const std::size_t stride = std::max<std::size_t>(1, points.size() / kSampleTarget);
  // Plain locals in the loop (Eigen's members would be reloaded after every store).
  const float nx = normal.x(), ny = normal.y(), dcx = d.center.x(), dcy = d.center.y(), hs = half_side;
  const Eigen::Vector3f cam = ws.cams[static_cast<std::size_t>(camera)].t;
  const float camx = cam.x(), camy = cam.y(), camz = cam.z(), z_min = deck + kBelowTop;
  std::size_t m = 0;
  double range = 0;
  for (std::size_t i = *points.begin(); i < *points.end(); i += stride) {
    const float x = xs[i], y = ys[i], z = zs[i];
    const float qx = x - dcx, qy = y - dcy;
    const float across = qx * nx + qy * ny;
    if ((flags[i] & kMixed) || std::abs(across - hs) > kBand) continue;
    const float h = ws.hm_height[static_cast<std::size_t>(g.iy(y - ny * kBand)) * g.nx + g.ix(x - nx * kBand)];
    if (!(h == h) || z > h - kBelowTop || z < z_min) continue;
    if (m >= room) break;
    side[m++] = Eigen::Vector2f(across, qx * -ny + qy * nx);
    const float rx = x - camx, ry = y - camy, rz = z - camz;
    range += std::sqrt(rx * rx + ry * ry + rz * rz);
  }
  range_sum = range;
  return m;
}

// Side s placed at the median of its `count` candidates `pts` (into `half`); the face's two
// vertical edges bound the sides across it: its points' extreme positions along the side (robust
// quantiles), plus the silhouette pixel the camera loses and half a pixel at the face's range
// (its mean range `range`, the camera's `fx`). They can only extend those sides (into `extend`):
// a face may be shorter than the load, never longer.
void place_side(Pipeline::Workspace& ws, int s, const Eigen::Vector2f* pts, std::size_t count, double range, float fx,
                float lost_pixels, float& half, float (&extend)[4]) {
  auto* vals = ws.face_values.data();
  for (std::size_t k = 0; k < count; ++k) vals[k] = pts[k].x();
  std::nth_element(vals, vals + count / 2, vals + count);
  const float face = vals[count / 2];
  half = face;
  std::size_t e = 0;
  for (std::size_t k = 0; k < count; ++k)
    if (std::abs(pts[k].x() - face) <= 0.5f * kBand) vals[e++] = pts[k].y();
  if (e < kMinPoints) return;
  float q_lo, q_hi;
  extreme_order_statistics(vals, e, e / 500, q_lo, q_hi);
  const float pad = (lost_pixels + 0.5f) * static_cast<float>(range / static_cast<double>(count)) / fx;
  // "Along" is the side's normal turned +90°: +b, -b, -a, +a for the sides +a, -a, +b, -b, so
  // its high end bounds side plus[s] and its low end side minus[s].
  constexpr int plus[4] = {2, 3, 1, 0}, minus[4] = {3, 2, 0, 1};
  extend[plus[s]] = std::max(extend[plus[s]], q_hi + pad);
  extend[minus[s]] = std::max(extend[minus[s]], -q_lo + pad);
}

}  // namespace

// Ours: the sides of the footprint that a side camera sees head-on are placed at the median of
// that camera's points on the face. Cell occupancy puts a side where the face's noise reaches
// (a face's points scatter by the camera's depth noise, half of them outside it); the median of
// a face's points is where the face is.
void refine_faces(Pipeline::Workspace& ws, const ArchGeometry& geo, const Eigen::Vector2f& centre, float deck, float lost_pixels,
                  MethodResult& out) {
  Dimensions& d = out.dims;
  if (d.length_m <= 0 || d.width_m <= 0) return;
  const Eigen::Vector2f a(std::cos(d.yaw_rad), std::sin(d.yaw_rad)), b(-a.y(), a.x());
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
  // Each side's candidates into its quarter of the scratch buffer.
  const std::size_t quarter = ws.face_points.size() / 4;
  std::size_t count[4] = {0, 0, 0, 0};
  double range_sum[4] = {0, 0, 0, 0};
  for (int s = 0; s < 4; ++s) {
    if (camera_of[s] < 0) continue;
    count[s] = face_candidates(ws, camera_of[s], normals[s], d, half[s], deck,
                               ws.face_points.data() + static_cast<std::size_t>(s) * quarter, quarter, range_sum[s]);
  }
  float extend[4] = {0, 0, 0, 0};
  for (int s = 0; s < 4; ++s) {
    if (count[s] < kMinPoints) continue;
    const float fx = static_cast<float>(geo.cameras[static_cast<std::size_t>(camera_of[s])].intrinsics.fx);
    place_side(ws, s, ws.face_points.data() + static_cast<std::size_t>(s) * quarter, count[s], range_sum[s], fx, lost_pixels,
               half[s], extend);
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

}  // namespace palvol
