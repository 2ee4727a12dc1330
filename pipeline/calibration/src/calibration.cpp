// Commissioning (paper §3.1, §4, and the reference-box method of ours). The geometry that is not
// a PCL algorithm lives here: deprojection, keypoint lookup, the checks that make a refusal, the
// box's frame from its planes, the ICP bookkeeping. PCL is reached through pcl_backend.hpp.
#include "palvol/calibration/calibration.hpp"

#include "palvol/base/numeric.hpp"

#include "pcl_backend.hpp"

#include <Eigen/Eigenvalues>
#include <Eigen/SVD>

#include <algorithm>
#include <cmath>
#include <ctime>
#include <map>
#include <set>
#include <sstream>
#include <unordered_map>

namespace palvol::calib {

namespace {

constexpr double kDeg = 180.0 / M_PI;

Eigen::Vector3f to_world(const Pose& p, const Eigen::Vector3f& q) { return (p * q.cast<double>()).cast<float>(); }

// One centroid per voxel: ICP and the residuals then weigh surfaces by area, not by how close
// to a camera they are (a near camera samples a surface far more densely).
std::vector<Eigen::Vector3f> voxel_reduce(std::span<const Eigen::Vector3f> pts, double voxel) {
  struct Acc {
    Eigen::Vector3d sum = Eigen::Vector3d::Zero();
    int n = 0;
  };
  std::unordered_map<std::int64_t, Acc> cells;
  cells.reserve(pts.size() / 4 + 16);
  for (const auto& p : pts) {
    const auto k = [&](float c) { return static_cast<std::int64_t>(std::floor(c / voxel)) & 0x1FFFFF; };
    const std::int64_t key = (k(p.x()) << 42) | (k(p.y()) << 21) | k(p.z());
    Acc& a = cells[key];
    a.sum += p.cast<double>();
    ++a.n;
  }
  std::vector<Eigen::Vector3f> out;
  out.reserve(cells.size());
  for (const auto& [key, a] : cells) out.push_back((a.sum / a.n).cast<float>());
  // Deterministic order (hash-map order is not), so ICP gives the same answer on every run.
  std::sort(out.begin(), out.end(),
            [](const auto& a, const auto& b) { return std::tie(a.x(), a.y(), a.z()) < std::tie(b.x(), b.y(), b.z()); });
  return out;
}

std::vector<Eigen::Vector3f> world_cloud(const CameraView& v, const Pose& pose, const IcpOptions& opt) {
  const auto cam = deproject(v, v.model.intrinsics.width > 320 ? 2 : 1);
  std::vector<Eigen::Vector3f> w;
  w.reserve(cam.size());
  for (const auto& p : cam) {
    const Eigen::Vector3f q = to_world(pose, p);
    if (opt.region.contains(q.x(), q.y(), q.z())) w.push_back(q);
  }
  return voxel_reduce(w, opt.voxel_m);
}

// Orients a plane so that its normal points towards the camera (the camera frame's origin).
Eigen::Vector4d towards_camera(Eigen::Vector4d p) { return p[3] < 0 ? Eigen::Vector4d(-p) : p; }

double quantile(std::vector<double> v, double q) { return quantile_inplace(std::span<double>(v), q); }

// ICP on the overlapping surfaces (§4: the SVD pose is ICP's seed). Each camera is registered to
// a partner: the reference, unless the reference is much noisier than the structured-light cameras
// (the SR4000-class ToF reads the floor with 2-3 cm of noise, and in the simulator ICP against it
// moved a 5 mm-accurate seed by 2 cm); then the least noisy other camera is the partner, keeps its
// seed pose, and the rest are made consistent with it.
Result<> refine_icp(std::span<const CameraView> views, std::vector<Pose>& poses, int ref, const IcpOptions& opt,
                    std::vector<CameraCalibration>& out) {
  if (!opt.enabled) return {};
  std::vector<double> noise;
  for (const auto& v : views) noise.push_back(depth_noise_m(v));
  int partner = ref;
  if (noise[static_cast<std::size_t>(ref)] > opt.max_partner_noise_m) {
    for (std::size_t c = 0; c < views.size(); ++c)
      if (static_cast<int>(c) != ref && (partner == ref || noise[c] < noise[static_cast<std::size_t>(partner)]))
        partner = static_cast<int>(c);
  }
  const auto target = world_cloud(views[static_cast<std::size_t>(partner)], poses[static_cast<std::size_t>(partner)], opt);
  for (std::size_t c = 0; c < views.size(); ++c) {
    if (static_cast<int>(c) == ref || static_cast<int>(c) == partner) continue;
    const auto source = world_cloud(views[c], poses[c], opt);
    auto r = detail::icp(source, target, opt.max_correspondence_m, opt.max_iterations);
    if (!r) return fail("camera " + views[c].model.name + ": " + r.error().message);
    const Pose refined = r->delta * poses[c];
    CameraCalibration& cc = out[c];
    cc.icp_run = true;
    cc.icp_partner = views[static_cast<std::size_t>(partner)].model.name;
    cc.icp_fitness_mm = r->fitness_rms_m * 1000.0;
    cc.icp_change_mm = translation_mm(refined, poses[c]);
    cc.icp_change_deg = rotation_deg(refined, poses[c]);
    if (!r->converged)
      return fail("camera " + views[c].model.name + ": ICP diverged: it did not converge in " +
                  std::to_string(opt.max_iterations) + " iterations");
    if (cc.icp_change_mm > opt.max_change_mm || cc.icp_change_deg > opt.max_change_deg)
      return fail("camera " + views[c].model.name + ": ICP diverged: it moved the camera by " +
                  format_number(cc.icp_change_mm, 1) + " mm and " + format_number(cc.icp_change_deg, 2) + " deg (bounds " +
                  format_number(opt.max_change_mm, 1) + " mm, " + format_number(opt.max_change_deg, 2) +
                  " deg): the seed pose is too far off or the views do not overlap");
    poses[c] = refined;
  }
  return {};
}

// The floor in the world frame from every camera's floor points through its calibrated pose,
// each weighted by 1/sigma² of its camera's depth noise: the structured-light cameras see the
// floor with millimetres of noise, the ToF reference with centimetres (and, in the simulator, a
// floor tilted by 0.3°), so they dominate. The reference must still see the floor as its dominant
// plane (the §3.1 check).
Result<GroundPlane> fused_ground(std::span<const CameraView> views, const std::vector<Pose>& poses, int ref,
                                 const GroundOptions& g) {
  GroundOptions o = g;
  o.reference = ref;
  std::vector<CameraView> one{views[static_cast<std::size_t>(ref)]};
  PALVOL_TRY(gr, calibrate_ground(one, o));
  if (!gr.cameras[0].refusal.empty()) return fail(gr.cameras[0].refusal);
  Eigen::Vector3d sum = Eigen::Vector3d::Zero();
  Eigen::Matrix3d outer = Eigen::Matrix3d::Zero();
  double wsum = 0;
  for (std::size_t c = 0; c < views.size(); ++c) {
    const double sigma = depth_noise_m(views[c]);
    const auto pts = deproject(views[c], views[c].model.intrinsics.width > 320 ? 2 : 1);
    auto fit = detail::ransac_plane(pts, std::max(g.distance_m, 2.5 * sigma));
    if (!fit) continue;
    const double w = 1.0 / (sigma * sigma);
    for (int i : fit->inliers) {
      const Eigen::Vector3d q = poses[c] * pts[static_cast<std::size_t>(i)].cast<double>();
      if (std::abs(q.z()) > g.max_height_m) continue;  // not the floor near z = 0 (a box top, a wall)
      sum += w * q;
      outer += w * q * q.transpose();
      wsum += w;
    }
  }
  if (wsum <= 0) return gr.ground;
  const Eigen::Vector3d mean = sum / wsum;
  const Eigen::Matrix3d cov = outer / wsum - mean * mean.transpose();
  Eigen::Vector3d n = Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d>(cov).eigenvectors().col(0);
  if (n.z() < 0) n = -n;
  GroundPlane plane;
  plane.coeffs << n, -n.dot(mean);
  return plane;
}

Calibration start(std::span<const CameraView> views, int ref, const char* method) {
  Calibration cal;
  cal.method = method;
  cal.reference = views[static_cast<std::size_t>(ref)].model.name;
  for (std::size_t c = 0; c < views.size(); ++c) {
    CameraCalibration cc;
    cc.name = views[c].model.name;
    cc.reference = static_cast<int>(c) == ref;
    cc.camera_to_world = views[c].model.camera_to_world;
    cal.cameras.push_back(cc);
  }
  return cal;
}

}  // namespace

double depth_noise_m(const CameraView& v) {
  const auto& d = v.frame.depth;
  std::vector<double> dd;
  for (int y = 0; y < d.height; y += 3)
    for (int x = 1; x + 1 < d.width; x += 3) {
      const int a = d.at(x - 1, y), b = d.at(x, y), c = d.at(x + 1, y);
      if (a == 0 || b == 0 || c == 0) continue;
      const int s2 = a - 2 * b + c;
      if (std::abs(s2) < 300) dd.push_back(std::abs(s2));  // not across a depth jump
    }
  if (dd.size() < 100) return 0.002;
  // Second difference of i.i.d. noise has sigma sqrt(6)·sigma; 1.4826·MAD is sigma for a normal.
  return std::max(0.0005, 1.4826 * quantile(dd, 0.5) / std::sqrt(6.0) / 1000.0);
}

std::vector<Eigen::Vector3f> deproject(const CameraView& v, int step) {
  const Intrinsics& in = v.model.intrinsics;
  const auto& d = v.frame.depth;
  std::vector<Eigen::Vector3f> out;
  if (d.empty()) return out;
  out.reserve(static_cast<std::size_t>(in.width / step + 1) * static_cast<std::size_t>(in.height / step + 1));
  const int kJumpMm = std::max(30, static_cast<int>(4000 * depth_noise_m(v)));
  for (int y = 1; y + 1 < d.height; y += step)
    for (int x = 1; x + 1 < d.width; x += step) {
      const int z = d.at(x, y);
      if (z == 0) continue;
      // A pixel at a depth jump mixes two surfaces (ToF) or sits on a silhouette (SL): neither is
      // a surface point that ICP or a plane fit should see.
      const int n[4] = {d.at(x - 1, y), d.at(x + 1, y), d.at(x, y - 1), d.at(x, y + 1)};
      bool edge = false;
      for (int k : n) edge |= (k == 0 || std::abs(k - z) > kJumpMm);
      if (edge) continue;
      const double zm = z / 1000.0;
      out.emplace_back(static_cast<float>((x - in.cx) * zm / in.fx), static_cast<float>((y - in.cy) * zm / in.fy),
                       static_cast<float>(zm));
    }
  return out;
}

int default_reference(std::span<const CameraView> views) {
  int best = 0;
  double best_down = -2;
  for (std::size_t i = 0; i < views.size(); ++i) {
    const double down = -views[i].model.camera_to_world.linear().col(2).z();
    if (down > best_down) {
      best_down = down;
      best = static_cast<int>(i);
    }
  }
  return best;
}

bool GroundResult::ok() const {
  return std::all_of(cameras.begin(), cameras.end(), [](const GroundCamera& c) { return c.refusal.empty(); });
}

Result<GroundResult> calibrate_ground(std::span<const CameraView> views, const GroundOptions& opt) {
  if (views.empty()) return fail("no cameras");
  GroundResult res;
  res.reference = opt.reference >= 0 ? opt.reference : default_reference(views);
  if (res.reference >= static_cast<int>(views.size())) res.reference = 0;
  for (const auto& v : views) {
    GroundCamera gc;
    gc.name = v.model.name;
    const auto pts = deproject(v, v.model.intrinsics.width > 320 ? 2 : 1);
    gc.points = static_cast<int>(pts.size());
    const double dist = std::max(opt.distance_m, 2.5 * depth_noise_m(v));
    auto fit = detail::ransac_plane(pts, dist);
    if (!fit) {
      gc.refusal = "camera " + gc.name + ": no plane found (" + fit.error().message + ")";
      res.cameras.push_back(gc);
      continue;
    }
    gc.plane_camera = towards_camera(fit->plane);
    gc.inliers = static_cast<int>(fit->inliers.size());
    gc.inlier_ratio = gc.points ? static_cast<double>(gc.inliers) / gc.points : 0.0;
    gc.rms_mm = fit->rms_m * 1000.0;
    const Pose& P = v.model.camera_to_world;
    const Eigen::Vector3d nw = P.linear() * gc.plane_camera.head<3>();
    const double dw = gc.plane_camera[3] - nw.dot(P.translation());
    gc.plane_world << nw, dw;
    if (nw.z() < 0) gc.plane_world = -gc.plane_world;
    gc.tilt_deg = std::acos(std::clamp(std::abs(nw.z()), 0.0, 1.0)) * kDeg;
    gc.height_m = -gc.plane_world[3] / std::max(1e-9, gc.plane_world[2]);
    // §3.1: the calibration relies on "the floor being the main plane of the scene". A plane that
    // holds too few points, stands upright or floats above the expected floor is something else.
    if (gc.inlier_ratio < opt.min_inlier_ratio)
      gc.refusal = "camera " + gc.name + ": the floor is not the dominant plane: the largest plane holds only " +
                   format_number(100 * gc.inlier_ratio, 0) + " % of the points (needs " +
                   format_number(100 * opt.min_inlier_ratio, 0) + " %); clear the arch and capture again";
    else if (gc.tilt_deg > opt.max_tilt_deg)
      gc.refusal = "camera " + gc.name + ": the dominant plane is not the floor: its normal is " + format_number(gc.tilt_deg, 1) +
                   " deg from the vertical (at most " + format_number(opt.max_tilt_deg, 1) + "); a wall or object fills the view";
    else if (std::abs(gc.height_m) > opt.max_height_m)
      gc.refusal = "camera " + gc.name + ": the dominant plane is not the floor: it lies " + format_number(gc.height_m, 2) +
                   " m from the floor of the camera's nominal pose (at most " + format_number(opt.max_height_m, 2) +
                   " m); a table or load fills the view";
    res.cameras.push_back(gc);
  }
  const auto& r = res.cameras[static_cast<std::size_t>(res.reference)];
  if (r.refusal.empty()) res.ground.coeffs = r.plane_world;
  return res;
}

namespace {

// The 3D point of a clicked pixel: the median depth of its neighbourhood (against noise and
// dropouts), deprojected at the clicked, possibly sub-pixel, position.
Result<Eigen::Vector3d> keypoint_3d(const CameraView& v, const Keypoint& k, int r) {
  const Intrinsics& in = v.model.intrinsics;
  const int u = static_cast<int>(std::lround(k.u)), w = static_cast<int>(std::lround(k.v));
  const std::string what = "keypoint " + k.id + " (line " + std::to_string(k.line) + ") in camera " + k.camera + " at (" +
                           format_number(k.u, 1) + ", " + format_number(k.v, 1) + ")";
  if (u < 0 || w < 0 || u >= in.width || w >= in.height)
    return fail(what + ": outside the " + std::to_string(in.width) + "x" + std::to_string(in.height) + " image");
  std::vector<int> d;
  for (int y = std::max(0, w - r); y <= std::min(in.height - 1, w + r); ++y)
    for (int x = std::max(0, u - r); x <= std::min(in.width - 1, u + r); ++x)
      if (const int z = v.frame.depth.at(x, y); z > 0) d.push_back(z);
  const int need = std::max(3, (2 * r + 1) * (2 * r + 1) / 3);
  if (static_cast<int>(d.size()) < need)
    return fail(what + ": no depth there (" + std::to_string(d.size()) + " of " + std::to_string((2 * r + 1) * (2 * r + 1)) +
                " pixels around it have depth, needs " + std::to_string(need) + "); pick a point on a surface the camera sees");
  const double z = median_inplace(std::span<int>(d)) / 1000.0;
  return Eigen::Vector3d((k.u - in.cx) * z / in.fx, (k.v - in.cy) * z / in.fy, z);
}

}  // namespace

Result<Calibration> calibrate_extrinsics(std::span<const CameraView> views, std::span<const Keypoint> keypoints,
                                         const ExtrinsicsOptions& opt) {
  if (views.size() < 2) return fail("extrinsics need at least two cameras");
  const int ref = opt.reference >= 0 ? opt.reference : default_reference(views);
  std::map<std::string, int> index;
  std::string names;
  for (std::size_t i = 0; i < views.size(); ++i) {
    index[views[i].model.name] = static_cast<int>(i);
    names += (i ? ", " : "") + views[i].model.name;
  }
  // id -> camera -> camera-frame point
  std::map<std::string, std::map<int, Eigen::Vector3d>> obs;
  for (const auto& k : keypoints) {
    auto it = index.find(k.camera);
    if (it == index.end())
      return fail("keypoint " + k.id + " (line " + std::to_string(k.line) + "): camera \"" + k.camera +
                  "\" is not in the capture (cameras: " + names + ")");
    PALVOL_TRY(p, keypoint_3d(views[static_cast<std::size_t>(it->second)], k, opt.median_radius_px));
    obs[k.id][it->second] = p;
  }
  Calibration cal = start(views, ref, "manual");
  std::vector<Pose> poses(views.size());
  std::vector<bool> posed(views.size(), false);
  poses[static_cast<std::size_t>(ref)] = views[static_cast<std::size_t>(ref)].model.camera_to_world;
  posed[static_cast<std::size_t>(ref)] = true;
  for (std::size_t round = 1; round < views.size(); ++round) {
    // The unposed camera sharing the most keypoints with posed ones goes next (the reference
    // first, then chains through cameras already solved).
    int best = -1, best_n = -1;
    for (std::size_t c = 0; c < views.size(); ++c) {
      if (posed[c]) continue;
      int n = 0;
      for (const auto& [id, m] : obs)
        if (m.count(static_cast<int>(c)))
          for (const auto& [cam, p] : m)
            if (posed[static_cast<std::size_t>(cam)]) {
              ++n;
              break;
            }
      if (n > best_n) best_n = n, best = static_cast<int>(c);
    }
    const std::string name = views[static_cast<std::size_t>(best)].model.name;
    if (best_n < 3)
      return fail("camera " + name + ": only " + std::to_string(best_n) +
                  " keypoints shared with already posed cameras; Arun's SVD needs at least 3");
    std::vector<Eigen::Vector3d> src, dst;
    std::vector<std::string> ids;
    for (const auto& [id, m] : obs) {
      auto it = m.find(best);
      if (it == m.end()) continue;
      // Prefer the reference's observation; otherwise any posed camera's.
      const Eigen::Vector3d* world_src = nullptr;
      int from = -1;
      for (const auto& [cam, p] : m)
        if (posed[static_cast<std::size_t>(cam)] && (from < 0 || cam == ref)) from = cam, world_src = &p;
      if (!world_src) continue;
      src.push_back(it->second);
      dst.push_back(poses[static_cast<std::size_t>(from)] * *world_src);
      ids.push_back(id);
    }
    // Collinear points leave the rotation about their line free (Arun's SVD is degenerate).
    Eigen::Vector3d mean = Eigen::Vector3d::Zero();
    for (const auto& p : src) mean += p;
    mean /= static_cast<double>(src.size());
    Eigen::MatrixXd m(static_cast<Eigen::Index>(src.size()), 3);
    for (std::size_t i = 0; i < src.size(); ++i) m.row(static_cast<Eigen::Index>(i)) = (src[i] - mean).transpose();
    const Eigen::Vector3d sv = Eigen::JacobiSVD<Eigen::MatrixXd>(m).singularValues();
    const double spread = sv[1] / std::sqrt(static_cast<double>(src.size()));
    if (spread < opt.min_spread_m)
      return fail("camera " + name + ": its " + std::to_string(src.size()) + " keypoints are collinear (RMS " +
                  format_number(spread * 1000, 1) + " mm off their common line, needs " +
                  format_number(opt.min_spread_m * 1000, 0) + " mm); add points off that line");
    PALVOL_TRY(T, detail::arun(src, dst));
    double ss = 0, worst = 0;
    std::string worst_id;
    for (std::size_t i = 0; i < src.size(); ++i) {
      const double e = (T * src[i] - dst[i]).norm();
      ss += e * e;
      if (e > worst) worst = e, worst_id = ids[i];
    }
    CameraCalibration& cc = cal.cameras[static_cast<std::size_t>(best)];
    cc.keypoints = static_cast<int>(src.size());
    cc.residual_rms_mm = std::sqrt(ss / static_cast<double>(src.size())) * 1000.0;
    if (cc.residual_rms_mm > opt.max_residual_mm)
      return fail("camera " + name + ": keypoint residual RMS " + format_number(cc.residual_rms_mm, 1) +
                  " mm is above the bound " + format_number(opt.max_residual_mm, 1) + " mm (worst: " + worst_id + ", " +
                  format_number(worst * 1000, 1) + " mm); a keypoint is mislabelled or misplaced");
    poses[static_cast<std::size_t>(best)] = T;
    posed[static_cast<std::size_t>(best)] = true;
  }
  PALVOL_CHECK(refine_icp(views, poses, ref, opt.icp, cal.cameras));
  for (std::size_t c = 0; c < views.size(); ++c) cal.cameras[c].camera_to_world = poses[c];
  PALVOL_TRY(g, fused_ground(views, poses, ref, opt.ground));
  cal.ground = g;
  return cal;
}

// ---- automatic from a reference box ------------------------------------------------------------

namespace {

struct BoxFrame {
  Pose box_to_camera = Pose::Identity();
  int planes = 0;
  double rms_mm = 0;
};

// The box's frame (x along its length, z up, origin at the centre of its bottom face) in one
// camera's frame, from the planes it sees: the floor gives "up" and height, the vertical faces
// give the yaw and the position across each face, the top face's extent fills in what no face
// fixes.
Result<BoxFrame> box_in_camera(const CameraView& v, const Target& t) {
  const std::string who = "camera " + v.model.name + ": ";
  const auto pts = deproject(v, v.model.intrinsics.width > 320 ? 2 : 1);
  const double sigma = depth_noise_m(v);
  PALVOL_TRY(floor, detail::ransac_plane(pts, std::max(0.01, 2.5 * sigma)));
  Eigen::Vector4d fp = towards_camera(floor.plane);
  Eigen::Vector3d up = fp.head<3>();
  Eigen::Vector3d e1 = up.unitOrthogonal(), e2 = up.cross(e1);
  Eigen::Vector3d origin = -fp[3] * up;  // the camera's foot on the floor
  const double L = t.size.x(), W = t.size.y(), H = t.size.z();
  std::vector<Eigen::Vector3f> cand;
  for (const auto& p : pts) {
    const double h = up.dot(p.cast<double>()) + fp[3];
    if (h > std::max(0.03, 4 * sigma) && h < H + std::max(0.04, 3 * sigma)) cand.push_back(p);
  }
  if (cand.size() < 200)
    return fail(who + "the target box is not in view (" + std::to_string(cand.size()) + " points above the floor)");
  // Keep the points near the bulk of what stands on the floor (the box, not distant clutter).
  std::vector<double> xs, ys;
  for (const auto& p : cand) {
    const Eigen::Vector3d q = p.cast<double>() - origin;
    xs.push_back(q.dot(e1));
    ys.push_back(q.dot(e2));
  }
  const double mx = quantile(xs, 0.5), my = quantile(ys, 0.5), keep = std::hypot(L, W) * 0.5 + 0.15;
  std::vector<Eigen::Vector3f> top, sides;
  std::vector<Eigen::Vector2d> top2;
  for (std::size_t i = 0; i < cand.size(); ++i) {
    if (std::hypot(xs[i] - mx, ys[i] - my) > keep) continue;
    const double h = up.dot(cand[i].cast<double>()) + fp[3];
    if (std::abs(h - H) < std::max(0.02, 2 * sigma)) {
      top.push_back(cand[i]);
      top2.emplace_back(xs[i], ys[i]);
    } else if (h > std::max(0.04, 4 * sigma) && h < H - std::max(0.03, 2 * sigma)) {
      sides.push_back(cand[i]);
    }
  }
  if (top2.size() < 50)
    return fail(who + "no top face at the target's height " + format_number(H, 3) + " m (" + std::to_string(top2.size()) +
                " points); is the target file's size right?");
  if (sigma > 0.01) {
    // A noisy camera (the ToF, 2-3 cm on the dark floor, less on the brighter, nearer box top):
    // "up" from the box's top face, the floor parallel to it H below. In the simulator the ToF's
    // floor normal was off by 0.3° even in the empty arch.
    auto tf = detail::ransac_plane(top, std::max(0.01, 2.0 * sigma));
    if (tf && tf->inliers.size() > 50) {
      const Eigen::Vector4d tp = towards_camera(tf->plane);
      fp << tp.head<3>(), tp[3] + H;
      up = fp.head<3>();
      e1 = up.unitOrthogonal();
      e2 = up.cross(e1);
      origin = -fp[3] * up;
      top2.clear();
      for (const auto& p : top) {
        const Eigen::Vector3d q = p.cast<double>() - origin;
        top2.emplace_back(q.dot(e1), q.dot(e2));
      }
    }
  }
  BoxFrame bf;
  bf.planes = 2;  // floor and top
  // Vertical faces: planes parallel to "up", at most two are visible from one camera.
  struct Face {
    Eigen::Vector2d n;  // outward (towards the camera), floor-frame 2D
    double offset = 0;  // n · x for points of the face
    double extent = 0;  // horizontal length of the face
    int inliers = 0;
  };
  std::vector<Face> faces;
  std::vector<Eigen::Vector3f> rest = sides;
  double rms_sum = floor.rms_m;
  for (int k = 0; k < 2 && rest.size() > 300; ++k) {
    auto f = detail::ransac_plane(rest, 0.008, up.cast<float>(), 6.0);
    if (!f || f->inliers.size() < 300) break;
    const Eigen::Vector4d pl = towards_camera(f->plane);
    Face face;
    face.n = Eigen::Vector2d(pl.head<3>().dot(e1), pl.head<3>().dot(e2)).normalized();
    const Eigen::Vector2d tan(-face.n.y(), face.n.x());
    std::vector<double> along, off;
    for (int i : f->inliers) {
      const Eigen::Vector3d q = rest[static_cast<std::size_t>(i)].cast<double>() - origin;
      const Eigen::Vector2d q2(q.dot(e1), q.dot(e2));
      along.push_back(tan.dot(q2));
      off.push_back(face.n.dot(q2));
    }
    face.offset = quantile(off, 0.5);
    face.extent = quantile(along, 0.995) - quantile(along, 0.005);
    face.inliers = static_cast<int>(f->inliers.size());
    faces.push_back(face);
    rms_sum += f->rms_m;
    ++bf.planes;
    std::vector<Eigen::Vector3f> next;
    std::vector<bool> in(rest.size(), false);
    for (int i : f->inliers) in[static_cast<std::size_t>(i)] = true;
    for (std::size_t i = 0; i < rest.size(); ++i)
      if (!in[i]) next.push_back(rest[i]);
    rest.swap(next);
  }
  bf.rms_mm = rms_sum / (bf.planes - 1) * 1000.0;
  // The box's length axis u1 (2D).
  Eigen::Vector2d u1;
  if (!faces.empty()) {
    const Face& f = faces[0];
    // A face as long as the box's width is an end face: its normal is the length axis.
    u1 = std::abs(f.extent - W) < std::abs(f.extent - L) ? f.n : Eigen::Vector2d(-f.n.y(), f.n.x());
  } else {
    // Only the top face (the top camera): its principal axis is the length (L > W).
    Eigen::Vector2d m = Eigen::Vector2d::Zero();
    for (const auto& q : top2) m += q;
    m /= static_cast<double>(top2.size());
    Eigen::Matrix2d cov = Eigen::Matrix2d::Zero();
    for (const auto& q : top2) cov += (q - m) * (q - m).transpose();
    Eigen::SelfAdjointEigenSolver<Eigen::Matrix2d> es(cov);
    u1 = es.eigenvectors().col(1);
  }
  const Eigen::Vector2d u2(-u1.y(), u1.x());
  // Centre along each axis: from a face when one faces that axis, else the top face's mid-extent.
  Eigen::Vector2d c;
  for (int a = 0; a < 2; ++a) {
    const Eigen::Vector2d ax = a == 0 ? u1 : u2;
    const double half = (a == 0 ? L : W) / 2;
    std::vector<double> proj;
    for (const auto& q : top2) proj.push_back(ax.dot(q));
    double centre = 0.5 * (quantile(proj, 0.005) + quantile(proj, 0.995));
    int best_in = 0;
    for (const Face& f : faces) {
      const double cosang = f.n.dot(ax);
      if (std::abs(cosang) < 0.9 || f.inliers <= best_in) continue;
      best_in = f.inliers;
      // The face lies at offset along its outward normal; the centre is half the box behind it.
      centre = cosang > 0 ? f.offset - half : -(f.offset - half);
    }
    c[a] = centre;
  }
  const Eigen::Vector3d U1 = (u1.x() * e1 + u1.y() * e2).normalized();
  const Eigen::Vector3d U2 = up.cross(U1);
  bf.box_to_camera.linear().col(0) = U1;
  bf.box_to_camera.linear().col(1) = U2;
  bf.box_to_camera.linear().col(2) = up;
  bf.box_to_camera.translation() = origin + c[0] * (u1.x() * e1 + u1.y() * e2) + c[1] * (u2.x() * e1 + u2.y() * e2);
  return bf;
}

}  // namespace

Result<Calibration> calibrate_auto(std::span<const CameraView> views, const Target& target, const ExtrinsicsOptions& opt) {
  if (views.size() < 2) return fail("extrinsics need at least two cameras");
  if (target.size.minCoeff() <= 0) return fail("target: size must be positive");
  const int ref = opt.reference >= 0 ? opt.reference : default_reference(views);
  Calibration cal = start(views, ref, "auto");
  std::vector<BoxFrame> boxes;
  for (const auto& v : views) {
    PALVOL_TRY(b, box_in_camera(v, target));
    boxes.push_back(b);
  }
  std::vector<Pose> poses(views.size());
  const Pose& Pref = views[static_cast<std::size_t>(ref)].model.camera_to_world;
  const bool square = std::abs(target.size.x() - target.size.y()) < 0.05;
  for (std::size_t c = 0; c < views.size(); ++c) {
    cal.cameras[c].keypoints = boxes[c].planes;
    cal.cameras[c].residual_rms_mm = boxes[c].rms_mm;
    if (static_cast<int>(c) == ref) {
      poses[c] = Pref;
      continue;
    }
    // A box looks the same turned by 180° (90° when square): of the poses that fit, take the one
    // nearest the capture's nominal pose (the installation drawing's).
    double best = 1e9;
    for (int k = 0; k < 4; k += square ? 1 : 2) {
      const Pose turn(Eigen::AngleAxisd(k * M_PI / 2, Eigen::Vector3d::UnitZ()));
      const Pose cand = Pref * boxes[static_cast<std::size_t>(ref)].box_to_camera * turn * boxes[c].box_to_camera.inverse();
      const double d = rotation_deg(cand, views[c].model.camera_to_world);
      if (d < best) best = d, poses[c] = cand;
    }
  }
  PALVOL_CHECK(refine_icp(views, poses, ref, opt.icp, cal.cameras));
  for (std::size_t c = 0; c < views.size(); ++c) cal.cameras[c].camera_to_world = poses[c];
  PALVOL_TRY(g, fused_ground(views, poses, ref, opt.ground));
  cal.ground = g;
  return cal;
}

// ---- drift check -------------------------------------------------------------------------------

std::vector<PairResidual> overlap_residuals(std::span<const CameraView> views, std::span<const Pose> poses,
                                            const IcpOptions& opt) {
  std::vector<std::vector<Eigen::Vector3f>> clouds;
  for (std::size_t c = 0; c < views.size(); ++c) clouds.push_back(world_cloud(views[c], poses[c], opt));
  std::vector<PairResidual> out;
  for (std::size_t a = 0; a < views.size(); ++a)
    for (std::size_t b = a + 1; b < views.size(); ++b) {
      PairResidual r;
      r.a = static_cast<int>(a);
      r.b = static_cast<int>(b);
      const auto d = detail::point_to_plane(clouds[a], clouds[b], 0.03);
      r.overlap_points = static_cast<int>(d.size());
      if (!d.empty()) {
        r.median_mm = quantile(d, 0.5) * 1000.0;
        double ss = 0;
        for (double x : d) ss += x * x;
        r.rms_mm = std::sqrt(ss / static_cast<double>(d.size())) * 1000.0;
      }
      out.push_back(r);
    }
  return out;
}

}  // namespace palvol::calib
