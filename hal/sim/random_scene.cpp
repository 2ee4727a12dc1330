// Randomised scenes and arches. Every range and probability here is in docs/simulator.md,
// "Random scenes"; a change here is a change there.
#include "palvol/hal/sim/random_scene.hpp"

#include "rng.hpp"

#include "palvol/hal/sim/renderer.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>
#include <numbers>

namespace palvol::sim {

namespace {

constexpr double kPi = std::numbers::pi;
double rad(double deg) { return deg * kPi / 180.0; }

Eigen::Matrix3d rot_z(double a) { return Eigen::AngleAxisd(a, Eigen::Vector3d::UnitZ()).toRotationMatrix(); }
Eigen::Matrix3d rot_y(double a) { return Eigen::AngleAxisd(a, Eigen::Vector3d::UnitY()).toRotationMatrix(); }
Eigen::Matrix3d rot_x(double a) { return Eigen::AngleAxisd(a, Eigen::Vector3d::UnitX()).toRotationMatrix(); }

// A frame on the floor: origin (x, y), turned by yaw; heights are world heights.
struct Frame {
  Eigen::Vector2d c = Eigen::Vector2d::Zero();
  double yaw = 0;
  [[nodiscard]] Eigen::Matrix3d R() const { return rot_z(yaw); }
  [[nodiscard]] Eigen::Vector3d at(double x, double y, double z) const {
    const Eigen::Vector2d xy = c + Eigen::Rotation2Dd(yaw) * Eigen::Vector2d(x, y);
    return {xy.x(), xy.y(), z};
  }
  [[nodiscard]] Eigen::Vector3d at(const Eigen::Vector3d& p) const { return at(p.x(), p.y(), p.z()); }
  [[nodiscard]] Eigen::Vector2d local(const Eigen::Vector3d& w) const {
    return Eigen::Rotation2Dd(-yaw) * (Eigen::Vector2d(w.x(), w.y()) - c);
  }
};

Solid box(const Frame& f, const Eigen::Vector3d& centre, const Eigen::Vector3d& size, MaterialId m, Rgb8 col, Solid::Role role,
          const Eigen::Matrix3d& local = Eigen::Matrix3d::Identity()) {
  Solid s;
  s.center = f.at(centre);
  s.rotation = f.R() * local;
  s.half_size = size / 2.0;
  s.material = m;
  s.color = col;
  s.role = role;
  return s;
}

// A cylinder of `radius` and `length` whose axis is local * z.
Solid cylinder(const Frame& f, const Eigen::Vector3d& centre, double radius, double length, MaterialId m, Rgb8 col,
               Solid::Role role, const Eigen::Matrix3d& local = Eigen::Matrix3d::Identity()) {
  Solid s = box(f, centre, {2 * radius, 2 * radius, length}, m, col, role, local);
  s.shape = Solid::Shape::Cylinder;
  return s;
}

// A box from a to b (world) with a square section: an arm, a bar.
Solid segment(const Eigen::Vector3d& a, const Eigen::Vector3d& b, double section, MaterialId m, Rgb8 col, Solid::Role role) {
  const Eigen::Vector3d z = (b - a).normalized();
  Eigen::Vector3d x = Eigen::Vector3d::UnitZ().cross(z);
  if (x.norm() < 1e-6) x = Eigen::Vector3d::UnitX();
  x.normalize();
  Solid s;
  s.center = (a + b) / 2.0;
  s.rotation.col(0) = x;
  s.rotation.col(1) = z.cross(x);
  s.rotation.col(2) = z;
  s.half_size = Eigen::Vector3d(section / 2, section / 2, (b - a).norm() / 2);
  s.material = m;
  s.color = col;
  s.role = role;
  return s;
}

Rgb8 rgb(int r, int g, int b) {
  return Rgb8{static_cast<std::uint8_t>(std::clamp(r, 0, 255)), static_cast<std::uint8_t>(std::clamp(g, 0, 255)),
              static_cast<std::uint8_t>(std::clamp(b, 0, 255))};
}

// Whether world point p projects into the camera's image at least `margin_deg` inside its edges
// and in front of it (range aside).
bool in_image(const ArchCamera& cam, const Eigen::Vector3d& p, double margin_deg) {
  const Eigen::Vector3d q = cam.model.camera_to_world.inverse() * p;
  if (q.z() <= 0.05) return false;
  const auto& k = cam.model.intrinsics;
  const double mx = k.fx * std::tan(rad(margin_deg)), my = k.fy * std::tan(rad(margin_deg));
  const double u = k.fx * q.x() / q.z() + k.cx, v = k.fy * q.y() / q.z() + k.cy;
  return u >= -0.5 + mx && u <= k.width - 0.5 - mx && v >= -0.5 + my && v <= k.height - 0.5 - my;
}

bool collides(const Solid& s, const std::vector<Solid>& others) {
  for (const Solid& o : others)
    if (overlaps(s, o, 0.001)) return true;
  return false;
}
bool collides(const std::vector<Solid>& group, const std::vector<Solid>& others) {
  for (const Solid& s : group)
    if (collides(s, others)) return true;
  return false;
}

// ---------------------------------------------------------------------------------------------
// The arch

struct CameraKind {
  const char* label;
  Technology tech;
  int w, h;
  double hfov, vfov, rmin, rmax;
};
// Xtion-class structured light (paper Table 1), SR4000-class and a modern wide ToF.
constexpr CameraKind kXtion{"SL", Technology::StructuredLight, 640, 480, 58.0, 45.0, 0.8, 3.5};
constexpr CameraKind kSr4000{"ToF-176", Technology::TimeOfFlight, 176, 144, 43.6, 34.6, 0.1, 5.0};
constexpr CameraKind kWideTof{"ToF-320", Technology::TimeOfFlight, 320, 240, 70.0, 55.0, 0.1, 5.0};

const CameraKind& draw_kind(Rng& rng, double p_sl) {
  if (rng.chance(p_sl)) return kXtion;
  return rng.chance(0.5) ? kSr4000 : kWideTof;
}

// A camera at `pos` looking at `target`, then left as an installer leaves it: ±3 cm on each
// axis, ±2° about each of its own axes. The capture carries this pose (calibration recovers it).
ArchCamera make_camera(Rng& rng, const char* name, const CameraKind& k, bool color, Eigen::Vector3d pos,
                       const Eigen::Vector3d& target, const Eigen::Vector3d& down) {
  ArchCamera c;
  c.model.name = name;
  c.model.technology = k.tech;
  c.model.intrinsics = intrinsics_from_fov(k.w, k.h, k.hfov, k.vfov);
  Pose p = look_at(pos, target, down);
  const double a = rad(rng.uniform(-2, 2)), b = rad(rng.uniform(-2, 2)), g = rad(rng.uniform(-2, 2));
  p.linear() = p.linear() * (rot_z(g) * rot_y(b) * rot_x(a));
  for (int i = 0; i < 3; ++i) pos[i] += rng.uniform(-0.03, 0.03);
  p.translation() = pos;
  c.model.camera_to_world = p;
  c.model.has_color = k.tech == Technology::StructuredLight && color;
  c.model.has_intensity = k.tech == Technology::TimeOfFlight;
  c.min_range_m = k.rmin;
  c.max_range_m = k.rmax;
  c.baseline_m = 0.075;
  return c;
}

struct ArchDraw {
  Arch arch;
  ArchClass cls = ArchClass::Three;
  const CameraKind* top = nullptr;  // the top camera's kind, if any
  double side_y[2] = {0, 0};        // |y| of the left (-y) and right (+y) cameras, 0 if none
  std::string text;
};

ArchDraw draw_arch(Rng& rng, std::uint64_t seed) {
  ArchDraw d;
  d.cls = static_cast<ArchClass>(rng.pick(std::array<double, 4>{0.4, 0.2, 0.2, 0.2}));
  Arch& a = d.arch;
  a.name = "random-" + std::to_string(seed) + "-" + arch_class_name(d.cls);
  const bool paper_kinds = d.cls == ArchClass::Three && rng.chance(0.5);
  const bool sides = d.cls != ArchClass::TopOnly;
  const bool top = d.cls != ArchClass::SidesOnly;
  if (sides) {
    for (int s = 0; s < 2; ++s) {
      const double sign = s == 0 ? -1.0 : 1.0;
      const CameraKind& k = paper_kinds ? kXtion : draw_kind(rng, 0.6);
      double dist = rng.uniform(1.2, 1.8), height = rng.uniform(1.2, 2.2);
      Eigen::Vector3d target(rng.uniform(-0.1, 0.1), 0.0, rng.uniform(0.35, 0.8));
      if (d.cls == ArchClass::SidesOnly) {
        // No top camera to see the ends and the top: the installer stands the side cameras back
        // until the pallet's length (1.5 m with margins) fits their horizontal field, 0.45 m being
        // the load's half width, give or take; higher, aimed higher.
        const double fit = 0.75 / std::tan(rad(k.hfov / 2 - 2)) + 0.45;
        dist = std::clamp(rng.uniform(fit - 0.2, fit + 0.4), 1.2, 2.6);
        height = rng.uniform(1.5, 2.6);
        target.z() = rng.uniform(0.5, 1.0);
      }
      const bool color = paper_kinds ? s == 0 : rng.chance(0.5);
      a.cameras.push_back(make_camera(rng, s == 0 ? "left" : "right", k, color, {rng.uniform(-0.1, 0.1), sign * dist, height},
                                      target, {0, 0, -1}));
      d.side_y[s] = dist;
    }
  }
  if (top) {
    const CameraKind& k = paper_kinds ? kSr4000 : draw_kind(rng, d.cls == ArchClass::TopOnly ? 0.5 : 0.4);
    const double h = rng.uniform(2.2, 3.5);
    // Image x along the direction of travel (the paper's top camera): the long side over the
    // pallet's length.
    a.cameras.push_back(make_camera(rng, "top", k, rng.chance(0.5), {0.0, 0.0, h}, {0.0, 0.0, 0.0}, {0, -1, 0}));
    d.top = &k;
  }
  if (d.cls == ArchClass::Four) {
    const CameraKind& k = draw_kind(rng, 0.6);
    const double sx = rng.sign(), dist = rng.uniform(1.6, 2.4), h = rng.uniform(1.6, 2.6);
    a.cameras.push_back(make_camera(rng, "end", k, rng.chance(0.5), {sx * dist, rng.uniform(-0.1, 0.1), h},
                                    {0.0, 0.0, rng.uniform(0.4, 0.7)}, {0, 0, -1}));
  }
  // The working volume, sized from the arch: the lane 1.9 m long and 1.7 m wide (the widest
  // pallet turned 10° and 0.1 m off centre, with 5 cm of overhang, fits in it), from the floor
  // to 5 cm under the nearest depth the top camera measures, at most 2.2 m.
  double zmax = 2.2;
  for (const ArchCamera& c : a.cameras)
    if (std::string_view(c.model.name) == "top")
      zmax = std::min(zmax, c.model.camera_to_world.translation().z() - c.min_range_m - 0.05);
  a.working_volume.min = Eigen::Vector3f(-0.95f, -0.85f, 0.0f);
  a.working_volume.max = Eigen::Vector3f(0.95f, 0.85f, static_cast<float>(zmax));
  a.effects = SensorEffects{};
  for (const ArchCamera& c : a.cameras) {
    if (!d.text.empty()) d.text += ", ";
    const bool sl = c.model.technology == Technology::StructuredLight;
    char buf[96];
    std::snprintf(buf, sizeof buf, "%s %s%s %.2f m up", c.model.name.c_str(),
                  sl ? "SL" : (c.model.intrinsics.width == 176 ? "ToF-176" : "ToF-320"), c.model.has_color ? "+colour" : "",
                  c.model.camera_to_world.translation().z());
    d.text += buf;
  }
  return d;
}

// ---------------------------------------------------------------------------------------------
// The pallet

struct PalletSpec {
  PalletKind kind = PalletKind::EurWood;
  double L = 1.2, W = 0.8, board = 0.022, block = 0.078;
  std::vector<std::pair<double, double>> bottom;  // (y, width) of the bottom boards and blocks
  std::vector<double> block_x;                    // x of the block rows (and stringer boards)
  std::vector<std::pair<double, double>> top;     // (y, width) of the top boards; empty: closed deck
  MaterialId mat = MaterialId::Wood;
  Rgb8 col{205, 172, 120};
  [[nodiscard]] double height() const { return kind == PalletKind::SlipSheet ? 0.002 : 3 * board + block; }
  // The fork openings between the centre and the outer blocks: centre y and width of a fork.
  [[nodiscard]] double fork_y() const { return (bottom[1].second / 2 + bottom[2].first - bottom[2].second / 2) / 2; }
  [[nodiscard]] double fork_w() const {
    return std::min(0.16, bottom[2].first - bottom[2].second / 2 - bottom[1].second / 2 - 0.03);
  }
  [[nodiscard]] double fork_top() const { return board + block; }  // above the pallet's underside
};

PalletSpec pallet_spec(PalletKind k, Rng& rng) {
  PalletSpec p;
  p.kind = k;
  const std::vector<std::pair<double, double>> eur_top = {
      {-0.3275, 0.145}, {-0.16375, 0.100}, {0.0, 0.145}, {0.16375, 0.100}, {0.3275, 0.145}};
  switch (k) {
    case PalletKind::BlackPlastic: p.mat = MaterialId::BlackPlastic, p.col = material(p.mat).color; break;
    case PalletKind::EurWood: p.top = eur_top; break;
    case PalletKind::HalfWood:
      p.L = 0.8, p.W = 0.6;
      p.top = {{-0.2275, 0.145}, {-0.075, 0.100}, {0.075, 0.100}, {0.2275, 0.145}};
      break;
    case PalletKind::IndustrialWood:
      p.W = 1.0;
      p.top = {{-0.4275, 0.145}, {-0.285, 0.100}, {-0.1425, 0.100}, {0.0, 0.145},
               {0.1425, 0.100},  {0.285, 0.100},  {0.4275, 0.145}};
      break;
    case PalletKind::Plastic150:
      p.block = 0.084;
      if (rng.chance(0.5)) {
        p.mat = MaterialId::BlackPlastic, p.col = material(p.mat).color;
      } else {
        p.mat = MaterialId::WhitePlastic, p.col = rng.chance(0.5) ? rgb(70, 90, 150) : rgb(150, 150, 155);
      }
      break;
    case PalletKind::SlipSheet:
      p.W = rng.chance(0.7) ? 0.8 : 1.0;
      if (rng.chance(0.6)) {
        p.mat = MaterialId::Cardboard, p.col = rgb(160, 125, 85);
      } else {
        p.mat = MaterialId::WhitePlastic, p.col = rgb(225, 225, 220);
      }
      break;
  }
  if (p.mat == MaterialId::Wood) p.col = rgb(205 + rng.integer(-20, 10), 172 + rng.integer(-20, 10), 120 + rng.integer(-20, 10));
  const double yo = p.W / 2 - 0.05;
  p.bottom = {{-yo, 0.100}, {0.0, 0.145}, {yo, 0.100}};
  const double xo = p.L / 2 - 0.0725;
  p.block_x = {-xo, 0.0, xo};
  return p;
}

void add_pallet(std::vector<Solid>& out, const Frame& f, const PalletSpec& p, double lift) {
  auto add = [&](double x, double y, double z, double sx, double sy, double sz) {
    out.push_back(box(f, {x, y, lift + z}, {sx, sy, sz}, p.mat, p.col, Solid::Role::Pallet));
  };
  if (p.kind == PalletKind::SlipSheet) {
    add(0, 0, 0.001, p.L, p.W, 0.002);
    return;
  }
  const double b = p.board, k = p.block;
  for (const auto& [y, w] : p.bottom) add(0, y, b / 2, p.L, w, b);
  for (double x : p.block_x)
    for (const auto& [y, w] : p.bottom) add(x, y, b + k / 2, 0.145, w, k);
  for (double x : p.block_x) add(x, 0, b + k + b / 2, 0.145, p.W, b);
  const double ztop = 2 * b + k + b / 2;
  if (p.top.empty()) {
    add(0, 0, ztop, p.L, p.W, b);
  } else {
    for (const auto& [y, w] : p.top) add(0, y, ztop, p.L, w, b);
  }
}

// ---------------------------------------------------------------------------------------------
// The goods

struct Rect {
  double x0, x1, y0, y1;
  [[nodiscard]] double lx() const { return x1 - x0; }
  [[nodiscard]] double ly() const { return y1 - y0; }
  [[nodiscard]] double cx() const { return (x0 + x1) / 2; }
  [[nodiscard]] double cy() const { return (y0 + y1) / 2; }
};

// Guillotine cuts of `r` into up to `n` cells, the largest cut first across its longer side, with
// a gap of 2-10 cm (gaps) or 0-4 mm (flush) at each cut.
std::vector<Rect> partition(Rng& rng, const Rect& r, int n, bool gaps, double& widest_gap) {
  std::vector<Rect> cells{r};
  constexpr double kMinSide = 0.15;
  while (static_cast<int>(cells.size()) < n) {
    int best = -1;
    double best_area = 0;
    const double gap = gaps ? rng.uniform(0.02, 0.10) : rng.uniform(0.0, 0.004);
    for (std::size_t i = 0; i < cells.size(); ++i) {
      const double side = std::max(cells[i].lx(), cells[i].ly());
      if (side < 2 * kMinSide + gap) continue;
      if (cells[i].lx() * cells[i].ly() > best_area) best_area = cells[i].lx() * cells[i].ly(), best = static_cast<int>(i);
    }
    if (best < 0) break;
    Rect a = cells[static_cast<std::size_t>(best)], b = a;
    const bool along_x = a.lx() >= a.ly();
    const double len = along_x ? a.lx() : a.ly();
    const double cut = std::clamp(len * rng.uniform(0.3, 0.7), kMinSide, len - kMinSide - gap);
    if (along_x) {
      a.x1 = a.x0 + cut;
      b.x0 = a.x1 + gap;
    } else {
      a.y1 = a.y0 + cut;
      b.y0 = a.y1 + gap;
    }
    widest_gap = std::max(widest_gap, gap);
    cells[static_cast<std::size_t>(best)] = a;
    cells.push_back(b);
  }
  return cells;
}

struct Goods {
  const Frame& f;
  double deck;
  Solid::Role role;
  RandomDraw* draw;  // null for a neighbour's load
  std::vector<Solid>& out;

