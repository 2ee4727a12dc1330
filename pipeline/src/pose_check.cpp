// Step 7 of the pipeline (ours, extending §3.1 and §4): every camera's pose checked on every
// measurement (docs/calibration.md, "Drift"). The paper calibrates once; a knocked camera then
// measures wrong with full confidence. Two estimates per camera of the small rigid motion that
// would bring its points back where its calibration puts them, both about one pivot (the load's
// centre) and judged by how far that motion moves a point of the load:
//   - its floor: the pixels around the pallet fitted to a plane against z = 0 (tilt and height);
//   - its overlap: a few Gauss-Newton steps of point-to-plane alignment of its load points
//     against the planes of the other cameras' load points in coarse voxels (all six).
// A drift beyond its noise and the bound (PoseDrift::against) makes the result
// kCalibrationDrift. Fixed memory (sized in size_pose_check), no allocation.
#include "steps.hpp"

#include "palvol/base/numeric.hpp"

#include <Eigen/Cholesky>
#include <Eigen/Eigenvalues>

#include <algorithm>
#include <cmath>
#include <numbers>

namespace palvol {

namespace {

constexpr int kFloorSamples = 4000;     // pixels per camera tried as floor, at most
constexpr float kFloorNear = 0.15f;     // a sample this close to z = 0 may be floor
constexpr float kFloorBand = 0.05f;     // the first fit's band around their median
constexpr float kFloorKeepOut = 0.25f;  // the pallet's outline grown by this is not floor (forks, wheels)
constexpr int kFloorMinPoints = 150;
constexpr int kBusyCells = 3;         // occupancy cells (2 cm) around what stands that are not floor
constexpr int kBusyPoints = 3;        // ... and the points in a cell that make it stand
constexpr int kOverlapSamples = 800;  // load points per camera aligned, at most
constexpr int kMomentSamples = 6000;  // load points per camera in the voxels' moments, at most
constexpr float kPoseCell = 0.04f;
constexpr std::size_t kMaxPoseSlots = std::size_t{1} << 15;
constexpr int kAlignSteps = 4;
constexpr int kOverlapMinPoints = 100;
// The Gauss-Newton steps' damping, as the σ of a drift not expected (overlap_estimate()).
constexpr float kDampRad = 0.01f, kDampM = 0.01f;
constexpr float kFlat = 0.05f;  // a voxel's points are a plane: its smallest eigenvalue this share of the middle one, at most
constexpr float kMinSpread = 0.005f;    // ... spread at least this in its second direction (not a line)
constexpr float kSameDirection = 0.9f;  // cos of the most two cameras' planes in a voxel may differ
constexpr float kRadToDeg = 180.0f / std::numbers::pi_v<float>;

using Vec6 = Eigen::Matrix<float, 6, 1>;
using Mat6 = Eigen::Matrix<float, 6, 6>;

// a × b, written out (GCC 12 warns falsely of Eigen's vectorised 3-vector cross product).
Eigen::Vector3f cross(const Eigen::Vector3f& a, const Eigen::Vector3f& b) {
  return {a.y() * b.z() - a.z() * b.y(), a.z() * b.x() - a.x() * b.z(), a.x() * b.y() - a.y() * b.x()};
}

// A motion's effect on the load: how far ω × (p − pivot) + t moves a point within `reach` of
// the pivot at most, |t| + |ω| reach (mm), and its standard deviation along the motion's own
// direction (a direction no data constrains has a large variance and an estimate of zero).
void set_effect(const Eigen::Vector3f& w, const Eigen::Vector3f& t, const Mat6& cov, float reach, PoseDrift::Estimate& e) {
  e.rotation_deg = w * kRadToDeg;
  e.shift_mm = t * 1000.0f;
  e.effect_mm = 1000.0f * (t.norm() + w.norm() * reach);
  const Eigen::Vector3f uw = w.norm() > 0 ? Eigen::Vector3f(w.normalized()) : Eigen::Vector3f::Zero();
  const Eigen::Vector3f ut = t.norm() > 0 ? Eigen::Vector3f(t.normalized()) : Eigen::Vector3f::Zero();
  const float sw = std::sqrt(std::max(0.0f, uw.dot(cov.topLeftCorner<3, 3>() * uw)));
  const float st = std::sqrt(std::max(0.0f, ut.dot(cov.bottomRightCorner<3, 3>() * ut)));
  e.effect_sigma_mm = 1000.0f * (st + sw * reach);
}

// Every step-th of n items keeps a sample of them to at most `most`.
std::size_t sample_step(std::size_t n, std::size_t most) { return std::max<std::size_t>(1, (n + most - 1) / most); }

// Every s-th pixel of every s-th row keeps a camera's samples under kFloorSamples.
int floor_stride(int width, int height) {
  return std::max(1,
                  static_cast<int>(std::ceil(std::sqrt(static_cast<float>(width) * static_cast<float>(height) / kFloorSamples))));
}

// A depth that differs from one two pixels away by more than kEdgeJump (a mixed pixel between an
// object and the floor behind it, or the object's own silhouette).
constexpr int kEdgeJump = 80;  // mm
bool at_depth_edge(const FrameView& f, int u, int v) {
  const int d = f.depth.at(u, v);
  const int w = f.depth.width, h = f.depth.height;
  const int nb[4] = {u >= 2 ? f.depth.at(u - 2, v) : d, u + 2 < w ? f.depth.at(u + 2, v) : d, v >= 2 ? f.depth.at(u, v - 2) : d,
                     v + 2 < h ? f.depth.at(u, v + 2) : d};
  for (int n : nb)
    if (n == 0 || std::abs(n - d) > kEdgeJump) return true;
  return false;
}

// One camera's floor samples: every s-th pixel of every s-th row, in the floor frame, near
// z = 0, away from the pallet, from anything standing inside the working volume (its occupancy)
// and from depth edges (a ToF camera's mixed pixels lie between an object and the floor behind
// it). Returns how many.
std::size_t floor_samples(const CameraWork& cw, const FrameView& f, Pipeline::Workspace& ws) {
  const int s = floor_stride(cw.width, cw.height);
  std::size_t n = 0;
  for (int v = s / 2; v < cw.height; v += s) {
    const std::uint16_t* row = f.depth.row(v);
    const float yn = cw.yn[static_cast<std::size_t>(v)];
    for (int u = s / 2; u < cw.width && n < ws.floor_x.size(); u += s) {
      if (row[u] == 0) continue;
      const float d = 0.001f * static_cast<float>(row[u]);
      const Eigen::Vector3f p = cw.R * Eigen::Vector3f(cw.xn[static_cast<std::size_t>(u)] * d, yn * d, d) + cw.t;
      if (std::abs(p.z()) > kFloorNear) continue;
      if (ws.pallet.found && ws.pallet.contains(p.x(), p.y(), kFloorKeepOut)) continue;
      const Grid2& og = ws.occ_grid;
      const float cx = (p.x() - og.origin.x()) / og.cell, cy = (p.y() - og.origin.y()) / og.cell;
      if (cx >= 0 && cy >= 0 && cx < static_cast<float>(og.nx) && cy < static_cast<float>(og.ny) &&
          ws.pose_busy[static_cast<std::size_t>(cy) * static_cast<std::size_t>(og.nx) + static_cast<std::size_t>(cx)])
        continue;
      if (at_depth_edge(f, u, v)) continue;
      ws.floor_x[n] = p.x(), ws.floor_y[n] = p.y(), ws.floor_z[n] = p.z();
      ++n;
    }
  }
  return n;
}

// z = a (x − x0) + b (y − y0) + c by least squares over the samples within `band` of the last
// fit; three fits, the band shrinking to 3.5 robust σ of the residuals (never below three of the
// sensor's σ, `min_band`). Returns false with too few samples in the band.
struct FloorFit {
  Eigen::Vector3f abc = Eigen::Vector3f::Zero();
  Eigen::Vector2f centre = Eigen::Vector2f::Zero();
  Eigen::Matrix3f cov = Eigen::Matrix3f::Zero();
  int n = 0;
  float rms = 0;
};
bool fit_floor(Pipeline::Workspace& ws, std::size_t n, float min_band, FloorFit& fit) {
  if (n < static_cast<std::size_t>(kFloorMinPoints)) return false;
  std::copy_n(ws.floor_z.begin(), n, ws.floor_r.begin());
  fit.abc = {0.0f, 0.0f, median_inplace(std::span(ws.floor_r.data(), n))};
  Eigen::Vector2f c0 = Eigen::Vector2f::Zero();
  for (std::size_t i = 0; i < n; ++i) c0 += Eigen::Vector2f(ws.floor_x[i], ws.floor_y[i]);
  fit.centre = c0 / static_cast<float>(n);
  float band = kFloorBand;
  for (int pass = 0; pass < 3; ++pass) {
    Eigen::Matrix3f A = Eigen::Matrix3f::Zero();
    Eigen::Vector3f b = Eigen::Vector3f::Zero();
    int m = 0;
    for (std::size_t i = 0; i < n; ++i) {
      const Eigen::Vector3f j(ws.floor_x[i] - fit.centre.x(), ws.floor_y[i] - fit.centre.y(), 1.0f);
      if (std::abs(ws.floor_z[i] - j.dot(fit.abc)) > band) continue;
      A += j * j.transpose();
      b += j * ws.floor_z[i];
      ++m;
    }
    if (m < kFloorMinPoints || !(A.determinant() > 1e-9f * std::pow(static_cast<float>(m), 3.0f))) return false;
    fit.abc = A.ldlt().solve(b);
    // The residuals of those within the band, for its next width and the fit's noise.
    std::size_t k = 0;
    double ss = 0;
    for (std::size_t i = 0; i < n; ++i) {
      const float r =
          ws.floor_z[i] - fit.abc.dot(Eigen::Vector3f(ws.floor_x[i] - fit.centre.x(), ws.floor_y[i] - fit.centre.y(), 1));
      if (std::abs(r) > band) continue;
      ws.floor_r[k++] = std::abs(r);
      ss += static_cast<double>(r) * r;
    }
    fit.n = static_cast<int>(k);
    fit.rms = static_cast<float>(std::sqrt(ss / static_cast<double>(std::max<std::size_t>(k, 1))));
    fit.cov = A.inverse() * fit.rms * fit.rms;
    // (3 · min_band may exceed kFloorBand for a camera high above the floor: the band is then that.)
    band = std::min(kFloorBand, std::max(3.0f * min_band, 3.5f * 1.4826f * median_inplace(std::span(ws.floor_r.data(), k))));
  }
  return fit.n >= kFloorMinPoints;
}

// The floor's estimate: the camera's points stand e(x, y) = a (x − x0) + b (y − y0) + c too
// high; the motion that undoes it about the pivot turns by (−b, a, 0) and lowers by e(pivot).
void floor_estimate(const FloorFit& f, const Eigen::Vector3f& pivot, float reach, PoseDrift::Estimate& e) {
  const Eigen::Vector3f g(pivot.x() - f.centre.x(), pivot.y() - f.centre.y(), 1.0f);
  const Eigen::Vector3f w(-f.abc.y(), f.abc.x(), 0.0f);
  const Eigen::Vector3f t(0.0f, 0.0f, -g.dot(f.abc));
  Mat6 cov = Mat6::Zero();
  cov(0, 0) = f.cov(1, 1), cov(1, 1) = f.cov(0, 0), cov(0, 1) = cov(1, 0) = -f.cov(0, 1);
  cov(5, 5) = g.dot(f.cov * g);
  e.points = f.n;
  e.rms_mm = 1000.0f * f.rms;
  set_effect(w, t, cov, reach, e);
}

// ---------------------------------------------------------------------------------------------
// The overlap.

int pose_voxel(const Pipeline::Workspace& ws, const Eigen::Vector3f& p) {
  const Eigen::Vector3f q = (p - ws.pose_origin) / ws.pose_cell;
  const int x = static_cast<int>(std::floor(q.x())), y = static_cast<int>(std::floor(q.y())),
            z = static_cast<int>(std::floor(q.z()));
  if (x < 0 || y < 0 || z < 0 || x >= ws.pose_nx || y >= ws.pose_ny || z >= ws.pose_nz) return -1;
  return (z * ws.pose_ny + y) * ws.pose_nx + x;
}
Eigen::Vector3f voxel_centre(const Pipeline::Workspace& ws, int v) {
  const int x = v % ws.pose_nx, y = (v / ws.pose_nx) % ws.pose_ny, z = v / (ws.pose_nx * ws.pose_ny);
  return ws.pose_origin + (Eigen::Vector3f(static_cast<float>(x), static_cast<float>(y), static_cast<float>(z)) +
                           Eigen::Vector3f::Constant(0.5f)) *
                              ws.pose_cell;
}

// Every camera's load points (a bounded sample) into the voxels' moments, and the load's box.
void gather_moments(const ArchGeometry& g, Pipeline::Workspace& ws, Eigen::AlignedBox3f& box) {
  const Cloud& cl = ws.cloud;
  const auto cams = static_cast<std::size_t>(g.camera_count);
  for (int c = 0; c < g.camera_count; ++c) {
    const auto range = ws.load_of(c);
    const std::size_t step = sample_step(range.size(), kMomentSamples);
    for (std::size_t i = *range.begin(); i < *range.end(); i += step) {
      const Eigen::Vector3f p(cl.x[i], cl.y[i], cl.z[i]);
      box.extend(p);
      const int v = pose_voxel(ws, p);
      if (v < 0) continue;
      std::int32_t& slot = ws.pose_slot[static_cast<std::size_t>(v)];
      if (slot < 0) {
        if (ws.pose_slots == kMaxPoseSlots) continue;
        slot = static_cast<std::int32_t>(ws.pose_slots++);
        ws.pose_voxel[static_cast<std::size_t>(slot)] = v;
        ws.pose_centre[static_cast<std::size_t>(slot)] = voxel_centre(ws, v);
        ws.pose_plane_for[static_cast<std::size_t>(slot)] = -1;
        for (std::size_t k = 0; k < cams; ++k) ws.pose_moments[static_cast<std::size_t>(slot) * cams + k] = {};
      }
      Pipeline::Workspace::PoseMoments& m = ws.pose_moments[static_cast<std::size_t>(slot) * cams + static_cast<std::size_t>(c)];
      const Eigen::Vector3f d = p - ws.pose_centre[static_cast<std::size_t>(slot)];
      m.n += 1.0f;
      m.sum += d;
      m.outer += d * d.transpose();
    }
  }
}

// The plane of a voxel's moments (var < 0: too few points, or not flat).
Pipeline::Workspace::PosePlane moments_plane(const Pipeline::Workspace::PoseMoments& m, const Eigen::Vector3f& centre) {
  Pipeline::Workspace::PosePlane pl;
  if (m.n < 6) return pl;
  const Eigen::Vector3f mean = m.sum / m.n;
  const Eigen::Matrix3f cov = m.outer / m.n - mean * mean.transpose();
  Eigen::SelfAdjointEigenSolver<Eigen::Matrix3f> es;
  es.computeDirect(cov);
  const Eigen::Vector3f l = es.eigenvalues();  // ascending
  if (!(l(0) >= 0 && l(0) <= kFlat * l(1) && l(1) >= kMinSpread * kMinSpread)) return pl;
  pl.mean = mean + centre;
  pl.normal = es.eigenvectors().col(0);
  pl.var = l(0);
  return pl;
}

// In a slot, the plane of the other cameras' points (all but `camera`), where the camera's own
// points there lie on a plane of about the same direction (not a face meeting the others' top at
// an edge); computed once per camera.
const Pipeline::Workspace::PosePlane& others_plane(const ArchGeometry& g, Pipeline::Workspace& ws, std::size_t slot, int camera) {
  Pipeline::Workspace::PosePlane& pl = ws.pose_planes[slot];
  if (ws.pose_plane_for[slot] == camera) return pl;
  ws.pose_plane_for[slot] = static_cast<std::int8_t>(camera);
  Pipeline::Workspace::PoseMoments m;
  const auto cams = static_cast<std::size_t>(g.camera_count);
  for (std::size_t k = 0; k < cams; ++k)
    if (static_cast<int>(k) != camera) {
      const auto& o = ws.pose_moments[slot * cams + k];
      m.n += o.n, m.sum += o.sum, m.outer += o.outer;
    }
  const Eigen::Vector3f& centre = ws.pose_centre[slot];
  pl = moments_plane(m, centre);
  if (pl.var < 0) return pl;
  const auto own = moments_plane(ws.pose_moments[slot * cams + static_cast<std::size_t>(camera)], centre);
  if (own.var < 0 || std::abs(own.normal.dot(pl.normal)) < kSameDirection) pl.var = -1;
  return pl;
}

// One Gauss-Newton step's sums: camera c's sampled load points moved by the estimate x = (ω, t)
// about the pivot, p = p0 + ω × (p0 − pivot) + t (linear in x, so its Jacobian is exact), against
// the other cameras' planes, each residual weighted by its noise and left out beyond `cutoff`.
struct AlignSums {
  Mat6 H = Mat6::Zero();
  Vec6 b = Vec6::Zero();
  double chi2 = 0, ss = 0;
  int n = 0;
};
AlignSums align_step(const ArchGeometry& g, Pipeline::Workspace& ws, int c, const Eigen::Vector3f& pivot, const Vec6& x,
                     float cutoff) {
  const Cloud& cl = ws.cloud;
  const CameraWork& cw = ws.cams[static_cast<std::size_t>(c)];
  const bool tof = g.cameras[static_cast<std::size_t>(c)].technology == Technology::TimeOfFlight;
  const auto range = ws.load_of(c);
  const std::size_t step = sample_step(range.size(), kOverlapSamples);
  const Eigen::Vector3f w = x.head<3>(), t = x.tail<3>();
  AlignSums s;
  for (std::size_t i = *range.begin(); i < *range.end(); i += step) {
    if (cl.flags[i] & kMixed) continue;
    const Eigen::Vector3f p0(cl.x[i], cl.y[i], cl.z[i]);
    const Eigen::Vector3f p = p0 + cross(w, p0 - pivot) + t;
    const int v = pose_voxel(ws, p);
    if (v < 0) continue;
    const std::int32_t slot = ws.pose_slot[static_cast<std::size_t>(v)];
    if (slot < 0) continue;
    const auto& pl = others_plane(g, ws, static_cast<std::size_t>(slot), c);
    if (pl.var < 0) continue;
    const float r = pl.normal.dot(p - pl.mean);
    if (std::abs(r) > cutoff) continue;
    const float sp = tof ? std::max(cl.sigma[i], 0.005f) : structured_light_sigma((p0 - cw.t).norm());
    const float wgt = 1.0f / (sp * sp + pl.var);
    const Eigen::Vector3f a = cross(p0 - pivot, pl.normal);
    Vec6 J;
    J(0) = a.x(), J(1) = a.y(), J(2) = a.z(), J(3) = pl.normal.x(), J(4) = pl.normal.y(), J(5) = pl.normal.z();
    s.H.noalias() += wgt * J * J.transpose();
    s.b.noalias() += wgt * r * J;
    s.chi2 += static_cast<double>(wgt) * r * r;
    s.ss += static_cast<double>(r) * r;
    ++s.n;
  }
  return s;
}

// Camera c against the other cameras' surfaces: kAlignSteps Gauss-Newton steps, damped
// (Levenberg-Marquardt: 1/kDampRad², 1/kDampM² on the diagonal), which keeps the directions no
// shared surface constrains at zero, their gradient being zero, without pulling the others; the
// covariance the damped normal matrix's inverse, scaled up by the reduced χ² where that exceeds 1.
void overlap_estimate(const ArchGeometry& g, Pipeline::Workspace& ws, int c, const Eigen::Vector3f& pivot, float reach,
                      PoseDrift::Estimate& e) {
  if (ws.load_of(c).size() < static_cast<std::size_t>(kOverlapMinPoints)) return;
  Vec6 damping;
  damping << Eigen::Vector3f::Constant(1.0f / (kDampRad * kDampRad)), Eigen::Vector3f::Constant(1.0f / (kDampM * kDampM));
  Vec6 x = Vec6::Zero();
  AlignSums s;
  for (int it = 0; it < kAlignSteps; ++it) {
    s = align_step(g, ws, c, pivot, x, it == 0 ? 0.06f : 0.03f);
    if (s.n < kOverlapMinPoints) return;
    s.H.diagonal() += damping;
    x -= s.H.ldlt().solve(s.b);
  }
  const float scale = std::max(1.0f, static_cast<float>(s.chi2 / std::max(1, s.n - 6)));
  e.points = s.n;
  e.rms_mm = 1000.0f * static_cast<float>(std::sqrt(s.ss / s.n));
  set_effect(x.head<3>(), x.tail<3>(), s.H.inverse() * scale, reach, e);
}

}  // namespace

void size_pose_check(const PipelineConfig& cfg, const ArchGeometry& g, Pipeline::Workspace& ws) {
  if (!cfg.pose_check) return;  // check_poses() does not run
  std::size_t samples = 0;
  for (int c = 0; c < g.camera_count; ++c) {
    const auto& k = g.cameras[static_cast<std::size_t>(c)].intrinsics;
    const int s = floor_stride(k.width, k.height);
    samples = std::max(samples, static_cast<std::size_t>((k.width / s + 1) * (k.height / s + 1)));
  }
  ws.floor_x.resize(samples);
  ws.floor_y.resize(samples);
  ws.floor_z.resize(samples);
  ws.floor_r.resize(samples);
  const Box3& wv = cfg.working_volume;
  ws.pose_busy.resize(ws.occ_grid.size());
  ws.pose_scratch.resize(ws.occ_grid.size());
  ws.pose_cell = kPoseCell;
  ws.pose_origin = wv.min;
  ws.pose_nx = static_cast<int>(std::ceil((wv.max.x() - wv.min.x()) / kPoseCell));
  ws.pose_ny = static_cast<int>(std::ceil((wv.max.y() - wv.min.y()) / kPoseCell));
  ws.pose_nz = static_cast<int>(std::ceil((wv.max.z() - wv.min.z()) / kPoseCell));
  ws.pose_slot.assign(static_cast<std::size_t>(ws.pose_nx) * ws.pose_ny * ws.pose_nz, -1);
  ws.pose_voxel.resize(kMaxPoseSlots);
  ws.pose_centre.resize(kMaxPoseSlots);
  ws.pose_moments.resize(kMaxPoseSlots * static_cast<std::size_t>(g.camera_count));
  ws.pose_planes.resize(kMaxPoseSlots);
  ws.pose_plane_for.resize(kMaxPoseSlots);
  ws.pose_slots = 0;
}

void check_poses(const PipelineConfig& cfg, const ArchGeometry& g, std::span<const FrameView> frames, Pipeline::Workspace& ws,
                 Measurement& out) {
  // Anything standing (the occupancy of the pallet's search, deproject.cpp: a few points 5 cm or
  // more above the floor in a cell, not one noisy ToF floor pixel) and its surroundings.
  const Grid2& og = ws.occ_grid;
  for (std::size_t i = 0; i < ws.pose_busy.size(); ++i) ws.pose_busy[i] = ws.occ[i] >= kBusyPoints;
  imgproc::dilate({ws.pose_busy.data(), og.nx, og.ny, og.nx}, {ws.pose_busy.data(), og.nx, og.ny, og.nx}, kBusyCells,
                  {ws.pose_scratch.data(), og.nx, og.ny, og.nx});
  Eigen::AlignedBox3f box;
  gather_moments(g, ws, box);
  // The pivot: the load's centre (else the pallet's, else the working volume's); the reach: the
  // half diagonal of the load's box, at least 0.5 m.
  const Box3& wv = cfg.working_volume;
  Eigen::Vector3f pivot = 0.5f * (wv.min + wv.max);
  float reach = 1.0f;
  if (!box.isEmpty()) {
    pivot = box.center();
    reach = std::max(0.5f, 0.5f * box.diagonal().norm());
  } else if (ws.pallet.found) {
    pivot = {ws.pallet.centre.x(), ws.pallet.centre.y(), 0.5f};
  }
  out.pivot = pivot;
  for (int c = 0; c < g.camera_count; ++c) {
    const CameraWork& cw = ws.cams[static_cast<std::size_t>(c)];
    PoseDrift& d = out.drift[static_cast<std::size_t>(c)];
    FloorFit f;
    const bool tof = g.cameras[static_cast<std::size_t>(c)].technology == Technology::TimeOfFlight;
    const float sigma = tof ? cfg.tof_noise_ref_m : structured_light_sigma(cw.t.z());
    if (fit_floor(ws, floor_samples(cw, frames[static_cast<std::size_t>(c)], ws), sigma, f))
      floor_estimate(f, pivot, reach, d.floor);
    if (g.camera_count > 1) overlap_estimate(g, ws, c, pivot, reach, d.overlap);
    // The camera furthest against the bound; among those within it, the one whose drift moves
    // the load most. None without an estimate.
    if (d.floor.points == 0 && d.overlap.points == 0) continue;
    const float against = d.against(cfg.drift_bound_mm), effect = std::max(d.floor.effect_mm, d.overlap.effect_mm);
    if (out.drift_camera < 0 || against > out.drift_against || (against == out.drift_against && effect > out.drift_mm))
      out.drift_camera = c, out.drift_against = against, out.drift_mm = effect;
  }
  if (out.drift_against > 1.0f) out.reasons |= kCalibrationDrift;
  // Leave the voxels empty for the next measurement.
  for (std::size_t s = 0; s < ws.pose_slots; ++s) ws.pose_slot[static_cast<std::size_t>(ws.pose_voxel[s])] = -1;
  ws.pose_slots = 0;
}

}  // namespace palvol
