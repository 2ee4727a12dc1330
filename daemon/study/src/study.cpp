// The sensor study: precision, accuracy and interference of one camera (paper §2, Figs. 4-11).
#include "palvol/study/study.hpp"

#include "palvol/base/numeric.hpp"
#include "palvol/hal/sim/renderer.hpp"

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <numeric>
#include <span>
#include <string>

namespace palvol::study {

namespace {

std::string size_text(const Intrinsics& k) { return std::to_string(k.width) + "x" + std::to_string(k.height); }

// Reorders `sigmas` (the median).
RegionStats region(std::vector<double>& sigmas) {
  RegionStats r;
  r.pixels = static_cast<int>(sigmas.size());
  if (sigmas.empty()) return r;
  r.mean_sigma_mm = std::accumulate(sigmas.begin(), sigmas.end(), 0.0) / static_cast<double>(sigmas.size());
  r.median_sigma_mm = median_inplace(std::span<double>(sigmas));
  return r;
}

// Ray of pixel (u, v) in the camera frame, z = 1: its hit distance is the depth along the axis.
Eigen::Vector3d ray(const Intrinsics& k, int u, int v) { return {(u - k.cx) / k.fx, (v - k.cy) / k.fy, 1.0}; }

// The target as a camera-frame plane n·p + d = 0.
Eigen::Vector4d camera_plane(const Target& t, const CameraModel& m) {
  if (t.distance_m) return {0.0, 0.0, 1.0, -*t.distance_m};
  const Eigen::Vector4d& w = *t.world_plane;
  const Eigen::Matrix3d R = m.camera_to_world.linear();
  const Eigen::Vector3d o = m.camera_to_world.translation();
  const Eigen::Vector3d n = R.transpose() * w.head<3>();
  return {n.x(), n.y(), n.z(), w[3] + w.head<3>().dot(o)};
}

std::string target_text(const Target& t) {
  if (t.distance_m) return "target at " + format_number(*t.distance_m, 3) + " m";
  const auto& p = *t.world_plane;
  return "target plane " + format_number(p[0], 4) + "," + format_number(p[1], 4) + "," + format_number(p[2], 4) + "," +
         format_number(p[3], 4);
}

}  // namespace

Result<Eigen::Vector4d> parse_plane(const std::string& text) {
  Eigen::Vector4d p;
  std::size_t pos = 0;
  for (int i = 0; i < 4; ++i) {
    const std::size_t end = text.find(',', pos);
    const std::string item = text.substr(pos, end == std::string::npos ? std::string::npos : end - pos);
    char* stop = nullptr;
    const double v = std::strtod(item.c_str(), &stop);
    if (item.empty() || *stop != '\0' || !std::isfinite(v) || (i < 3) != (end != std::string::npos))
      return fail("option --target-plane: expected four numbers a,b,c,d (world frame, a·x + b·y + c·z + d = 0), got \"" + text +
                  "\"");
    p[i] = v;
    pos = end + 1;
  }
  const double norm = p.head<3>().norm();
  if (norm < 1e-9) return fail("option --target-plane: the normal (a, b, c) must not be zero, got \"" + text + "\"");
  return Eigen::Vector4d(p / norm);
}

void PixelStats::reset(int width, int height, bool with_amplitude) {
  w_ = width, h_ = height, frames_ = 0;
  const std::size_t n = static_cast<std::size_t>(width) * height;
  n_.assign(n, 0);
  mean_.assign(n, 0.0);
  m2_.assign(n, 0.0);
  amp_.assign(with_amplitude ? n : 0, 0.0);
}

void PixelStats::add(const std::uint16_t* depth, const std::uint16_t* amplitude) {
  ++frames_;
  const std::size_t n = n_.size();
  for (std::size_t i = 0; i < n; ++i) {
    if (depth[i] == 0) continue;  // no data: counted as a dropout, not as a sample
    const double x = depth[i];
    const std::uint32_t k = ++n_[i];
    // Welford's update: numerically stable, one pass, no frame buffer.
    const double delta = x - mean_[i];
    mean_[i] += delta / k;
    m2_[i] += delta * (x - mean_[i]);
    if (!amp_.empty() && amplitude) amp_[i] += (amplitude[i] - amp_[i]) / k;
  }
}

Result<> PrecisionStudy::add(const Capture& capture, const std::string& source) {
  const CameraCapture* cam = nullptr;
  std::string names;
  for (const auto& c : capture.cameras) names += (names.empty() ? "" : ", ") + c.model.name;
  if (camera_.empty()) {
    if (capture.cameras.size() != 1)
      return fail(source + ": has " + std::to_string(capture.cameras.size()) + " cameras (" + names +
                  "); choose one with --camera NAME");
    cam = &capture.cameras[0];
  } else {
    for (const auto& c : capture.cameras)
      if (c.model.name == camera_) cam = &c;
    if (!cam) return fail(source + ": no camera \"" + camera_ + "\" (it has: " + names + ")");
  }
  const CameraModel& m = cam->model;
  if (!model_) {
    model_ = m;
    first_source_ = source;
    stats_.reset(m.intrinsics.width, m.intrinsics.height, m.technology == Technology::TimeOfFlight && m.has_intensity);
  } else {
    // One static camera: mixing cameras or poses would turn their differences into "noise".
    const CameraModel& f = *model_;
    const std::string mixed = ": captures of different cameras are mixed; a study needs N frames of one camera";
    if (m.name != f.name)
      return fail(source + ": camera \"" + m.name + "\" but " + first_source_ + " has \"" + f.name + "\"" + mixed);
    if (m.intrinsics.width != f.intrinsics.width || m.intrinsics.height != f.intrinsics.height)
      return fail(source + ": camera \"" + m.name + "\" is " + size_text(m.intrinsics) + " but in " + first_source_ + " it is " +
                  size_text(f.intrinsics) + mixed);
    if (m.technology != f.technology)
      return fail(source + ": camera \"" + m.name + "\" has another technology than in " + first_source_ + mixed);
    const auto rel = [](double a, double b) { return std::abs(a - b) > 1e-6 * std::max(1.0, std::abs(b)); };
    if (rel(m.intrinsics.fx, f.intrinsics.fx) || rel(m.intrinsics.fy, f.intrinsics.fy) || rel(m.intrinsics.cx, f.intrinsics.cx) ||
        rel(m.intrinsics.cy, f.intrinsics.cy))
      return fail(source + ": camera \"" + m.name + "\" has other intrinsics than in " + first_source_ + mixed);
    if ((m.camera_to_world.translation() - f.camera_to_world.translation()).norm() > 1e-3 ||
        (m.camera_to_world.linear() - f.camera_to_world.linear()).norm() > 1e-4)
      return fail(source + ": camera \"" + m.name + "\" has another pose than in " + first_source_ +
                  "; the study needs a static camera and scene");
  }
  stats_.add(cam->depth.data(), stats_.has_amplitude() && !cam->intensity.empty() ? cam->intensity.data() : nullptr);
  return {};
}

Result<> PrecisionStudy::add_file(const std::filesystem::path& dir) {
  PALVOL_TRY(capture, read_capture(dir));
  return add(capture, dir.string());
}

Result<Precision> PrecisionStudy::finish(const std::optional<Target>& target) const {
  if (stats_.frames() < 2)
    return fail("a precision study needs at least 2 frames of the camera, got " + std::to_string(stats_.frames()) +
                " (the paper used 100, §2.1)");
  Precision p;
  p.model = *model_;
  p.camera = model_->name;
  p.technology = model_->technology;
  p.frames = stats_.frames();
  p.width = stats_.width();
  p.height = stats_.height();
  const std::size_t n = static_cast<std::size_t>(p.width) * p.height;
  p.mean_mm.assign(n, kNaN);
  p.sigma_mm.assign(n, kNaN);
  p.expected_mm.assign(n, kNaN);
  p.count.assign(n, 0);
  p.analysed.assign(n, 0);
  p.contour.assign(n, 0);
  p.ever_dropped.assign(n, 0);
  if (stats_.has_amplitude()) p.amplitude.assign(n, kNaN);
  for (std::size_t i = 0; i < n; ++i) {
    p.count[i] = stats_.count(i);
    p.ever_dropped[i] = stats_.count(i) < static_cast<std::uint32_t>(p.frames);
    if (stats_.count(i) < 2) continue;
    ++p.pixels_with_data;
    p.mean_mm[i] = static_cast<float>(stats_.mean(i));
    p.sigma_mm[i] = static_cast<float>(std::sqrt(stats_.variance(i)));
    if (stats_.has_amplitude()) p.amplitude[i] = static_cast<float>(stats_.amplitude(i));
  }
  const Intrinsics& k = p.model.intrinsics;
  if (target) {
    p.has_target = true;
    p.plane_cam = camera_plane(*target, p.model);
    int meets = 0;
    std::vector<double> deviation;
    for (int v = 0; v < p.height; ++v)
      for (int u = 0; u < p.width; ++u) {
        const std::size_t i = static_cast<std::size_t>(v) * p.width + u;
        const double denom = p.plane_cam.head<3>().dot(ray(k, u, v));
        if (std::abs(denom) < 1e-12) continue;
        const double t = -p.plane_cam[3] / denom;
        if (!(t > 0) || t > 1000) continue;
        ++meets;
        p.expected_mm[i] = static_cast<float>(t * 1000.0);
        if (std::isnan(p.mean_mm[i])) continue;
        const double dev = std::abs(p.mean_mm[i] - t * 1000.0) / (t * 1000.0);
        deviation.push_back(dev);
        if (dev <= target->tolerance) p.analysed[i] = 1;
      }
    if (meets == 0)
      return fail(target_text(*target) + ": no pixel of camera \"" + p.camera +
                  "\" looks at it (the plane lies behind the camera or parallel to its view)");
    if (std::find(p.analysed.begin(), p.analysed.end(), 1) == p.analysed.end()) {
      const std::string why = deviation.empty()
                                  ? "none of them has data"
                                  : "the closest mean depth is " +
                                        format_number(*std::min_element(deviation.begin(), deviation.end()) * 100, 1) +
                                        " % off the plane";
      return fail(target_text(*target) + ": no pixel of camera \"" + p.camera + "\" sees it: " + std::to_string(meets) +
                  " pixels look at the plane but " + why + " (tolerance " + format_number(target->tolerance * 100, 1) +
                  " %); check the plane's frame (world, metres) and sign");
    }
  } else {
    for (std::size_t i = 0; i < n; ++i) p.analysed[i] = p.count[i] >= 2;
  }
  // Contours (paper Fig. 5: variability concentrates there): analysed pixels within 2 px of a
  // pixel that is not analysed (a depth jump off the target, a hole, the target's silhouette).
  for (int v = 0; v < p.height; ++v)
    for (int u = 0; u < p.width; ++u) {
      const std::size_t i = static_cast<std::size_t>(v) * p.width + u;
      if (!p.analysed[i]) continue;
      bool edge = false;
      for (int dv = -2; dv <= 2 && !edge; ++dv)
        for (int du = -2; du <= 2 && !edge; ++du) {
          const int x = u + du, y = v + dv;
          if (x < 0 || y < 0 || x >= p.width || y >= p.height) continue;
          const std::size_t j = static_cast<std::size_t>(y) * p.width + x;
          // Without a target a contour is also a depth jump of more than 3 % between neighbours.
          edge = !p.analysed[j] || (!p.has_target && std::abs(p.mean_mm[j] - p.mean_mm[i]) > 0.03f * p.mean_mm[i]);
        }
      p.contour[i] = edge;
    }
  std::vector<double> all, centre, border, interior, contours;
  double err = 0, sq = 0, depth = 0, amp = 0;
  int dropped = 0;
  for (int v = 0; v < p.height; ++v)
    for (int u = 0; u < p.width; ++u) {
      const std::size_t i = static_cast<std::size_t>(v) * p.width + u;
      if (!p.analysed[i]) continue;
      const double s = p.sigma_mm[i];
      all.push_back(s);
      if (3 * u >= p.width && 3 * u < 2 * p.width && 3 * v >= p.height && 3 * v < 2 * p.height) centre.push_back(s);
      if (10 * u < p.width || 10 * u >= 9 * p.width || 10 * v < p.height || 10 * v >= 9 * p.height) border.push_back(s);
      (p.contour[i] ? contours : interior).push_back(s);
      dropped += p.ever_dropped[i];
      if (!p.amplitude.empty()) amp += p.amplitude[i];
      if (p.has_target) {
        const double bias = p.mean_mm[i] - p.expected_mm[i];
        err += bias;
        // Every sample's squared error: bias² plus the pixel's population variance.
        sq += bias * bias + stats_.m2(i) / stats_.count(i);
        depth += p.expected_mm[i];
      }
    }
  const double m = static_cast<double>(all.size());
  p.all = region(all);
  p.centre = region(centre);
  p.border = region(border);
  p.interior = region(interior);
  p.contours = region(contours);
  p.dropout_pct = 100.0 * dropped / m;
  p.mean_amplitude = amp / m;
  if (p.has_target) {
    p.mean_error_mm = err / m;
    p.rms_error_mm = std::sqrt(sq / m);
    p.target_depth_mm = depth / m;
  }
  return p;
}

Result<Precision> precision_of(const std::vector<std::string>& dirs, const std::string& camera,
                               const std::optional<Target>& target) {
  PrecisionStudy study(camera);
  for (const auto& d : dirs) PALVOL_CHECK(study.add_file(d));
  return study.finish(target);
}

double model_sigma_mm(const Precision& p, std::size_t i) {
  if (std::isnan(p.mean_mm[i])) return std::nan("");
  const int u = static_cast<int>(i % static_cast<std::size_t>(p.width)),
            v = static_cast<int>(i / static_cast<std::size_t>(p.width));
  const Eigen::Vector3d d = ray(p.model.intrinsics, u, v);
  if (p.technology == Technology::StructuredLight) {
    // Incidence from the target's normal when known; below 60° Nguyen's σz does not depend on it.
    double theta = 0;
    if (p.has_target) theta = std::acos(std::min(1.0, std::abs(p.plane_cam.head<3>().normalized().dot(d.normalized()))));
    return sim::nguyen_sigma_z(p.mean_mm[i] / 1000.0, theta) * 1000.0;
  }
  if (p.amplitude.empty() || std::isnan(p.amplitude[i])) return std::nan("");
  // The range noise along the ray, seen as depth along the axis: times cos of the off-axis angle.
  return sim::tof_sigma_range(p.amplitude[i]) / d.norm() * 1000.0;
}

Result<Interference> compare(Precision alone, Precision together) {
  if (alone.camera != together.camera)
    return fail("the alone captures are of camera \"" + alone.camera + "\" and the together captures of \"" + together.camera +
                "\": an interference study compares one camera");
  if (alone.width != together.width || alone.height != together.height)
    return fail("the alone captures are " + std::to_string(alone.width) + "x" + std::to_string(alone.height) +
                " and the together captures " + std::to_string(together.width) + "x" + std::to_string(together.height));
  Interference r;
  const int w = alone.width, h = alone.height;
  const std::size_t n = static_cast<std::size_t>(w) * h;
  r.sigma_change_mm.assign(n, kNaN);
  r.affected.assign(n, 0);
  double sa = 0, st = 0, dz = 0;
  int da = 0, dt = 0, seen_a = 0, seen_t = 0;
  for (std::size_t i = 0; i < n; ++i) {
    seen_a += alone.analysed[i];
    seen_t += together.analysed[i];
    da += alone.analysed[i] && alone.ever_dropped[i];
    dt += together.analysed[i] && together.ever_dropped[i];
    if (!alone.analysed[i] || !together.analysed[i]) continue;
    r.sigma_change_mm[i] = together.sigma_mm[i] - alone.sigma_mm[i];
    if (alone.contour[i] || together.contour[i]) continue;
    ++r.common_pixels;
    sa += alone.sigma_mm[i];
    st += together.sigma_mm[i];
    dz += together.mean_mm[i] - alone.mean_mm[i];
  }
  if (r.common_pixels == 0) return fail("the alone and together captures have no pixel with data in common");
  r.sigma_alone_mm = sa / r.common_pixels;
  r.sigma_together_mm = st / r.common_pixels;
  r.sigma_change_pct = (r.sigma_together_mm / r.sigma_alone_mm - 1.0) * 100.0;
  r.mean_depth_change_mm = dz / r.common_pixels;
  r.dropout_alone_pct = seen_a ? 100.0 * da / seen_a : 0;
  r.dropout_together_pct = seen_t ? 100.0 * dt / seen_t : 0;
  // Where (Figs. 10, 11): blocks whose noise or holes rose beyond chance and beyond a practical
  // margin. The variance test uses pooled variances over the block's interior pixels; with N frames
  // a pixel's sample variance has N - 1 degrees of freedom and ln(s²) a variance of about 2 / dof.
  constexpr int kBlock = 16;
  int affected_pixels = 0, common_all = 0;
  r.affected_u0 = w, r.affected_v0 = h;
  for (int by = 0; by < h; by += kBlock)
    for (int bx = 0; bx < w; bx += kBlock) {
      double va = 0, vt = 0, fa = 0, ft = 0;
      int m = 0, holes_a = 0, holes_t = 0, pixels = 0;
      for (int y = by; y < std::min(h, by + kBlock); ++y)
        for (int x = bx; x < std::min(w, bx + kBlock); ++x) {
          const std::size_t i = static_cast<std::size_t>(y) * w + x;
          if (!alone.analysed[i] || !together.analysed[i]) continue;
          ++pixels;
          holes_a += alone.ever_dropped[i];
          holes_t += together.ever_dropped[i];
          if (alone.contour[i] || together.contour[i]) continue;
          ++m;
          va += double(alone.sigma_mm[i]) * alone.sigma_mm[i] * (alone.count[i] - 1);
          vt += double(together.sigma_mm[i]) * together.sigma_mm[i] * (together.count[i] - 1);
          fa += alone.count[i] - 1;
          ft += together.count[i] - 1;
        }
      common_all += pixels;
      if (pixels < 32) continue;
      bool hit = false;
      if (m >= 32 && va > 0) {
        const double ln_f = std::log((vt / ft) / (va / fa));
        const double z = ln_f / std::sqrt(2.0 / fa + 2.0 / ft);
        hit = ln_f > 2.0 * std::log(1.10) && z > 4.0;  // σ up by more than 10 %, 4 standard errors
      }
      const double pa = double(holes_a) / pixels, pt = double(holes_t) / pixels, pp = 0.5 * (pa + pt);
      const double se = std::sqrt(std::max(pp * (1 - pp), 1e-6) * 2.0 / pixels);
      hit = hit || (pt - pa > 0.05 && (pt - pa) / se > 4.0);  // 5 points more pixels with holes
      if (!hit) continue;
      affected_pixels += pixels;
      for (int y = by; y < std::min(h, by + kBlock); ++y)
        for (int x = bx; x < std::min(w, bx + kBlock); ++x) r.affected[static_cast<std::size_t>(y) * w + x] = 1;
      r.affected_u0 = std::min(r.affected_u0, bx), r.affected_v0 = std::min(r.affected_v0, by);
      r.affected_u1 = std::max(r.affected_u1, std::min(w, bx + kBlock) - 1);
      r.affected_v1 = std::max(r.affected_v1, std::min(h, by + kBlock) - 1);
    }
  r.affected_pct = common_all ? 100.0 * affected_pixels / common_all : 0;
  r.found = r.affected_pct >= 1.0;
  r.alone = std::move(alone);
  r.together = std::move(together);
  return r;
}

Arch target_arch(Technology technology, double distance_m) {
  const Arch paper = paper_arch();
  Arch a;
  a.name = "study-target";
  // The paper's own devices (Table 1): the Xtion Pro (no colour) and the SR4000, as simulated.
  ArchCamera cam = paper.cameras[technology == Technology::StructuredLight ? 1 : 2];
  cam.model.name = technology == Technology::StructuredLight ? "xtion" : "sr4000";
  cam.model.camera_to_world = look_at({0.0, -distance_m, 1.5}, {0.0, 0.0, 1.5}, {0.0, 0.0, -1.0});
  a.cameras.push_back(cam);
  a.working_volume.min = Eigen::Vector3f(-3.0f, -1.0f, 0.0f);
  a.working_volume.max = Eigen::Vector3f(3.0f, 1.0f, 3.0f);
  return a;
}

sim::Scene target_scene(const Arch& arch, sim::MaterialId material, double distance_m) {
  sim::Scene s;
  s.name = std::string("target ") + sim::material(material).name + " at " + format_number(distance_m, 2) + " m";
  const Intrinsics& k = arch.cameras.at(0).model.intrinsics;
  sim::Solid t;
  // Front face at y = 0, facing the camera, 5 cm thick; 60 % of the view so that it has contours.
  t.half_size = Eigen::Vector3d(0.6 * distance_m * (k.width / 2.0) / k.fx, 0.025, 0.6 * distance_m * (k.height / 2.0) / k.fy);
  t.center = Eigen::Vector3d(0.0, t.half_size.y(), 1.5);
  t.material = material;
  t.color = sim::material(material).color;
  // Clutter stands still: the simulator's placement jitter moves only what the truck carries,
  // and a moving target would add its motion to the σ being measured.
  t.role = sim::Solid::Role::Clutter;
  s.solids.push_back(t);
  return s;
}

SweepPoint sweep_point(Technology technology, sim::MaterialId material, double distance_m, int frames, std::uint64_t first_seed,
                       bool keep_maps) {
  SweepPoint pt;
  pt.technology = technology;
  pt.material = material;
  pt.distance_m = distance_m;
  pt.frames = frames;
  const Arch arch = target_arch(technology, distance_m);
  const sim::Scene scene = target_scene(arch, material, distance_m);
  sim::ArchRenderer renderer(arch);
  PrecisionStudy study;
  Capture capture;
  for (int f = 0; f < frames; ++f) {
    renderer.render(scene, first_seed + static_cast<std::uint64_t>(f), capture);
    if (!study.add(capture, "seed " + std::to_string(first_seed + static_cast<std::uint64_t>(f)))) return pt;
  }
  Target target;
  target.distance_m = distance_m;
  auto p = study.finish(target);
  if (!p) return pt;  // the target is out of the camera's range or too dark for it
  pt.seen = true;
  pt.pixels = p->all.pixels;
  pt.sigma_mm = p->all.mean_sigma_mm;
  pt.median_sigma_mm = p->all.median_sigma_mm;
  pt.interior_sigma_mm = p->interior.mean_sigma_mm;
  pt.mean_error_mm = p->mean_error_mm;
  pt.dropout_pct = p->dropout_pct;
  double model = 0;
  int m = 0;
  for (std::size_t i = 0; i < p->analysed.size(); ++i)
    if (p->analysed[i] && !p->contour[i]) {
      const double s = model_sigma_mm(*p, i);
      if (std::isnan(s)) continue;
      model += s;
      ++m;
    }
  pt.model_sigma_mm = m ? model / m : std::nan("");
  if (keep_maps) pt.precision = std::move(*p);
  return pt;
}

}  // namespace palvol::study