  // A carton's material: brown in shades, very dark, very bright, a white crate.
  std::pair<MaterialId, Rgb8> carton(Rng& rng) const {
    const int k = rng.pick(std::array<double, 4>{0.70, 0.12, 0.12, 0.06});
    if (k == 1) {
      if (draw) ++draw->dark_cartons;
      return {MaterialId::DarkCardboard, rgb(34 + rng.integer(-8, 8), 31 + rng.integer(-8, 8), 29 + rng.integer(-8, 8))};
    }
    if (k == 2) {
      if (draw) ++draw->bright_cartons;
      return {MaterialId::Paper, rgb(242 - rng.integer(0, 12), 240 - rng.integer(0, 12), 232 - rng.integer(0, 12))};
    }
    if (k == 3) return {MaterialId::WhitePlastic, material(MaterialId::WhitePlastic).color};
    const double s = rng.uniform(0.75, 1.1);
    return {MaterialId::Cardboard, rgb(static_cast<int>(181 * s), static_cast<int>(140 * s), static_cast<int>(92 * s))};
  }

  // A box whose footprint is `r` (pallet frame), from z0 above the deck, `h` tall.
  Solid& add_box(const Rect& r, double z0, double h, MaterialId m, Rgb8 c) {
    out.push_back(box(f, {r.cx(), r.cy(), deck + z0 + h / 2}, {r.lx(), r.ly(), h}, m, c, role));
    if (draw) ++draw->boxes;
    return out.back();
  }

