#include "palvol/hal/sim/renderer.hpp"

#include "rng.hpp"

#include <algorithm>
#include <cmath>
#include <complex>
#include <limits>
#include <numbers>

namespace palvol::sim {

namespace {

constexpr float kNoHit = std::numeric_limits<float>::infinity();
constexpr double kPi = std::numbers::pi;

struct Hit {
  float t = kNoHit;         // depth along the view's optical axis (ray direction has z = 1)
  std::int16_t solid = -2;  // -2 nothing, -1 floor, else index into scene.solids
  std::int8_t axis = 2;
  std::int8_t sign = 1;
};

struct View {
  Eigen::Matrix3d R;  // camera -> world rotation
  Eigen::Vector3d o;  // camera centre, world
  double fx, fy, cx, cy;
  int w, h;
};

View view_of(const CameraModel& m, int scale = 1, double fov_scale = 1.0) {
  View v;
  v.R = m.camera_to_world.linear();
  v.o = m.camera_to_world.translation();
  const auto& k = m.intrinsics;
  v.w = k.width * scale;
  v.h = k.height * scale;
  v.fx = k.fx * scale / fov_scale;
  v.fy = k.fy * scale / fov_scale;
  // With scale 2, sub-pixel (2u+i, 2v+j) sits at u + (i - 0.5)/2 of the base image.
  v.cx = (k.cx + 0.5) * scale - 0.5;
  v.cy = (k.cy + 0.5) * scale - 0.5;
  return v;
}

// Entry of the ray o + t·d (the cylinder's own frame: axis z, radius e.x, half-length e.z) into a
// cylinder; 0 when it misses or starts inside. `axis` is 2 for a cap (normal ±z, `sign`), or
// kCurvedFace for the mantle, whose normal surface() works out from the hit point.
constexpr std::int8_t kCurvedFace = 3;
double ray_cylinder(const Eigen::Vector3d& o, const Eigen::Vector3d& d, const Eigen::Vector3d& e, int& axis, int& sign) {
  double tz0 = -1e18, tz1 = 1e18;
  if (std::abs(d.z()) < 1e-12) {
    if (std::abs(o.z()) > e.z()) return 0.0;
  } else {
    tz0 = (-e.z() - o.z()) / d.z();
    tz1 = (e.z() - o.z()) / d.z();
    if (tz0 > tz1) std::swap(tz0, tz1);
  }
  const double a = d.x() * d.x() + d.y() * d.y();
  const double b = o.x() * d.x() + o.y() * d.y();  // half of the usual b
  const double c = o.x() * o.x() + o.y() * o.y() - e.x() * e.x();
  double tc0 = -1e18, tc1 = 1e18;
  if (a < 1e-18) {
    if (c > 0) return 0.0;
  } else {
    const double disc = b * b - a * c;
    if (disc < 0) return 0.0;
    const double q = std::sqrt(disc);
    tc0 = (-b - q) / a;
    tc1 = (-b + q) / a;
  }
  const double t0 = std::max(tz0, tc0), t1 = std::min(tz1, tc1);
  if (t0 > t1 || t0 <= 0.0) return 0.0;
  if (tz0 >= tc0) {
    axis = 2;
    sign = d.z() > 0 ? -1 : 1;
  } else {
    axis = kCurvedFace;
    sign = 1;
  }
  return t0;
}

// Ray casting, one primitive at a time over the pixels its projection can cover (a rasteriser
// whose per-pixel test is an exact ray/box slab intersection). `jitter` moves each pixel's sample
// (2 floats per pixel, in pixels) for structured light's lateral noise.
void trace(const View& v, const Scene& scene, std::vector<Hit>& hits, const std::vector<float>* jitter) {
  hits.assign(static_cast<std::size_t>(v.w) * v.h, Hit{});
  const float jmax = jitter ? 3.0f : 0.0f;
  auto dir = [&](int u, int r, std::size_t idx) {
    double x = u, y = r;
    if (jitter) {
      x += (*jitter)[2 * idx];
      y += (*jitter)[2 * idx + 1];
    }
    return Eigen::Vector3d((x - v.cx) / v.fx, (y - v.cy) / v.fy, 1.0);
  };
  // Floor z = 0 (concrete), out to 12 m.
  for (int r = 0; r < v.h; ++r)
    for (int u = 0; u < v.w; ++u) {
      const std::size_t i = static_cast<std::size_t>(r) * v.w + u;
      const Eigen::Vector3d dw = v.R * dir(u, r, i);
      if (dw.z() >= -1e-9) continue;
      const double t = -v.o.z() / dw.z();
      const Eigen::Vector3d p = v.o + t * dw;
      if (std::abs(p.x()) > 12 || std::abs(p.y()) > 12) continue;
      hits[i] = Hit{static_cast<float>(t), -1, 2, 1};
    }
  const Eigen::Matrix3d Rt = v.R.transpose();
  for (std::size_t s = 0; s < scene.solids.size(); ++s) {
    const Solid& b = scene.solids[s];
    const Eigen::Matrix3d M = b.rotation.transpose() * v.R;
    const Eigen::Vector3d ol = b.rotation.transpose() * (v.o - b.center);
    const Eigen::Vector3d e = b.half_size;
    // Screen rectangle of the box's corners; the whole image if a corner is behind the camera.
    int u0 = 0, u1 = v.w - 1, r0 = 0, r1 = v.h - 1;
    bool behind = false;
    double umin = 1e18, umax = -1e18, vmin = 1e18, vmax = -1e18;
    for (int c = 0; c < 8; ++c) {
      const Eigen::Vector3d q((c & 1) ? e.x() : -e.x(), (c & 2) ? e.y() : -e.y(), (c & 4) ? e.z() : -e.z());
      const Eigen::Vector3d pc = Rt * (b.center + b.rotation * q - v.o);
      if (pc.z() < 0.02) {
        behind = true;
        break;
      }
      const double pu = v.fx * pc.x() / pc.z() + v.cx, pv = v.fy * pc.y() / pc.z() + v.cy;
      umin = std::min(umin, pu), umax = std::max(umax, pu), vmin = std::min(vmin, pv), vmax = std::max(vmax, pv);
    }
    if (!behind) {
      if (umax < -jmax - 1 || vmax < -jmax - 1 || umin > static_cast<double>(v.w) + jmax ||
          vmin > static_cast<double>(v.h) + jmax)
        continue;
      u0 = std::max(0, static_cast<int>(std::floor(umin - jmax - 1)));
      u1 = std::min(v.w - 1, static_cast<int>(std::ceil(umax + jmax + 1)));
      r0 = std::max(0, static_cast<int>(std::floor(vmin - jmax - 1)));
      r1 = std::min(v.h - 1, static_cast<int>(std::ceil(vmax + jmax + 1)));
    }
    if (b.shape == Solid::Shape::Cylinder) {
      for (int r = r0; r <= r1; ++r)
        for (int u = u0; u <= u1; ++u) {
          const std::size_t i = static_cast<std::size_t>(r) * v.w + u;
          int axis = 0, sign = 1;
          const double t = ray_cylinder(ol, M * dir(u, r, i), e, axis, sign);
          if (!(t > 0.0) || t >= hits[i].t) continue;
          hits[i] = Hit{static_cast<float>(t), static_cast<std::int16_t>(s), static_cast<std::int8_t>(axis),
                        static_cast<std::int8_t>(sign)};
        }
      continue;
    }
    for (int r = r0; r <= r1; ++r)
      for (int u = u0; u <= u1; ++u) {
        const std::size_t i = static_cast<std::size_t>(r) * v.w + u;
        const Eigen::Vector3d d = M * dir(u, r, i);
        double tmin = 0.0, tmax = 1e18;
        int axis = -1;
        bool miss = false;
        for (int k = 0; k < 3; ++k) {
          if (std::abs(d[k]) < 1e-12) {
            if (std::abs(ol[k]) > e[k]) {
              miss = true;
              break;
            }
            continue;
          }
          double ta = (-e[k] - ol[k]) / d[k], tb = (e[k] - ol[k]) / d[k];
          if (ta > tb) std::swap(ta, tb);
          if (ta > tmin) tmin = ta, axis = k;
          tmax = std::min(tmax, tb);
          if (tmin > tmax) {
            miss = true;
            break;
          }
        }
        if (miss || axis < 0 || tmin >= hits[i].t) continue;
        hits[i] = Hit{static_cast<float>(tmin), static_cast<std::int16_t>(s), static_cast<std::int8_t>(axis),
                      static_cast<std::int8_t>(d[axis] > 0 ? -1 : 1)};
      }
  }
}

struct Surface {
  Eigen::Vector3d p;
  Eigen::Vector3d n;
  const Material* mat;
  Rgb8 color;
};

Surface surface(const View& v, const Scene& scene, const Hit& h, double u, double r) {
  const Eigen::Vector3d d((u - v.cx) / v.fx, (r - v.cy) / v.fy, 1.0);
  Surface s;
  s.p = v.o + v.R * d * h.t;
  if (h.solid < 0) {
    s.n = Eigen::Vector3d::UnitZ();
    s.mat = &material(MaterialId::Concrete);
    s.color = s.mat->color;
  } else {
    const Solid& b = scene.solids[static_cast<std::size_t>(h.solid)];
    if (h.axis == kCurvedFace) {
      // A cylinder's mantle: the normal points from the axis to the hit point.
      Eigen::Vector3d q = b.rotation.transpose() * (s.p - b.center);
      q.z() = 0.0;
      s.n = b.rotation * q.normalized();
    } else {
      s.n = b.rotation.col(h.axis) * h.sign;
    }
    s.mat = &material(b.material);
    s.color = b.color;
  }
  return s;
}

// Depth image rendered from an emitter (an SL projector or the ToF illumination), used as a
// shadow map: a point is lit when nothing lies between it and the emitter.
struct EmitterMap {
  View view;
  std::vector<Hit> hits;
  [[nodiscard]] bool lights(const Eigen::Vector3d& p) const {
    const Eigen::Vector3d q = view.R.transpose() * (p - view.o);
    if (q.z() <= 0.05) return false;
    const double u = view.fx * q.x() / q.z() + view.cx, r = view.fy * q.y() / q.z() + view.cy;
    const int iu = static_cast<int>(std::lround(u)), ir = static_cast<int>(std::lround(r));
    if (iu < 0 || ir < 0 || iu >= view.w || ir >= view.h) return false;
    // The farthest occluder of the 3x3 neighbourhood: tolerates the map's coarser sampling at edges.
    float farthest = 0.0f;
    for (int dy = -1; dy <= 1; ++dy)
      for (int dx = -1; dx <= 1; ++dx) {
        const int x = std::clamp(iu + dx, 0, view.w - 1), y = std::clamp(ir + dy, 0, view.h - 1);
        farthest = std::max(farthest, hits[static_cast<std::size_t>(y) * view.w + x].t);
      }
    return q.z() <= static_cast<double>(farthest) * 1.01 + 0.01;
  }
};

EmitterMap projector_map(const ArchCamera& cam, const Scene& scene) {
  EmitterMap m;
  // Half resolution, 10 % wider field than the camera so the offset projector covers its view.
  CameraModel pm = cam.model;
  pm.camera_to_world.translation() += pm.camera_to_world.linear().col(0) * cam.baseline_m;
  pm.intrinsics.width /= 2;
  pm.intrinsics.height /= 2;
  pm.intrinsics.fx /= 2.0;
  pm.intrinsics.fy /= 2.0;
  pm.intrinsics.cx = (pm.intrinsics.width - 1) / 2.0;
  pm.intrinsics.cy = (pm.intrinsics.height - 1) / 2.0;
  m.view = view_of(pm, 1, 1.1);
  trace(m.view, scene, m.hits, nullptr);
  return m;
}

constexpr double kTofCountsAt1m = 32000.0;  // amplitude of a white diffuse target at 1 m, on axis
constexpr double kTofMinAmplitude = 150.0;  // below this the camera flags the pixel as invalid

void render_structured_light(const ArchCamera& cam, int index, const Scene& scene, const SensorEffects& fx,
                             const std::vector<EmitterMap>& emitters, Rng& rng, Rng& dither, CameraCapture& out) {
  const View v = view_of(cam.model);
  const std::size_t n = static_cast<std::size_t>(v.w) * v.h;
  std::vector<Hit> truth_hits, hits;
  trace(v, scene, truth_hits, nullptr);
  if (fx.noise) {
    // Lateral noise: each pixel samples the scene 0.5 px (σ) off its centre (Kinect artefact model).
    std::vector<float> jitter(2 * n);
    for (auto& j : jitter) j = static_cast<float>(std::clamp(0.5 * rng.normal(), -2.5, 2.5));
    trace(v, scene, hits, &jitter);
  } else {
    hits = truth_hits;
  }
  out.depth.assign(n, 0);
  if (cam.model.has_color) out.color.assign(n, Rgb8{});
  const double fb = cam.model.intrinsics.fx * cam.baseline_m;  // disparity (px) = fb / z
  const Eigen::Vector3d light = Eigen::Vector3d(0.3, 0.2, 1.0).normalized();
  for (int r = 0; r < v.h; ++r)
    for (int u = 0; u < v.w; ++u) {
      const std::size_t i = static_cast<std::size_t>(r) * v.w + u;
      if (cam.model.has_color && truth_hits[i].solid != -2) {
        const Surface s = surface(v, scene, truth_hits[i], u, r);
        const double shade = 0.35 + 0.65 * std::max(0.0, s.n.dot(light));
        auto ch = [&](std::uint8_t c) {
          const double noisy = c * shade + (fx.noise ? 2.0 * rng.normal() : 0.0);
          return static_cast<std::uint8_t>(std::clamp(std::lround(noisy), 0l, 255l));
        };
        out.color[i] = Rgb8{ch(s.color.r), ch(s.color.g), ch(s.color.b)};
      }
      const Hit& h = hits[i];
      if (h.solid == -2) continue;
      double z = h.t;
      if (z < cam.min_range_m || z > cam.max_range_m) continue;
      const Surface s = surface(v, scene, h, u, r);
      const Eigen::Vector3d ray = (s.p - v.o).normalized();
      const double cos_t = std::min(1.0, std::abs(s.n.dot(ray)));
      const double theta = std::acos(cos_t);
      if (fx.material_dropout && (theta > 80.0 * kPi / 180.0 || rng.uniform() < s.mat->sl_dropout)) continue;
      if (fx.projector_shadow && !emitters[static_cast<std::size_t>(index)].lights(s.p)) continue;
      if (fx.edge_dropout) {
        // Depth is lost where the true depth jumps by more than 3 %: the pattern is cut at silhouettes.
        const float t0 = truth_hits[i].t;
        bool edge = false;
        const int du[4] = {1, -1, 0, 0}, dv[4] = {0, 0, 1, -1};
        for (int k = 0; k < 4 && !edge; ++k) {
          const int x = u + du[k], y = r + dv[k];
          if (x < 0 || y < 0 || x >= v.w || y >= v.h) continue;
          const float t1 = truth_hits[static_cast<std::size_t>(y) * v.w + x].t;
          edge = std::abs(t1 - t0) > 0.03f * std::min(t0, t1) || (t1 == kNoHit) != (t0 == kNoHit);
        }
        if (edge) continue;
      }
      double sigma_scale = 1.0;
      if (fx.interference) {
        // Another Xtion's pattern on the same surface: more variability and a few holes (§2.2, Fig. 10).
        for (std::size_t e = 0; e < emitters.size(); ++e) {
          if (static_cast<int>(e) == index || emitters[e].hits.empty()) continue;
          if (emitters[e].lights(s.p)) {
            sigma_scale += 0.5;
            if (rng.uniform() < 0.02) z = -1;
          }
        }
        if (z < 0) continue;
      }
      if (fx.noise) {
        const double sigma = nguyen_sigma_z(z, theta) * sigma_scale;
        // Nguyen's σ is of the sensor's output, quantisation included: add only the remainder.
        const double q = fx.quantisation ? z * z / fb / 8.0 : 0.0;
        // The millimetre output dithers (below) and adds 1/6 mm² on average: leave room for it too.
        const double mm2 = fx.quantisation ? 1e-6 / 6.0 : 0.0;
        const double g = std::sqrt(std::max(sigma * sigma - q * q / 12.0 - mm2, 0.09 * sigma * sigma));
        z += g * rng.normal();
      }
      if (fx.quantisation) {
        const double disparity = std::round(fb / z * 8.0) / 8.0;  // 1/8 px steps (PS1080)
        if (disparity <= 0) continue;
        z = fb / disparity;
      }
      // Rounding the quantised depth to whole millimetres again would squeeze or stretch the
      // 1/8-px steps (2-4 mm below 1.2 m) by up to half a millimetre each, so that on a flat target
      // the σ came out 13 % under or 8 % over Nguyen's depending on the distance (palvol study
      // sweep). Dithered rounding keeps the mean and makes σ follow Nguyen within ±4 % at every
      // distance. Its draws come from a stream of their own so every other draw is unchanged.
      const double zmm = z * 1000.0;
      const long mm = fx.noise && fx.quantisation ? static_cast<long>(std::floor(zmm + dither.uniform())) : std::lround(zmm);
      if (mm <= 0 || mm > 65535) continue;
      out.depth[i] = static_cast<std::uint16_t>(mm);
    }
}

void render_tof(const ArchCamera& cam, const Scene& scene, const SensorEffects& fx, const std::vector<EmitterMap>& emitters,
                Rng& rng, CameraCapture& out) {
  const View v = view_of(cam.model);
  const View vs = view_of(cam.model, 2);
  std::vector<Hit> sub;
  trace(vs, scene, sub, nullptr);
  const std::size_t n = static_cast<std::size_t>(v.w) * v.h;
  out.depth.assign(n, 0);
  out.intensity.assign(n, 0);
  // 30 MHz modulation: phase wraps every 5 m (SR4000's non-ambiguity range).
  constexpr double kWrap = 5.0;
  std::vector<double> range(n, 0.0), amplitude(n, 0.0), height(n, -1.0);
  std::vector<char> up(n, 0);
  std::vector<Eigen::Vector3d> point(n, Eigen::Vector3d::Zero());
  for (int r = 0; r < v.h; ++r)
    for (int u = 0; u < v.w; ++u) {
      const std::size_t i = static_cast<std::size_t>(r) * v.w + u;
      std::complex<double> phasor = 0;
      double rs[4], as[4];
      Surface ss[4];
      int valid = 0;
      for (int k = 0; k < 4; ++k) {
        const int su = 2 * u + (k & 1), sr = 2 * r + (k >> 1);
        const Hit& h = sub[static_cast<std::size_t>(sr) * vs.w + su];
        if (h.solid == -2) {
          rs[k] = 0, as[k] = 0;
          continue;
        }
        const Surface s = surface(vs, scene, h, su, sr);
        const Eigen::Vector3d to = s.p - v.o;
        const double dist = to.norm();
        const double cos_t = std::max(0.0, -s.n.dot(to / dist));
        // Illumination falls off towards the image border (LED cone, cos^3 of the off-axis angle).
        const double off_axis = (v.R.transpose() * to).normalized().z();
        double a = tof_amplitude(s.mat->ir_albedo, cos_t, dist) * off_axis * off_axis * off_axis;
        if (fx.specular && s.mat->specular > 0) {
          // Mirror lobe back into the co-located receiver: strongest where the surface faces the
          // camera, i.e. the glossy pallet straight below it (paper §3.3, Fig. 15).
          const double alpha = std::acos(std::min(1.0, cos_t));
          const double lobe = std::exp(-0.5 * std::pow(alpha / (2.0 * kPi / 180.0), 2));
          a += s.mat->specular * lobe * kTofCountsAt1m / (dist * dist);
        }
        rs[k] = dist, as[k] = a, ss[k] = s;
        phasor += a * std::polar(1.0, 2.0 * kPi * dist / kWrap);
        ++valid;
      }
      if (valid == 0) continue;
      // Median-range sub-sample: the pixel's primary surface.
      int order[4] = {0, 1, 2, 3};
      std::sort(order, order + 4, [&](int a, int b) { return (as[a] > 0 ? rs[a] : 1e9) < (as[b] > 0 ? rs[b] : 1e9); });
      const int primary = order[std::min(valid - 1, 1)];
      double rr, aa;
      if (fx.flying_pixels) {
        // A pixel that straddles an edge returns the phase of the summed signals: a depth between
        // the two surfaces (mixed / flying pixels).
        double ph = std::arg(phasor);
        if (ph < 0) ph += 2.0 * kPi;
        rr = ph / (2.0 * kPi) * kWrap;
        aa = std::abs(phasor) / 4.0;
      } else {
        rr = rs[primary];
        aa = as[primary];
      }
      range[i] = rr;
      amplitude[i] = aa;
      height[i] = ss[primary].p.z();
      up[i] = ss[primary].n.z() > 0.9;
      point[i] = ss[primary].p;
    }
  for (int r = 0; r < v.h; ++r)
    for (int u = 0; u < v.w; ++u) {
      const std::size_t i = static_cast<std::size_t>(r) * v.w + u;
      double rr = range[i];
      const double aa = amplitude[i];
      if (rr <= 0 || aa < kTofMinAmplitude) continue;
      if (fx.multipath && up[i]) {
        // Multipath: light bounced off a nearby taller face arrives late, so the floor of a
        // concave corner reads too far (up to 8 mm within a few pixels of the wall).
        constexpr int kWin = 4;
        double bias = 0;
        for (int dy = -kWin; dy <= kWin; ++dy)
          for (int dx = -kWin; dx <= kWin; ++dx) {
            const int x = u + dx, y = r + dy;
            if (x < 0 || y < 0 || x >= v.w || y >= v.h) continue;
            const double rise = height[static_cast<std::size_t>(y) * v.w + x] - height[i];
            if (rise < 0.02) continue;
            const double d = std::sqrt(static_cast<double>(dx * dx + dy * dy));
            bias = std::max(bias, 0.008 * std::min(1.0, rise / 0.3) * std::exp(-d / 2.0));
          }
        rr += bias;
      }
      if (fx.noise) {
        double sigma = tof_sigma_range(aa);
        if (fx.interference) {
          // An Xtion pattern on the surface adds a little variability to the SR4000 (§2.2, Fig. 8).
          for (const auto& e : emitters)
            if (!e.hits.empty() && e.lights(point[i])) sigma *= 1.15;
        }
        rr += sigma * rng.normal();
      }
      if (rr < cam.min_range_m || rr > cam.max_range_m) continue;
      const Eigen::Vector3d d((u - v.cx) / v.fx, (r - v.cy) / v.fy, 1.0);
      const long mm = std::lround(rr / d.norm() * 1000.0);
      if (mm <= 0 || mm > 65535) continue;
      out.depth[i] = static_cast<std::uint16_t>(mm);
      const double inten = aa * (fx.noise ? 1.0 + 0.01 * rng.normal() : 1.0);
      out.intensity[i] = static_cast<std::uint16_t>(std::clamp(std::lround(inten), 1l, 65535l));
    }
}

}  // namespace

double nguyen_sigma_z(double z, double theta) {
  double s = 0.0012 + 0.0019 * (z - 0.4) * (z - 0.4);
  const double lim = 60.0 * kPi / 180.0;
  if (theta > lim) {
    const double t = std::min(theta, 85.0 * kPi / 180.0);
    s += 0.0001 * t * t / (std::sqrt(z) * (kPi / 2 - t) * (kPi / 2 - t));
  }
  return s;
}

double tof_amplitude(double rho, double cos_theta, double range_m) {
  return kTofCountsAt1m * rho * cos_theta / (range_m * range_m);
}

double tof_sigma_range(double amplitude_counts) {
  const double ref = tof_amplitude(1.0, 1.0, 2.0);
  return std::clamp(0.004 * ref / std::max(amplitude_counts, 1.0), 0.0015, 0.5);
}

void trace_camera(const CameraModel& camera, const Scene& scene, int step, SolidTrace& out) {
  step = std::max(step, 1);
  View v;
  v.R = camera.camera_to_world.linear();
  v.o = camera.camera_to_world.translation();
  const auto& k = camera.intrinsics;
  v.w = std::max(1, k.width / step);
  v.h = std::max(1, k.height / step);
  v.fx = k.fx / step;
  v.fy = k.fy / step;
  v.cx = (k.cx + 0.5) / step - 0.5;
  v.cy = (k.cy + 0.5) / step - 0.5;
  std::vector<Hit> hits;
  trace(v, scene, hits, nullptr);
  out.width = v.w;
  out.height = v.h;
  out.fx = v.fx, out.fy = v.fy, out.cx = v.cx, out.cy = v.cy;
  out.depth.resize(hits.size());
  out.solid.resize(hits.size());
  for (std::size_t i = 0; i < hits.size(); ++i) {
    out.depth[i] = hits[i].t;
    out.solid[i] = hits[i].solid;
  }
}

double envelope_volume(const Scene& scene, double deck_m) {
  // The goods alone, seen straight down from 1 km (parallax below 1 mm) in 2 mm samples.
  constexpr double kRange = 1000.0, kSample = 0.002;
  Scene goods;
  Eigen::Vector2d lo(1e9, 1e9), hi(-1e9, -1e9);
  double top = deck_m;
  for (const Solid& s : scene.solids) {
    if (s.role != Solid::Role::Load) continue;
    goods.solids.push_back(s);
    for (const auto& c : outline_points(s)) lo = lo.cwiseMin(c.head<2>()), hi = hi.cwiseMax(c.head<2>());
    top = std::max(top, s.top());
  }
  if (goods.solids.empty()) return 0.0;
  CameraModel cam;
  cam.intrinsics.width = static_cast<int>(std::ceil((hi.x() - lo.x()) / kSample)) + 4;
  cam.intrinsics.height = static_cast<int>(std::ceil((hi.y() - lo.y()) / kSample)) + 4;
  cam.intrinsics.fx = cam.intrinsics.fy = kRange / kSample;
  cam.intrinsics.cx = 0.5 * (cam.intrinsics.width - 1);
  cam.intrinsics.cy = 0.5 * (cam.intrinsics.height - 1);
  Eigen::Matrix3d down;  // camera x = world x, camera y = world -y, optical axis = world -z
  down << 1, 0, 0, 0, -1, 0, 0, 0, -1;
  cam.camera_to_world = Pose::Identity();
  cam.camera_to_world.linear() = down;
  const double cam_z = top + kRange;
  cam.camera_to_world.translation() = Eigen::Vector3d(0.5 * (lo.x() + hi.x()), 0.5 * (lo.y() + hi.y()), cam_z);
  SolidTrace tr;
  trace_camera(cam, goods, 1, tr);
  double volume = 0;
  for (std::size_t i = 0; i < tr.depth.size(); ++i) {
    if (tr.solid[i] < 0) continue;
    const double t = tr.depth[i];
    volume += (t / tr.fx) * (t / tr.fy) * std::max(0.0, cam_z - t - deck_m);
  }
  return volume;
}

ArchRenderer::ArchRenderer(Arch arch) : arch_(std::move(arch)) {}

void ArchRenderer::render(const Scene& nominal, std::uint64_t seed, Capture& out) {
  const SensorEffects& fx = arch_.effects;
  // Where the truck stops differs from pass to pass: shift everything it carries (and its
  // operator) by a seeded offset, so no edge sits exactly on a grid line of the pipeline.
  Scene scene = nominal;
  if (fx.placement_jitter) {
    Rng rng(seed ^ 0xA5A5A5A5DEADBEEFull);
    const Eigen::Vector3d shift(0.03 * (rng.uniform() - 0.5), 0.02 * (rng.uniform() - 0.5), 0.0);
    for (Solid& s : scene.solids)
      if (s.role != Solid::Role::Clutter) s.center += shift;
    for (BoxTruth& b : scene.truth.boxes) b.center += shift;
  }
  // Emitter maps, one per camera: an SL camera's projector; a ToF camera's illumination is
  // co-located with it and casts no shadow it could see, so it gets none.
  std::vector<EmitterMap> emitters(arch_.cameras.size());
  for (std::size_t c = 0; c < arch_.cameras.size(); ++c) {
    const ArchCamera& cam = arch_.cameras[c];
    if (cam.model.technology == Technology::StructuredLight && (fx.projector_shadow || fx.interference))
      emitters[c] = projector_map(cam, scene);
  }
  out.timestamp_ns = 1'700'000'000'000'000'000ll + static_cast<std::int64_t>(seed % 1'000'000) * 1'000'000'000ll;
  out.cameras.resize(arch_.cameras.size());
  for (std::size_t c = 0; c < arch_.cameras.size(); ++c) {
    const ArchCamera& cam = arch_.cameras[c];
    CameraCapture& cc = out.cameras[c];
    cc.model = cam.model;
    cc.timestamp_ns = out.timestamp_ns + static_cast<std::int64_t>(c) * 1'000'000;
    if (!cam.model.has_color) cc.color.clear();
    if (!cam.model.has_intensity) cc.intensity.clear();
    Rng rng(seed * 0x100000001B3ull + c * 0x9E3779B97F4A7C15ull + 1);
    if (cam.model.technology == Technology::StructuredLight) {
      Rng dither((seed * 0x100000001B3ull + c * 0x9E3779B97F4A7C15ull + 1) ^ 0xD1B54A32D192ED03ull);
      render_structured_light(cam, static_cast<int>(c), scene, fx, emitters, rng, dither, cc);
    } else {
      render_tof(cam, scene, fx, emitters, rng, cc);
      if (!cam.model.has_intensity) cc.intensity.clear();
    }
  }
  out.ground_plane = GroundPlane{};
  out.truth = scene.truth;
}

Capture simulate(const Arch& arch, const Scene& scene, std::uint64_t seed) {
  Capture c;
  ArchRenderer r(arch);
  r.render(scene, seed, c);
  return c;
}

}  // namespace palvol::sim