  // A stack of 1-6 boxes in `cell` up to about `target` above the deck: each box's footprint
  // 75-100 % of the one below on each side (or the same), somewhere on it.
  void stack(Rng& rng, const Rect& cell, double target, bool modify) {
    Rect prev{cell.x0, cell.x1, cell.y0, cell.y1};
    const double lx = cell.lx() * rng.uniform(0.88, 1.0), ly = cell.ly() * rng.uniform(0.88, 1.0);
    const double ox = rng.uniform(0, cell.lx() - lx), oy = rng.uniform(0, cell.ly() - ly);
    Rect cur{cell.x0 + ox, cell.x0 + ox + lx, cell.y0 + oy, cell.y0 + oy + ly};
    double z = 0;
    std::size_t first = out.size();
    for (int layer = 0; layer < 6; ++layer) {
      double h = rng.uniform(0.10, 0.50);
      if (z + h > target) h = target - z;
      if (h < 0.06) break;
      if (layer > 0) {
        prev = cur;
        if (rng.chance(0.5)) {
          const double nx = prev.lx() * rng.uniform(0.75, 1.0), ny = prev.ly() * rng.uniform(0.75, 1.0);
          const double px = rng.uniform(0, prev.lx() - nx), py = rng.uniform(0, prev.ly() - ny);
          cur = Rect{prev.x0 + px, prev.x0 + px + nx, prev.y0 + py, prev.y0 + py + ny};
        }
      }
      const auto [m, c] = carton(rng);
      add_box(cur, z, h, m, c);
      z += h;
    }
    if (out.size() == first) {
      const auto [m, c] = carton(rng);
      add_box(cur, 0, std::max(0.06, std::min(target, 0.2)), m, c);
    }
    if (!modify || !draw) return;
    // The top box of a stack of two or more: turned on the one below, or leaning on it.
    if (out.size() - first < 2) return;
    Solid& top = out.back();
    const Solid& below = out[out.size() - 2];
    const double bl = 2 * below.half_size.x(), bw = 2 * below.half_size.y();
    const double z0 = top.center.z() - top.half_size.z();
    const Eigen::Vector3d below_c = below.center;
    if (!draw->yawed_box && rng.chance(0.25)) {
      const double a = rad(rng.uniform(5, 40)) * rng.sign();
      const double ca = std::cos(std::abs(a)), sa = std::sin(std::abs(a));
      double l = 2 * top.half_size.x(), w = 2 * top.half_size.y();
      const double s = std::min({1.0, bl / (l * ca + w * sa), bw / (l * sa + w * ca)}) * 0.995;
      l *= s, w *= s;
      top.half_size.x() = l / 2, top.half_size.y() = w / 2;
      top.rotation = f.R() * rot_z(a);
      top.center = Eigen::Vector3d(below_c.x(), below_c.y(), top.center.z());
      draw->yawed_box = true;
    } else if (!draw->leaning && rng.chance(0.25)) {
      // Leaning about its own x axis, its lowest edge on the box below; it stays within the cell.
      const double t = rad(rng.uniform(5, 20)) * rng.sign();
      const double ct = std::cos(std::abs(t)), st = std::sin(std::abs(t));
      double w = 2 * top.half_size.y(), h = 2 * top.half_size.z();
      const double cell_w = cell.ly();
      if (w * ct + h * st > cell_w) w = std::max(0.05, (cell_w - h * st) / ct) * 0.99;
      if (w * ct + h * st > cell_w) return;
      top.half_size.y() = w / 2;
      top.rotation = f.R() * rot_x(t);
      const Eigen::Vector2d c2 = f.local(below_c);
      // Centre across the cell so that the tilted extent stays inside it.
      const double ext = (w * ct + h * st) / 2;
      const double cy = std::clamp(c2.y(), cell.y0 + ext, cell.y1 - ext);
      top.center = f.at(c2.x(), cy, z0 + (h * ct + w * st) / 2);
      draw->leaning = true;
    }
  }

  // Upright drum or roll filling `cell`, maybe a second on it.
  void upright(Rng& rng, const Rect& cell, double hcap) {
    const bool drum = rng.chance(0.5);
    const double r = std::min(std::min(cell.lx(), cell.ly()) / 2 * rng.uniform(0.85, 1.0), drum ? 0.30 : 0.40);
    double h = std::min(drum ? rng.uniform(0.6, 0.95) : rng.uniform(0.2, 1.0), hcap);
    h = std::max(h, 0.1);
    std::pair<MaterialId, Rgb8> m;
    if (drum) {
      const int k = rng.integer(0, 3);
      m = k == 0   ? std::pair{MaterialId::BlackPlastic, rgb(20, 20, 22)}
          : k == 1 ? std::pair{MaterialId::PaintedMetal, rgb(40, 70, 160)}
          : k == 2 ? std::pair{MaterialId::PaintedMetal, rgb(190, 40, 30)}
                   : std::pair{MaterialId::WhitePlastic, rgb(225, 225, 215)};
    } else {
      m = rng.chance(0.6) ? std::pair{MaterialId::Paper, rgb(236, 232, 220)}
                          : std::pair{MaterialId::Cardboard, rgb(170, 130, 85)};
    }
    double z = 0;
    for (int k = 0; k < 2; ++k) {
      out.push_back(cylinder(f, {cell.cx(), cell.cy(), deck + z + h / 2}, r, h, m.first, m.second, role));
      if (draw) ++draw->cylinders_upright;
      z += h;
      if (z + h > hcap || !rng.chance(0.2)) break;
    }
  }

  // Rolls lying side by side along the cell's longer side, 1-3 layers high.
  void lying(Rng& rng, const Rect& cell, double hcap) {
    const bool along_x = cell.lx() >= cell.ly();
    const double across = along_x ? cell.ly() : cell.lx(), along = along_x ? cell.lx() : cell.ly();
    const double r = std::min({rng.uniform(0.05, 0.20), across / 2 - 0.001, std::max(hcap, 0.1) / 2});
    const int n = std::clamp(static_cast<int>(across / (2 * r + 0.002)), 1, 6);
    const int layers = std::clamp(std::min(rng.integer(1, 3), static_cast<int>(hcap / (2 * r))), 1, 3);
    const double len = along * rng.uniform(0.8, 1.0);
    const int k = rng.integer(0, 3);
    const auto m = k == 0   ? std::pair{MaterialId::Paper, rgb(238, 234, 224)}
                   : k == 1 ? std::pair{MaterialId::StretchFilm, material(MaterialId::StretchFilm).color}
                   : k == 2 ? std::pair{MaterialId::Fabric, rgb(120 + rng.integer(-60, 60), 60 + rng.integer(-40, 40), 50)}
                            : std::pair{MaterialId::Cardboard, rgb(170, 130, 85)};
    const Eigen::Matrix3d axis = along_x ? rot_y(kPi / 2) : rot_x(kPi / 2);
    for (int l = 0; l < layers; ++l)
      for (int i = 0; i < n; ++i) {
        const double off = (i + 0.5) * (2 * r + 0.002) - n * (2 * r + 0.002) / 2;
        const double x = along_x ? cell.cx() : cell.cx() + off, y = along_x ? cell.cy() + off : cell.cy();
        out.push_back(cylinder(f, {x, y, deck + r + l * (2 * r + 0.001)}, r, len, m.first, m.second, role, axis));
        if (draw) ++draw->cylinders_lying;
      }
  }

  // One shrink-wrapped unit with the cartons' tops bumping the film.
  void wrapped(Rng& rng, const Rect& r, double h) {
    const Rect u{r.x0 + rng.uniform(0, 0.03), r.x1 - rng.uniform(0, 0.03), r.y0 + rng.uniform(0, 0.03),
                 r.y1 - rng.uniform(0, 0.03)};
    const MaterialId film = MaterialId::StretchFilm;
    const Rgb8 col = material(film).color;
    add_box(u, 0, h, film, col);
    const int nx = rng.integer(2, 4), ny = rng.integer(2, 3);
    for (int i = 0; i < nx; ++i)
      for (int j = 0; j < ny; ++j) {
        const Rect b{u.x0 + u.lx() * i / nx, u.x0 + u.lx() * (i + 1) / nx, u.y0 + u.ly() * j / ny, u.y0 + u.ly() * (j + 1) / ny};
        add_box(b, h, rng.uniform(0.005, 0.04), film, col);
      }
  }
};

// ---------------------------------------------------------------------------------------------
// Around the load

Rgb8 vehicle_colour(Rng& rng) {
  const int k = rng.integer(0, 3);
  return k == 0 ? rgb(200, 64, 40) : k == 1 ? rgb(220, 180, 30) : k == 2 ? rgb(40, 80, 170) : rgb(230, 120, 30);
}

// A hand pallet truck from +x (pallet frame, `end` = the pallet's and the goods' +x end):
// two forks in the fork openings, lifting the pallet; the fork heels and the chassis beyond the
// end; two steering wheels on the floor under the pump; the pump; the handle loop from the top
// of the pump, leaning `angle` from the vertical away from the pallet.
// `foot` (the handle's foot, pallet frame) is at least 6 cm beyond `end`. Returns the grip's
// centre (world).
Eigen::Vector3d add_hand_truck(Rng& rng, std::vector<Solid>& out, const Frame& f, const PalletSpec& p, double lift, double end,
                               double foot, double angle, double loop_len, double loop_w) {
  const MaterialId m = MaterialId::PaintedMetal;
  const Rgb8 col = vehicle_colour(rng);
  const Solid::Role role = Solid::Role::Truck;
  const double fy = p.fork_y(), fw = p.fork_w();
  const double ftop = lift + p.fork_top(), fbot = ftop - 0.05;
  const double xc0 = std::max(end + 0.01, foot - 0.10);  // the chassis' and the heels' front
  const double zc0 = std::max(0.19, ftop + 0.005);       // the chassis' underside
  const double fork_x0 = -p.L / 2 + 0.03;
  for (double s : {-1.0, 1.0}) {
    out.push_back(box(f, {(fork_x0 + xc0) / 2, s * fy, (ftop + fbot) / 2}, {xc0 - fork_x0, fw, ftop - fbot}, m, col, role));
    out.push_back(box(f, {xc0 + 0.025, s * fy, (fbot + zc0) / 2}, {0.05, fw, zc0 - fbot}, m, col, role));
  }
  out.push_back(box(f, {(xc0 + foot + 0.10) / 2, 0, zc0 + 0.07}, {foot + 0.10 - xc0, 0.54, 0.14}, m, col, role));
  // The wheels stand clear of goods that overhang the pallet's end (their tops rise above a low deck).
  const double wheel_x = std::max(foot, end + 0.10);
  for (double s : {-1.0, 1.0})
    out.push_back(
        cylinder(f, {wheel_x, s * 0.045, 0.09}, 0.09, 0.05, MaterialId::BlackPlastic, rgb(25, 25, 25), role, rot_x(kPi / 2)));
  const double zp = zc0 + 0.14;
  out.push_back(cylinder(f, {foot, 0, zp + 0.11}, 0.05, 0.22, m, col, role));
  const Eigen::Matrix3d tilt = rot_y(angle);
  const Eigen::Vector3d pivot(foot, 0, zp + 0.22);
  const Eigen::Vector3d d = tilt * Eigen::Vector3d::UnitZ();
  constexpr double bar = 0.035, s0 = 0.07;
  const double s1 = 0.29, s2 = loop_len;
  // The shaft from the pump to the loop, the loop's lower cross bar, its sides and the grip.
  out.push_back(box(f, pivot + d * ((s0 + s1 - bar / 2) / 2), {0.05, 0.05, s1 - bar / 2 - s0}, m, col, role, tilt));
  out.push_back(box(f, pivot + d * s1, {bar, loop_w + bar, bar}, m, col, role, tilt));
  for (double s : {-1.0, 1.0})
    out.push_back(box(f, pivot + d * ((s1 + s2) / 2) + Eigen::Vector3d(0, s * loop_w / 2, 0), {bar, bar, s2 - s1 - bar}, m, col,
                      role, tilt));
  out.push_back(box(f, pivot + d * s2, {bar, loop_w + bar, bar}, m, col, role, tilt));
  return f.at(pivot + d * s2);
}

// A counterbalance forklift from +x: forks in the fork openings (or a push-pull platen in front of
// a slip sheet), fork heels and carriage, the mast's two uprights and cross beam `mast` beyond
// the end, the body with its wheels and overhead guard behind the mast.
void add_forklift(Rng& rng, std::vector<Solid>& out, const Frame& f, const PalletSpec& p, double lift, double end,
                  double pallet_end, double mast) {
  const MaterialId m = MaterialId::PaintedMetal;
  const Rgb8 col = vehicle_colour(rng), steel = rgb(60, 60, 65);
  const Solid::Role role = Solid::Role::Truck;
  const double xm = pallet_end + mast;  // the mast's front face
  double fbot;
  if (p.kind == PalletKind::SlipSheet) {
    fbot = 0.0;
    out.push_back(box(f, {(end + 0.005 + xm - 0.09) / 2, 0, 0.01}, {xm - 0.09 - end - 0.005, 1.0, 0.02}, m, steel, role));
    fbot = 0.02;
  } else {
    const double fy = p.fork_y(), fw = std::min(0.12, p.fork_w());
    const double ftop = lift + p.fork_top();
    fbot = ftop - 0.045;
    const double x0 = -p.L / 2 + 0.05;
    for (double s : {-1.0, 1.0}) {
      out.push_back(box(f, {(x0 + xm - 0.09) / 2, s * fy, (ftop + fbot) / 2}, {xm - 0.09 - x0, fw, ftop - fbot}, m, steel, role));
      out.push_back(box(f, {xm - 0.07, s * fy, fbot + 0.225}, {0.04, fw, 0.45}, m, steel, role));
    }
  }
  out.push_back(box(f, {xm - 0.025, 0, fbot + 0.25}, {0.05, 0.9, 0.5}, m, steel, role));  // carriage
  for (double s : {-1.0, 1.0}) out.push_back(box(f, {xm + 0.05, s * 0.35, 1.1}, {0.1, 0.1, 2.2}, m, steel, role));
  out.push_back(box(f, {xm + 0.05, 0, 2.15}, {0.1, 0.6, 0.1}, m, steel, role));
  const double xb = xm + 0.15;  // the body's front
  out.push_back(box(f, {xb + 0.7, 0, 0.7}, {1.4, 1.1, 1.2}, m, col, role));
  for (double s : {-1.0, 1.0}) {
    out.push_back(
        cylinder(f, {xb + 0.3, s * 0.65, 0.25}, 0.25, 0.18, MaterialId::BlackPlastic, rgb(25, 25, 25), role, rot_x(kPi / 2)));
    out.push_back(box(f, {xb + 1.3, s * 0.5, 1.7}, {0.06, 0.06, 0.8}, m, col, role));
  }
  out.push_back(box(f, {xb + 0.85, 0, 2.12}, {1.0, 1.1, 0.04}, m, col, role));  // overhead guard
}

// A person (docs/scene-format.md's operator, scaled to `height`) at `pos` (world) facing
// `facing`; each hand at the given world point, or hanging where null.
std::vector<Solid> person(const Eigen::Vector2d& pos, double facing, double height, const Eigen::Vector3d* left,
                          const Eigen::Vector3d* right) {
  std::vector<Solid> out;
  const Frame f{pos, facing};
  const double s = height / 1.72;
  const MaterialId m = MaterialId::Fabric;
  const Rgb8 col = material(m).color;
  const Solid::Role role = Solid::Role::Operator;
  const double leg = 0.86 * s, torso = 0.60 * s;
  for (double y : {-0.10, 0.10}) out.push_back(box(f, {0, y, leg / 2}, {0.13, 0.13, leg}, m, col, role));
  out.push_back(box(f, {0, 0, leg + torso / 2}, {0.24, 0.36, torso}, m, col, role));
  out.push_back(box(f, {0, 0, 1.60 * s}, {0.20, 0.17, 0.24 * s}, m, rgb(220, 180, 150), role));
  const double shoulder = leg + torso - 0.04;
  for (int k = 0; k < 2; ++k) {
    const double y = k == 0 ? 0.26 : -0.26;
    const Eigen::Vector3d sh = f.at(0.0, y, shoulder);
    const Eigen::Vector3d* hand = k == 0 ? left : right;
    const Eigen::Vector3d h = hand ? *hand : f.at(0.04, y, shoulder - 0.58 * s);
    const Eigen::Vector3d a = sh + (h - sh).normalized() * 0.04;
    out.push_back(segment(a, h, 0.09, m, col, role));
  }
  return out;
}

// ---------------------------------------------------------------------------------------------
// What a correct pipeline must say

// The goods' extremes in the pallet frame and their top, and what of them the cameras see.
struct Extremes {
  double x0 = 1e9, x1 = -1e9, y0 = 1e9, y1 = -1e9, top = -1e9;
};
constexpr double kBand = 0.03;       // a side is its outermost 3 cm
constexpr double kSeenArea = 10e-4;  // seen: at least 10 cm² of goods surface in the band

// Which of the five bands (-x, +x, -y, +y, top) some camera sees (noise-free, within range).
std::array<bool, 5> seen_bands(const Arch& arch, const Scene& scene, const Frame& pf, const Extremes& e) {
  std::array<double, 5> area{};
  SolidTrace tr;
  for (const ArchCamera& cam : arch.cameras) {
    const int step = std::max(1, cam.model.intrinsics.width / 320);
    trace_camera(cam.model, scene, step, tr);
    const Eigen::Matrix3d R = cam.model.camera_to_world.linear();
    const Eigen::Vector3d o = cam.model.camera_to_world.translation();
    const bool tof = cam.model.technology == Technology::TimeOfFlight;
    for (int v = 0; v < tr.height; ++v)
      for (int u = 0; u < tr.width; ++u) {
        const std::size_t i = static_cast<std::size_t>(v) * tr.width + u;
        const int s = tr.solid[i];
        if (s < 0 || scene.solids[static_cast<std::size_t>(s)].role != Solid::Role::Load) continue;
        const double t = tr.depth[i];
        const Eigen::Vector3d ray((u - tr.cx) / tr.fx, (v - tr.cy) / tr.fy, 1.0);
        const double range = tof ? t * ray.norm() : t;
        if (range < cam.min_range_m || range > cam.max_range_m) continue;
        const Eigen::Vector3d p = o + R * ray * t;
        const double a = (t / tr.fx) * (t / tr.fy);
        const Eigen::Vector2d q = pf.local(p);
        if (q.x() <= e.x0 + kBand) area[0] += a;
        if (q.x() >= e.x1 - kBand) area[1] += a;
        if (q.y() <= e.y0 + kBand) area[2] += a;
        if (q.y() >= e.y1 - kBand) area[3] += a;
        if (p.z() >= e.top - kBand) area[4] += a;
      }
  }
  std::array<bool, 5> seen{};
  for (std::size_t k = 0; k < 5; ++k) seen[k] = area[k] >= kSeenArea;
  return seen;
}

void expect(RandomScene& rs) {
  const Frame pf{rs.draw.pallet_center, rad(rs.draw.pallet_yaw_deg)};
  Scene& sc = rs.scene;
  Extremes e;
  bool outside_volume = false;
  const Box3& wv = rs.arch.working_volume;
  for (const Solid& s : sc.solids) {
    if (s.role != Solid::Role::Load) continue;
    for (const auto& p : outline_points(s, 72)) {
      const Eigen::Vector2d q = pf.local(p);
      e.x0 = std::min(e.x0, q.x()), e.x1 = std::max(e.x1, q.x());
      e.y0 = std::min(e.y0, q.y()), e.y1 = std::max(e.y1, q.y());
      outside_volume = outside_volume || p.x() < wv.min.x() || p.x() > wv.max.x() || p.y() < wv.min.y() || p.y() > wv.max.y() ||
                       p.z() > wv.max.z();
    }
    e.top = std::max(e.top, s.top());
  }
  bool out_of_view = outside_volume, occluded = false;
  const auto seen = seen_bands(rs.arch, sc, pf, e);
  if (std::find(seen.begin(), seen.end(), false) != seen.end()) {
    // Unseen with everything there: is it the arch, or what stands around the goods?
    Scene bare;
    for (const Solid& s : sc.solids)
      if (s.role == Solid::Role::Load || s.role == Solid::Role::Pallet) bare.solids.push_back(s);
    const auto seen_bare = seen_bands(rs.arch, bare, pf, e);
    for (std::size_t k = 0; k < 5; ++k) {
      if (seen[k]) continue;
      if (seen_bare[k]) {
        occluded = true;
      } else {
        out_of_view = true;
      }
    }
  }
  sc.truth.expect_reasons.clear();
  if (out_of_view) sc.truth.expect_reasons.emplace_back("load-out-of-view");
  if (occluded) sc.truth.expect_reasons.emplace_back("load-occluded");
  sc.truth.expect_valid = sc.truth.expect_reasons.empty();
}

}  // namespace

void judge_visibility(RandomScene& rs) { expect(rs); }

const char* arch_class_name(ArchClass c) {
  switch (c) {
    case ArchClass::Three: return "three";
    case ArchClass::TopOnly: return "top_only";
    case ArchClass::SidesOnly: return "sides_only";
    case ArchClass::Four: return "four";
  }
  return "?";
}

const char* pallet_kind_name(PalletKind k) {
  switch (k) {
    case PalletKind::BlackPlastic: return "black_plastic";
    case PalletKind::EurWood: return "eur_wood";
    case PalletKind::HalfWood: return "half_wood";
    case PalletKind::IndustrialWood: return "industrial_wood";
    case PalletKind::Plastic150: return "plastic_150";
    case PalletKind::SlipSheet: return "slip_sheet";
  }
  return "?";
}

RandomScene draw_random_scene(std::uint64_t seed, const RandomSceneOptions& options) {
  RandomScene rs;
  rs.seed = seed;
  RandomDraw& d = rs.draw;
  // Its own stream: independent of the renderer's (docs/simulator.md, "Determinism").
  Rng rng(seed * 0xD6E8FEB86659FD93ull + 0x52414E444F4D5343ull);

  // The arch.
  ArchDraw ad = draw_arch(rng, seed);
  rs.arch = std::move(ad.arch);
  d.arch_class = ad.cls;
  const ArchCamera* top_cam = nullptr;
  for (const ArchCamera& c : rs.arch.cameras) {
    (c.model.technology == Technology::StructuredLight ? d.sl_cameras : d.tof_cameras) += 1;
    if (c.model.name == "top") {
      top_cam = &c;
      d.top_height_m = c.model.camera_to_world.translation().z();
    }
  }

  // The pallet and how it is carried.
  d.pallet = static_cast<PalletKind>(rng.pick(std::array<double, 6>{0.20, 0.25, 0.10, 0.15, 0.15, 0.15}));
  const PalletSpec ps = pallet_spec(d.pallet, rng);
  d.pallet_length_m = ps.L, d.pallet_width_m = ps.W, d.pallet_height_m = ps.height();
  d.handling = static_cast<Handling>(rng.pick(std::array<double, 3>{0.30, 0.50, 0.20}));
  if (d.pallet == PalletKind::SlipSheet && d.handling == Handling::HandTruck) d.handling = Handling::None;
  d.lift_m = d.pallet == PalletKind::SlipSheet   ? 0.0
             : d.handling == Handling::HandTruck ? rng.uniform(0.02, 0.10)
             : d.handling == Handling::Forklift  ? rng.uniform(0.03, 0.30)
                                                 : 0.0;
  d.pallet_center = Eigen::Vector2d(rng.uniform(-0.05, 0.05), rng.uniform(-0.10, 0.10));
  d.pallet_yaw_deg = rng.uniform(-10.0, 10.0);
  const Frame pf{d.pallet_center, rad(d.pallet_yaw_deg)};
  add_pallet(rs.scene.solids, pf, ps, d.lift_m);
  rs.scene.pallet = PalletOutline{d.pallet_center, rad(d.pallet_yaw_deg), ps.L, ps.W};
  const double deck = d.lift_m + ps.height();
  rs.scene.deck_height_m = deck;

  // Where the goods may stand: the pallet, each side inset by up to 10 cm or (30 %) overhanging
  // it by up to 5 cm.
  Rect region{-ps.L / 2, ps.L / 2, -ps.W / 2, ps.W / 2};
  double* sides[4] = {&region.x0, &region.x1, &region.y0, &region.y1};
  for (int k = 0; k < 4; ++k) {
    const double o = rng.chance(0.3) ? rng.uniform(0.0, 0.05) : -rng.uniform(0.0, 0.10);
    *sides[k] += (k % 2 == 0 ? -o : o);
    d.overhang_m = std::max(d.overhang_m, o);
  }
  // How tall the goods may be: inside the working volume, and as tall as the top camera still has
  // the region's four top corners in its image (2° of margin for the installer's jitter); without
  // a top camera, as tall as a side camera still has the two top corners of its side. A "tall"
  // load (8 %) pokes out by 0.1-0.4 m.
  const double zmax = rs.arch.working_volume.max.z();
  double hcap = std::min(1.8, zmax - deck - 0.05);
  {
    // The highest top (1 cm steps) at which `corners` of the region are all in the camera's image,
    // 2° inside its edges.
    auto cap_of = [&](const ArchCamera& cam, std::initializer_list<std::pair<double, double>> corners) {
      double best = 0;
      for (double h = 0.15; h <= hcap + 1e-9; h += 0.01) {
        bool all = true;
        for (const auto& [x, y] : corners) all = all && in_image(cam, pf.at(x, y, deck + h), 2.0);
        if (all) best = h;
      }
      return best;
    };
    if (top_cam) {
      hcap = std::min(
          hcap,
          cap_of(*top_cam, {{region.x0, region.y0}, {region.x0, region.y1}, {region.x1, region.y0}, {region.x1, region.y1}}));
    } else {
      // Side cameras only: as tall as one of them still sees the top of its side of the goods.
      double best = 0;
      for (const ArchCamera& c : rs.arch.cameras) {
        const double y = c.model.camera_to_world.translation().y() < 0 ? region.y0 : region.y1;
        best = std::max(best, cap_of(c, {{region.x0, y}, {region.x1, y}}));
      }
      hcap = std::min(hcap, best);
    }
  }
  hcap = std::max(hcap, 0.15);
  d.tall = rng.chance(0.08);
  const double htall = hcap + rng.uniform(0.1, 0.4);

  // The goods.
  d.style = static_cast<LoadStyle>(rng.pick(std::array<double, 4>{0.55, 0.15, 0.15, 0.15}));
  Goods g{pf, deck, Solid::Role::Load, &d, rs.scene.solids};
  const bool gaps = rng.chance(0.5);
  if (d.style == LoadStyle::Wrapped) {
    d.wrapped = true;
    d.stacks = 1;
    g.wrapped(rng, region, d.tall ? htall : std::max(0.1, rng.uniform(0.3, std::max(0.31, hcap - 0.04))));
  } else {
    const int n = d.style == LoadStyle::Cylinders
                      ? rng.integer(1, 4)
                      : rng.pick(std::array<double, 8>{0.15, 0.15, 0.15, 0.15, 0.12, 0.1, 0.1, 0.08}) + 1;
    const auto cells = partition(rng, region, n, gaps, d.max_gap_m);
    d.stacks = static_cast<int>(cells.size());
    for (std::size_t i = 0; i < cells.size(); ++i) {
      const bool tower = rng.chance(0.15);
      double target = tower ? hcap * rng.uniform(0.7, 1.0) : rng.uniform(0.12, hcap);
      if (d.tall && i == 0) target = htall;
      const bool cyl = d.style == LoadStyle::Cylinders || (d.style == LoadStyle::Mixed && rng.chance(0.4));
      if (cyl) {
        if (rng.chance(0.5)) {
          g.upright(rng, cells[i], d.tall && i == 0 ? htall : hcap);
        } else {
          g.lying(rng, cells[i], d.tall && i == 0 ? htall : hcap);
        }
      } else {
        g.stack(rng, cells[i], target, true);
      }
    }
  }
  // The goods' +x and -x ends in the pallet frame, for what stands beyond them.
  double gx0 = -ps.L / 2, gx1 = ps.L / 2, gy0 = -ps.W / 2, gy1 = ps.W / 2;
  for (const Solid& s : rs.scene.solids)
    if (s.role == Solid::Role::Load)
      for (const auto& p : outline_points(s, 72)) {
        const Eigen::Vector2d q = pf.local(p);
        gx0 = std::min(gx0, q.x()), gx1 = std::max(gx1, q.x()), gy0 = std::min(gy0, q.y()), gy1 = std::max(gy1, q.y());
      }

  // The vehicle.
  Eigen::Vector3d grip = Eigen::Vector3d::Zero();
  double loop_w = 0.5;
  if (d.handling == Handling::HandTruck) {
    // The foot 0.1-0.5 m beyond the pallet's end, and at least 6 cm beyond overhanging goods.
    d.foot_m = std::max(rng.uniform(0.10, 0.50), gx1 + 0.06 - ps.L / 2);
    d.handle_deg = rng.uniform(0.0, 70.0);
    loop_w = rng.uniform(0.45, 0.55);
    grip = add_hand_truck(rng, rs.scene.solids, pf, ps, d.lift_m, gx1, ps.L / 2 + d.foot_m, rad(d.handle_deg),
                          rng.uniform(1.1, 1.3), loop_w);
  } else if (d.handling == Handling::Forklift) {
    d.mast_m = rng.uniform(0.20, 0.60);
    add_forklift(rng, rs.scene.solids, pf, ps, d.lift_m, gx1, ps.L / 2, d.mast_m);
  }

  // The operator.
  {
    const int pose = d.handling == Handling::HandTruck  ? rng.pick(std::array<double, 3>{0.2, 0.6, 0.2})
                     : d.handling == Handling::Forklift ? rng.pick(std::array<double, 3>{0.8, 0.0, 0.2})
                                                        : rng.pick(std::array<double, 3>{0.6, 0.0, 0.4});
    const double height = rng.uniform(1.6, 1.9);
    std::vector<Solid> body;
    OperatorPose placed = OperatorPose::None;
    if (pose == 1) {
      // Holding the grip from beyond it, facing the pallet, hands 20 cm either side of the centre.
      const Eigen::Vector3d fwd = pf.R() * Eigen::Vector3d::UnitX();
      const Eigen::Vector3d lat = pf.R() * Eigen::Vector3d::UnitY();
      const Eigen::Vector3d stand = grip + fwd * rng.uniform(0.35, 0.45);
      const Eigen::Vector3d lh = grip + fwd * 0.07 - lat * 0.2, rh = grip + fwd * 0.07 + lat * 0.2;
      body = person({stand.x(), stand.y()}, pf.yaw + kPi, height, &lh, &rh);
      if (!collides(body, rs.scene.solids)) placed = OperatorPose::Holding;
    } else if (pose == 2) {
      const bool touch = rng.chance(0.5);
      for (int attempt = 0; attempt < 8 && placed == OperatorPose::None; ++attempt) {
        const double side = rng.sign();
        const double xl = rng.uniform(gx0, gx1);
        const double edge = side > 0 ? gy1 : gy0;
        // The goods' face nearest the person at about shoulder height, if any.
        const Solid* face = nullptr;
        double best = -1e9;
        for (const Solid& s : rs.scene.solids) {
          if (s.role != Solid::Role::Load) continue;
          const double zlo = s.center.z() - s.half_size.z(), zhi = s.top();
          if (zhi < 0.75 || zlo > 1.35) continue;
          double ext = -1e9;
          for (const auto& p : outline_points(s, 36)) ext = std::max(ext, side * pf.local(p).y());
          if (ext > best) best = ext, face = &s;
        }
        if (touch && face) {
          const Eigen::Vector2d fc = pf.local(face->center);
          const double zlo = face->center.z() - face->half_size.z();
          const double zh = std::clamp((std::max(zlo, 0.75) + std::min(face->top(), 1.35)) / 2, 0.75, 1.35);
          const double reach = rng.uniform(0.40, 0.55);
          const double hy = side * (best + 0.01);
          const double py = hy + side * reach;
          const Eigen::Vector3d c = pf.at(fc.x(), py, 0);
          // Facing the goods, the right hand (the person's -y) on the face in front of its shoulder.
          const double facing = pf.yaw + (side > 0 ? -kPi / 2 : kPi / 2);
          const Eigen::Vector3d rh = Frame{{c.x(), c.y()}, facing}.at(reach, -0.26, zh);
          body = person({c.x(), c.y()}, facing, height, nullptr, &rh);
          if (!collides(body, rs.scene.solids)) placed = OperatorPose::Touching;
        } else {
          const double py = edge + side * rng.uniform(0.35, 1.1);
          const Eigen::Vector3d c = pf.at(xl, py, 0);
          body = person({c.x(), c.y()}, rng.uniform(-kPi, kPi), height, nullptr, nullptr);
          if (!collides(body, rs.scene.solids)) placed = OperatorPose::Beside;
        }
      }
    }
    if (placed != OperatorPose::None) {
      rs.scene.solids.insert(rs.scene.solids.end(), body.begin(), body.end());
      d.person = placed;
      d.person_height_m = height;
    }
  }

  // The next pallet, queued at the free (-x) end.
  if (rng.chance(0.25)) {
    const double gap = rng.uniform(0.3, 1.0);
    std::vector<Solid> next;
    const PalletSpec np = pallet_spec(rng.chance(0.5) ? PalletKind::EurWood : PalletKind::BlackPlastic, rng);
    const Frame nf{{0.0, rng.uniform(-0.1, 0.1)}, rad(rng.uniform(-5.0, 5.0))};
    add_pallet(next, nf, np, 0.0);
    Goods ng{nf, np.height(), Solid::Role::Clutter, nullptr, next};
    double unused = 0;
    for (const Rect& c : partition(rng, Rect{-0.58, 0.58, -0.38, 0.38}, rng.integer(1, 4), rng.chance(0.5), unused))
      ng.stack(rng, c, rng.uniform(0.3, 1.5), false);
    for (Solid& s : next) s.role = Solid::Role::Clutter;
    // Our -x extreme and the neighbour's +x extreme, world.
    double ours = 1e9, theirs = -1e9;
    for (const Solid& s : rs.scene.solids)
      if (s.role == Solid::Role::Load || s.role == Solid::Role::Pallet)
        for (const auto& p : outline_points(s, 36)) ours = std::min(ours, p.x());
    for (const Solid& s : next)
      for (const auto& p : outline_points(s, 36)) theirs = std::max(theirs, p.x());
    for (int attempt = 0; attempt < 6; ++attempt) {
      const double shift = ours - gap - 0.1 * attempt - theirs;
      std::vector<Solid> moved = next;
      for (Solid& s : moved) s.center.x() += shift;
      if (!collides(moved, rs.scene.solids)) {
        rs.scene.solids.insert(rs.scene.solids.end(), moved.begin(), moved.end());
        d.next_pallet = true;
        d.next_gap_m = gap + 0.1 * attempt;
        break;
      }
    }
  }

  // A wall or a rack at the edge of the view, beyond a side of the arch.
  if (rng.chance(0.3)) {
    const int s = rng.chance(0.5) ? 0 : 1;
    const double sign = s == 0 ? -1.0 : 1.0;
    const double cam = ad.side_y[s];
    std::vector<Solid> wr;
    const Frame wf{{0.0, 0.0}, 0.0};
    if (rng.chance(0.5)) {
      const double y = std::max(1.9, cam + 0.3) + rng.uniform(0.0, 0.6);
      wr.push_back(
          box(wf, {0, sign * (y + 0.1), 1.5}, {8.0, 0.2, 3.0}, MaterialId::Concrete, rgb(190, 188, 180), Solid::Role::Clutter));
      if (!collides(wr, rs.scene.solids)) d.wall = true;
    } else {
      const double y = std::max(1.7, cam + 0.2) + rng.uniform(0.0, 0.6);
      const Rgb8 col = rng.chance(0.5) ? rgb(220, 110, 30) : rgb(40, 80, 170);
      for (double x : {-1.76, 0.0, 1.76})
        for (double yy : {y + 0.04, y + 0.86})
          wr.push_back(box(wf, {x, sign * yy, 1.2}, {0.08, 0.08, 2.4}, MaterialId::PaintedMetal, col, Solid::Role::Clutter));
      for (double z : {0.12, 1.0, 1.9})
        for (double x : {-0.88, 0.88}) {
          wr.push_back(
              box(wf, {x, sign * (y + 0.45), z}, {1.68, 0.74, 0.04}, MaterialId::PaintedMetal, col, Solid::Role::Clutter));
          if (rng.chance(0.6)) {
            const double h = rng.uniform(0.2, 0.6);
            wr.push_back(box(wf, {x + rng.uniform(-0.4, 0.4), sign * (y + 0.45), z + 0.02 + h / 2},
                             {rng.uniform(0.3, 0.7), rng.uniform(0.3, 0.6), h}, MaterialId::Cardboard, rgb(181, 140, 92),
                             Solid::Role::Clutter));
          }
        }
      if (!collides(wr, rs.scene.solids)) d.rack = true;
    }
    if (d.wall || d.rack) rs.scene.solids.insert(rs.scene.solids.end(), wr.begin(), wr.end());
  }

  // A carton or a roll of stretch film on the floor beside the pallet.
  if (rng.chance(0.25)) {
    const bool film = rng.chance(0.4);
    for (int attempt = 0; attempt < 8; ++attempt) {
      std::vector<Solid> item;
      const double dist = rng.uniform(0.05, 0.5);
      double x, y;
      if (rng.chance(0.8)) {
        const double side = rng.sign();
        x = rng.uniform(-ps.L / 2, ps.L / 2);
        y = side > 0 ? gy1 + dist + 0.25 : gy0 - dist - 0.25;
      } else {
        x = gx0 - dist - 0.25;
        y = rng.uniform(-ps.W / 2, ps.W / 2);
      }
      const double yaw = rng.uniform(-kPi, kPi);
      const Eigen::Vector3d at = pf.at(x, y, 0);
      const Frame itf{Eigen::Vector2d(at.x(), at.y()), yaw};
      if (film) {
        const double r = rng.uniform(0.05, 0.075), h = rng.uniform(0.4, 0.5);
        if (rng.chance(0.5)) {
          item.push_back(cylinder(itf, {0, 0, h / 2}, r, h, MaterialId::StretchFilm, material(MaterialId::StretchFilm).color,
                                  Solid::Role::Clutter));
        } else {
          item.push_back(cylinder(itf, {0, 0, r}, r, h, MaterialId::StretchFilm, material(MaterialId::StretchFilm).color,
                                  Solid::Role::Clutter, rot_y(kPi / 2)));
        }
      } else {
        const Eigen::Vector3d size(rng.uniform(0.2, 0.5), rng.uniform(0.2, 0.5), rng.uniform(0.15, 0.5));
        item.push_back(box(itf, {0, 0, size.z() / 2}, size, MaterialId::Cardboard, rgb(181, 140, 92), Solid::Role::Clutter));
      }
      if (collides(item, rs.scene.solids)) continue;
      rs.scene.solids.insert(rs.scene.solids.end(), item.begin(), item.end());
      (film ? d.floor_film : d.floor_carton) = true;
      break;
    }
  }

  // The truth of the goods alone, and what a correct pipeline must say.
  Scene& sc = rs.scene;
  sc.name = "random-" + std::to_string(seed);
  compute_truth(sc);
  sc.truth.volume_m3 = envelope_volume(sc, sc.deck_height_m);
  sc.truth.arch_class = arch_class_name(d.arch_class);
  sc.truth.scene = sc.name;
  if (options.visibility) expect(rs);

  char buf[1024];
  static const char* kStyle[] = {"stacks", "cylinders", "stacks and cylinders", "shrink-wrapped"};
  static const char* kHandling[] = {"no truck", "hand truck", "forklift"};
  static const char* kPerson[] = {"", ", operator holding the handle", ", operator beside", ", operator touching the load"};
  char vehicle[96] = "";
  if (d.handling == Handling::HandTruck)
    std::snprintf(vehicle, sizeof vehicle, " (handle %.0f deg, foot %.2f m)", d.handle_deg, d.foot_m);
  else if (d.handling == Handling::Forklift)
    std::snprintf(vehicle, sizeof vehicle, " (mast %.2f m)", d.mast_m);
  std::snprintf(buf, sizeof buf,
                "%s arch [%s]; %s pallet, yaw %.1f deg, lift %.3f m; %s: %d cells%s, %d boxes, %d upright and %d lying "
                "cylinders, %d dark and %d bright cartons%s%s%s; %s%s%s%s%s%s%s%s",
                arch_class_name(d.arch_class), ad.text.c_str(), pallet_kind_name(d.pallet), d.pallet_yaw_deg, d.lift_m,
                kStyle[static_cast<int>(d.style)], d.stacks, d.max_gap_m >= 0.02 ? " with gaps" : "", d.boxes,
                d.cylinders_upright, d.cylinders_lying, d.dark_cartons, d.bright_cartons, d.leaning ? ", a leaning box" : "",
                d.yawed_box ? ", a turned box" : "", d.tall ? ", taller than the arch allows" : "",
                kHandling[static_cast<int>(d.handling)], vehicle, kPerson[static_cast<int>(d.person)],
                d.next_pallet ? ", next pallet queued" : "", d.wall ? ", a wall" : "", d.rack ? ", a rack" : "",
                d.floor_carton ? ", a carton on the floor" : "", d.floor_film ? ", a film roll on the floor" : "");
  sc.description = buf;
  sc.truth.description = buf;
  return rs;
}

}  // namespace palvol::sim
