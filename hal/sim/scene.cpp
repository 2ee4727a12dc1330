#include "palvol/hal/sim/scene.hpp"

#include "palvol/platform/files.hpp"
#include "palvol/platform/json_reader.hpp"

#include <algorithm>
#include <cmath>
#include <numbers>

namespace palvol::sim {

namespace {

// IR albedos: cardboard/wood/paper are diffuse and bright at 850 nm; black polymer returns a few
// percent diffusely but is glossy (paper §2.1, §3.3: low Mesa intensity, specular reflections).
constexpr Material kMaterials[] = {
    {"concrete", 0.30f, 0.0f, 0.002f, {128, 126, 120}},
    {"cardboard", 0.55f, 0.0f, 0.002f, {181, 140, 92}},
    {"wood", 0.45f, 0.0f, 0.003f, {205, 172, 120}},
    {"black_plastic", 0.04f, 1.2f, 0.06f, {24, 24, 27}},
    {"white_plastic", 0.80f, 0.15f, 0.002f, {232, 232, 228}},
    {"paper", 0.75f, 0.0f, 0.002f, {242, 240, 232}},
    {"painted_metal", 0.35f, 0.3f, 0.004f, {200, 64, 40}},
    {"fabric", 0.30f, 0.0f, 0.004f, {46, 62, 118}},
    // Random scenes (docs/simulator.md): black-printed cartons absorb the IR as they absorb the
    // visible light and lose the structured-light pattern like the black pallet; stretch film is
    // glossy and diffuses a little less than the cartons under it.
    {"dark_cardboard", 0.05f, 0.0f, 0.05f, {34, 31, 29}},
    {"stretch_film", 0.50f, 0.6f, 0.02f, {214, 220, 226}},
};
static_assert(std::size(kMaterials) == static_cast<std::size_t>(MaterialId::Count));

double deg2rad(double d) { return d * std::numbers::pi / 180.0; }

Eigen::Matrix3d yaw_matrix(double yaw_rad) { return Eigen::AngleAxisd(yaw_rad, Eigen::Vector3d::UnitZ()).toRotationMatrix(); }

// "color": [r, g, b], 0-255, or the material's colour.
Result<Rgb8> color_of(const JsonReader& obj, Rgb8 fallback) {
  if (!obj.has("color")) return fallback;
  PALVOL_TRY(v, obj.numbers("color", 3, 0, 255));
  return Rgb8{static_cast<std::uint8_t>(v[0]), static_cast<std::uint8_t>(v[1]), static_cast<std::uint8_t>(v[2])};
}

Result<MaterialId> material_of(const JsonReader& obj, MaterialId fallback) {
  auto field = obj.optional("material");
  if (!field) return fallback;
  PALVOL_TRY(name, field->as_string());
  auto m = material_from_name(name);
  if (!m) return field->error(m.error().message);
  return *m;
}

Solid make_solid(const Eigen::Vector3d& c, const Eigen::Matrix3d& r, const Eigen::Vector3d& size, MaterialId m, Rgb8 col,
                 Solid::Role role) {
  Solid s;
  s.center = c;
  s.rotation = r;
  s.half_size = size / 2.0;
  s.material = m;
  s.color = col;
  s.role = role;
  return s;
}

// Pallet frame: origin at the pallet's centre on the floor, x along its 1200 mm side.
struct PalletFrame {
  Eigen::Vector2d center;
  double yaw = 0;
  double lift = 0;
  [[nodiscard]] Eigen::Vector3d to_world(double x, double y, double z) const {
    const Eigen::Vector2d xy = center + Eigen::Rotation2Dd(yaw) * Eigen::Vector2d(x, y);
    return {xy.x(), xy.y(), lift + z};
  }
};

// EUR pallet (EN 13698-1): 1200 x 800 x 144 mm; 3 bottom boards, 9 blocks, 3 stringer boards and
// 5 top boards with gaps. A plastic pallet uses the same frame with a closed top deck.
void add_pallet(std::vector<Solid>& out, const PalletFrame& f, MaterialId m, Rgb8 col, bool closed_deck) {
  const Eigen::Matrix3d r = yaw_matrix(f.yaw);
  auto add = [&](double cx, double cy, double cz, double sx, double sy, double sz) {
    out.push_back(make_solid(f.to_world(cx, cy, cz), r, {sx, sy, sz}, m, col, Solid::Role::Pallet));
  };
  const double board = 0.022, block = 0.078;
  const double ys[3] = {-0.35, 0.0, 0.35}, wy[3] = {0.100, 0.145, 0.100};
  const double xs[3] = {-0.5275, 0.0, 0.5275};
  for (int i = 0; i < 3; ++i) add(0, ys[i], board / 2, 1.2, wy[i], board);  // bottom boards
  for (double x : xs)
    for (int i = 0; i < 3; ++i) add(x, ys[i], board + block / 2, 0.145, wy[i], block);  // blocks
  for (double x : xs) add(x, 0, board + block + board / 2, 0.145, 0.8, board);          // stringer boards
  const double ztop = 2 * board + block + board / 2;
  if (closed_deck) {
    add(0, 0, ztop, 1.2, 0.8, board);
  } else {
    const double yb[5] = {-0.3275, -0.16375, 0.0, 0.16375, 0.3275}, wb[5] = {0.145, 0.100, 0.145, 0.100, 0.145};
    for (int i = 0; i < 5; ++i) add(0, yb[i], ztop, 1.2, wb[i], board);
  }
}

// A hand pallet truck entering the pallet's short side from +x: forks in the pallet's openings,
// the chassis 5 cm in front of the pallet and the handle leaning away from it.
void add_truck(std::vector<Solid>& out, const PalletFrame& f, double handle_deg) {
  const Eigen::Matrix3d r = yaw_matrix(f.yaw);
  const MaterialId m = MaterialId::PaintedMetal;
  const Rgb8 col = material(m).color;
  for (double y : {-0.186, 0.186})
    out.push_back(make_solid(f.to_world(-0.0, y, 0.070), r, {1.15, 0.16, 0.06}, m, col, Solid::Role::Truck));
  out.push_back(make_solid(f.to_world(0.80, 0, 0.15), r, {0.30, 0.56, 0.26}, m, col, Solid::Role::Truck));
  const Eigen::Vector3d wheel = f.to_world(0.80, 0, 0.0);
  out.push_back(make_solid({wheel.x(), wheel.y(), 0.10}, r, {0.18, 0.10, 0.20}, MaterialId::BlackPlastic, {20, 20, 20},
                           Solid::Role::Truck));
  const double a = deg2rad(handle_deg), len = 1.15;
  const Eigen::Matrix3d tilt = r * Eigen::AngleAxisd(a, Eigen::Vector3d::UnitY()).toRotationMatrix();
  const Eigen::Vector3d base = f.to_world(0.85, 0, 0.28);
  const Eigen::Vector3d axis = tilt * Eigen::Vector3d::UnitZ();
  out.push_back(make_solid(base + axis * len / 2, tilt, {0.04, 0.04, len}, m, col, Solid::Role::Truck));
  out.push_back(make_solid(base + axis * len, tilt, {0.04, 0.40, 0.04}, m, col, Solid::Role::Truck));
}

void add_operator(std::vector<Solid>& out, const Eigen::Vector2d& at, double yaw) {
  const Eigen::Matrix3d r = yaw_matrix(yaw);
  const MaterialId m = MaterialId::Fabric;
  const Rgb8 col = material(m).color;
  auto w = [&](double x, double y, double z) {
    const Eigen::Vector2d xy = at + Eigen::Rotation2Dd(yaw) * Eigen::Vector2d(x, y);
    return Eigen::Vector3d(xy.x(), xy.y(), z);
  };
  for (double y : {-0.10, 0.10}) out.push_back(make_solid(w(0, y, 0.43), r, {0.13, 0.13, 0.86}, m, col, Solid::Role::Operator));
  out.push_back(make_solid(w(0, 0, 1.16), r, {0.24, 0.40, 0.60}, m, col, Solid::Role::Operator));
  for (double y : {-0.25, 0.25})
    out.push_back(make_solid(w(0.05, y, 1.15), r, {0.10, 0.09, 0.58}, m, col, Solid::Role::Operator));
  out.push_back(make_solid(w(0, 0, 1.60), r, {0.20, 0.17, 0.24}, m, {220, 180, 150}, Solid::Role::Operator));
}

}  // namespace

// Separating-axis test for two oriented boxes; `slack` lets faces touch (stacked boxes). A cylinder
// is tested as its bounding box (half_size is that box), which is conservative.
bool overlaps(const Solid& a, const Solid& b, double slack) {
  const Eigen::Matrix3d R = a.rotation.transpose() * b.rotation;
  const Eigen::Vector3d t = a.rotation.transpose() * (b.center - a.center);
  const Eigen::Matrix3d AbsR = R.cwiseAbs().array() + 1e-9;
  const Eigen::Vector3d ea = a.half_size, eb = b.half_size;
  for (int i = 0; i < 3; ++i)
    if (std::abs(t[i]) > ea[i] + AbsR.row(i).dot(eb) - slack) return false;
  for (int j = 0; j < 3; ++j)
    if (std::abs(t.dot(R.col(j))) > eb[j] + AbsR.col(j).dot(ea) - slack) return false;
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j) {
      const int i1 = (i + 1) % 3, i2 = (i + 2) % 3, j1 = (j + 1) % 3, j2 = (j + 2) % 3;
      const double ra = ea[i1] * AbsR(i2, j) + ea[i2] * AbsR(i1, j);
      const double rb = eb[j1] * AbsR(i, j2) + eb[j2] * AbsR(i, j1);
      // The edge-pair axis a_i x b_j has length sin(angle); for parallel edges it vanishes and
      // the projections are all zero, so the slack must shrink with it.
      const double len = std::sqrt(std::max(0.0, 1.0 - R(i, j) * R(i, j)));
      if (std::abs(t[i2] * R(i1, j) - t[i1] * R(i2, j)) > ra + rb - slack * len) return false;
    }
  return true;
}

namespace {

std::array<Eigen::Vector3d, 8> corners(const Solid& s) {
  std::array<Eigen::Vector3d, 8> c;
  for (int i = 0; i < 8; ++i) {
    const Eigen::Vector3d q((i & 1) ? 1 : -1, (i & 2) ? 1 : -1, (i & 4) ? 1 : -1);
    c[static_cast<std::size_t>(i)] = s.center + s.rotation * q.cwiseProduct(s.half_size);
  }
  return c;
}

}  // namespace

double Solid::volume() const {
  if (shape == Shape::Cylinder) return std::numbers::pi * half_size.x() * half_size.x() * 2.0 * half_size.z();
  return 8.0 * half_size.prod();
}

double Solid::top() const {
  if (shape == Shape::Cylinder) {
    // The rim's highest point: the axis' rise plus the radius across it.
    const double az = std::abs(rotation(2, 2));
    return center.z() + half_size.z() * az + half_size.x() * std::sqrt(std::max(0.0, 1.0 - az * az));
  }
  return center.z() + rotation.row(2).cwiseAbs().dot(half_size);
}

std::vector<Eigen::Vector3d> outline_points(const Solid& s, int rim_points) {
  std::vector<Eigen::Vector3d> out;
  if (s.shape == Solid::Shape::Box) {
    const auto c = corners(s);
    out.assign(c.begin(), c.end());
    return out;
  }
  out.reserve(2 * static_cast<std::size_t>(rim_points));
  for (int k = 0; k < rim_points; ++k) {
    const double a = 2.0 * std::numbers::pi * k / rim_points;
    for (double z : {-s.half_size.z(), s.half_size.z()})
      out.push_back(s.center + s.rotation * Eigen::Vector3d(s.half_size.x() * std::cos(a), s.half_size.x() * std::sin(a), z));
  }
  return out;
}

// The smallest upright box around the load: its footprint is the minimum-area rectangle of every
// corner's (x, y), a cylinder's rims sampled every 1°. Brute force over the angle, then refined:
// independent of the pipeline's calipers.
namespace {

// The load's placement on `pallet` from its outline points `pts` (world x, y) and its minimum-area
// rectangle at `angle` (its long side along angle + 90° when `turned`).
PlacementTruth placement_truth(const PalletOutline& pallet, const std::vector<Eigen::Vector2d>& pts, double angle, bool turned) {
  const double c = std::cos(angle), s = std::sin(angle);
  double u0 = 1e9, u1 = -1e9, v0 = 1e9, v1 = -1e9;
  for (const auto& p : pts) {
    const double u = c * p.x() + s * p.y(), v = -s * p.x() + c * p.y();
    u0 = std::min(u0, u), u1 = std::max(u1, u), v0 = std::min(v0, v), v1 = std::max(v1, v);
  }
  const double mu = 0.5 * (u0 + u1), mv = 0.5 * (v0 + v1);
  const Eigen::Vector2d centre(c * mu - s * mv, s * mu + c * mv);
  const double pc = std::cos(pallet.yaw_rad), ps = std::sin(pallet.yaw_rad);
  auto local = [&](const Eigen::Vector2d& q) {
    const Eigen::Vector2d d = q - pallet.center;
    return Eigen::Vector2d(pc * d.x() + ps * d.y(), -ps * d.x() + pc * d.y());
  };
  PlacementTruth t;
  t.offset_mm = 1000.0 * local(centre);
  double rot = std::remainder(angle + (turned ? std::numbers::pi / 2 : 0.0) - pallet.yaw_rad, std::numbers::pi);
  if (rot <= -std::numbers::pi / 2) rot += std::numbers::pi;
  t.rotation_deg = rot * 180.0 / std::numbers::pi;
  double x0 = 1e9, x1 = -1e9, y0 = 1e9, y1 = -1e9;
  for (const auto& p : pts) {
    const Eigen::Vector2d q = local(p);
    x0 = std::min(x0, q.x()), x1 = std::max(x1, q.x()), y0 = std::min(y0, q.y()), y1 = std::max(y1, q.y());
  }
  const double hl = 0.5 * pallet.length_m, hw = 0.5 * pallet.width_m;
  t.overhang_mm = {1000.0 * std::max(0.0, x1 - hl), 1000.0 * std::max(0.0, -x0 - hl), 1000.0 * std::max(0.0, y1 - hw),
                   1000.0 * std::max(0.0, -y0 - hw)};
  return t;
}

}  // namespace

void compute_truth(Scene& scene) {
  scene.truth.boxes.clear();
  std::vector<Eigen::Vector2d> pts;
  double top = scene.deck_height_m;
  double volume = 0;
  for (const Solid& s : scene.solids) {
    if (s.role != Solid::Role::Load) continue;
    volume += s.volume();
    for (const auto& c : outline_points(s)) {
      pts.emplace_back(c.x(), c.y());
      if (s.shape == Solid::Shape::Box) top = std::max(top, c.z());
    }
    if (s.shape == Solid::Shape::Cylinder) top = std::max(top, s.top());
    BoxTruth b;
    b.center = s.center;
    b.size = 2.0 * s.half_size;
    const Eigen::Vector3d ax = s.rotation.col(0);
    b.yaw_deg = std::atan2(ax.y(), ax.x()) * 180.0 / std::numbers::pi;
    if (s.shape == Solid::Shape::Cylinder) {
      b.cylinder = true;
      b.axis = s.rotation.col(2);
    }
    scene.truth.boxes.push_back(b);
  }
  auto extent = [&](double a, double& l, double& w) {
    const double c = std::cos(a), s = std::sin(a);
    double x0 = 1e9, x1 = -1e9, y0 = 1e9, y1 = -1e9;
    for (const auto& p : pts) {
      const double u = c * p.x() + s * p.y(), v = -s * p.x() + c * p.y();
      x0 = std::min(x0, u), x1 = std::max(x1, u), y0 = std::min(y0, v), y1 = std::max(y1, v);
    }
    l = x1 - x0, w = y1 - y0;
  };
  double best = 1e18, best_a = 0;
  for (int i = 0; i < 1800; ++i) {
    const double a = deg2rad(i * 0.05);
    double l, w;
    extent(a, l, w);
    if (l * w < best) best = l * w, best_a = a;
  }
  for (int i = -100; i <= 100; ++i) {
    const double a = best_a + deg2rad(i * 0.0005);
    double l, w;
    extent(a, l, w);
    if (l * w < best) best = l * w, best_a = a;
  }
  double l = 0, w = 0;
  if (!pts.empty()) extent(best_a, l, w);
  scene.truth.placement.reset();
  if (scene.pallet && !pts.empty()) scene.truth.placement = placement_truth(*scene.pallet, pts, best_a, l < w);
  scene.truth.volume_m3 = volume;
  scene.truth.length_mm = std::max(l, w) * 1000.0;
  scene.truth.width_mm = std::min(l, w) * 1000.0;
  scene.truth.height_mm = (top - scene.deck_height_m) * 1000.0;
}

const Material& material(MaterialId id) { return kMaterials[static_cast<std::size_t>(id)]; }

Result<MaterialId> material_from_name(std::string_view name) {
  for (std::size_t i = 0; i < std::size(kMaterials); ++i)
    if (name == kMaterials[i].name) return static_cast<MaterialId>(i);
  std::string list;
  for (const auto& m : kMaterials) list += (list.empty() ? "" : ", ") + std::string(m.name);
  return fail("unknown material \"" + std::string(name) + "\" (known: " + list + ")");
}

Result<Scene> load_scene(const std::filesystem::path& path) {
  auto text = read_text_file(path);
  if (!text) return std::unexpected(text.error());
  return parse_scene(*text, path.string());
}

Result<Scene> parse_scene(const std::string& json_text, const std::string& source) {
  PALVOL_TRY(doc, parse_json(json_text, source));
  const JsonReader root(doc, source);
  PALVOL_CHECK(root.require_object("a JSON object"));
  PALVOL_CHECK(root.reject_unknown({"format", "name", "description", "pallet", "truck", "operator", "boxes", "clutter"}));
  PALVOL_CHECK(root.choice("format", {"palvol-scene/1"}));

  Scene scene;
  PALVOL_TRY(name, root.string("name"));
  PALVOL_TRY(desc, root.string_or("description", std::string()));
  scene.name = name;
  scene.description = desc;

  // Pallet.
  PalletFrame pf;
  pf.center = Eigen::Vector2d::Zero();
  double pallet_height = 0.144;
  {
    PALVOL_TRY(p, root.object("pallet", "an object with type, center, yaw_deg, lift_m"));
    PALVOL_CHECK(p.reject_unknown({"type", "material", "color", "center", "yaw_deg", "lift_m"}));
    PALVOL_TRY(type, p.choice_or("type", "plastic", {"eur", "plastic", "none"}));
    PALVOL_TRY(mat, material_of(p, type == "eur" ? MaterialId::Wood : MaterialId::BlackPlastic));
    PALVOL_TRY(col, color_of(p, material(mat).color));
    PALVOL_TRY(center, p.numbers_or("center", {0.0, 0.0}, -2, 2));
    PALVOL_TRY(yaw, p.number_or("yaw_deg", 0.0, -45, 45));
    PALVOL_TRY(lift, p.number_or("lift_m", 0.05, 0, 0.3));
    pf.center = Eigen::Vector2d(center[0], center[1]);
    pf.yaw = deg2rad(yaw);
    pf.lift = lift;
    if (type == "none") {
      pallet_height = 0;
    } else {
      add_pallet(scene.solids, pf, mat, col, type == "plastic");
      scene.pallet = PalletOutline{pf.center, pf.yaw, 1.2, 0.8};
    }
  }
  scene.deck_height_m = pf.lift + pallet_height;

  if (auto t = root.optional("truck")) {
    if (t->value().is_boolean()) {
      if (t->value().get<bool>()) add_truck(scene.solids, pf, 20.0);
    } else if (t->value().is_object()) {
      PALVOL_CHECK(t->reject_unknown({"handle_deg"}));
      PALVOL_TRY(h, t->number_or("handle_deg", 20.0, -10, 80));
      add_truck(scene.solids, pf, h);
    } else {
      return t->expected("true, false or an object");
    }
  }

  if (auto o = root.optional("operator"); o && !o->value().is_null()) {
    PALVOL_CHECK(o->require_object("an object"));
    PALVOL_CHECK(o->reject_unknown({"position", "yaw_deg"}));
    PALVOL_TRY(pos, o->numbers("position", 2, -5, 5));
    PALVOL_TRY(yaw, o->number_or("yaw_deg", 0.0, -360, 360));
    add_operator(scene.solids, Eigen::Vector2d(pos[0], pos[1]), deg2rad(yaw));
  }

  const std::size_t first_load = scene.solids.size();
  PALVOL_TRY(boxes, root.array("boxes", "a list of boxes"));
  for (std::size_t i = 0; i < boxes.size(); ++i) {
    const JsonReader b = boxes.element(i);
    PALVOL_CHECK(b.require_object("an object"));
    PALVOL_CHECK(b.reject_unknown({"at", "size", "yaw_deg", "tilt_deg", "material", "color", "note"}));
    PALVOL_TRY(at, b.numbers("at", 3, -2, 3));
    PALVOL_TRY(size, b.numbers("size", 3, 0.01, 3));
    PALVOL_TRY(yaw, b.number_or("yaw_deg", 0.0, -360, 360));
    PALVOL_TRY(tilt, b.number_or("tilt_deg", 0.0, -45, 45));
    PALVOL_TRY(mat, material_of(b, MaterialId::Cardboard));
    PALVOL_TRY(col, color_of(b, material(mat).color));
    if (at[2] < 0) return b.error_at("at", "the box's base must be on or above the deck (z >= 0)");
    // Orientation: yaw about the vertical (pallet frame), then lean about the box's own x axis.
    const Eigen::Matrix3d r =
        yaw_matrix(pf.yaw + deg2rad(yaw)) * Eigen::AngleAxisd(deg2rad(tilt), Eigen::Vector3d::UnitX()).toRotationMatrix();
    Solid s = make_solid(Eigen::Vector3d::Zero(), r, Eigen::Vector3d(size[0], size[1], size[2]), mat, col, Solid::Role::Load);
    // "at" is the box's lowest point: (x, y) of the bottom centre in the pallet frame, z above deck.
    double lowest = 1e9;
    for (const auto& c : corners(s)) lowest = std::min(lowest, c.z());
    const Eigen::Vector3d base = pf.to_world(at[0], at[1], pallet_height + at[2]);
    s.center = Eigen::Vector3d(base.x(), base.y(), base.z() - lowest);
    scene.solids.push_back(s);
  }
  if (scene.solids.size() == first_load) return boxes.error("the load needs at least one box");

  if (auto cl = root.optional("clutter")) {
    PALVOL_CHECK(cl->require_array("a list"));
    for (std::size_t i = 0; i < cl->size(); ++i) {
      const JsonReader b = cl->element(i);
      PALVOL_CHECK(b.require_object("an object"));
      PALVOL_CHECK(b.reject_unknown({"center", "size", "yaw_deg", "material", "color", "note"}));
      PALVOL_TRY(c, b.numbers("center", 3, -10, 10));
      PALVOL_TRY(size, b.numbers("size", 3, 0.001, 20));
      PALVOL_TRY(yaw, b.number_or("yaw_deg", 0.0, -360, 360));
      PALVOL_TRY(mat, material_of(b, MaterialId::Concrete));
      PALVOL_TRY(col, color_of(b, material(mat).color));
      scene.solids.push_back(make_solid(Eigen::Vector3d(c[0], c[1], c[2]), yaw_matrix(deg2rad(yaw)),
                                        Eigen::Vector3d(size[0], size[1], size[2]), mat, col, Solid::Role::Clutter));
    }
  }

  // Boxes must not pass through each other or through the pallet (1 mm slack lets faces touch).
  for (std::size_t i = first_load; i < scene.solids.size(); ++i) {
    if (scene.solids[i].role != Solid::Role::Load) continue;
    for (std::size_t j = 0; j < scene.solids.size(); ++j) {
      if (j == i) continue;
      const auto& o = scene.solids[j];
      if (o.role == Solid::Role::Load && j < i) continue;
      if (o.role == Solid::Role::Truck || o.role == Solid::Role::Load || o.role == Solid::Role::Pallet ||
          o.role == Solid::Role::Operator || o.role == Solid::Role::Clutter) {
        if (overlaps(scene.solids[i], o, 0.001)) {
          const std::string what = o.role == Solid::Role::Load       ? "boxes[" + std::to_string(j - first_load) + "]"
                                   : o.role == Solid::Role::Pallet   ? std::string("the pallet")
                                   : o.role == Solid::Role::Truck    ? std::string("the pallet truck")
                                   : o.role == Solid::Role::Operator ? std::string("the operator")
                                                                     : std::string("clutter");
          return boxes.element(i - first_load).error("overlaps " + what);
        }
      }
    }
  }
  compute_truth(scene);
  return scene;
}

}  // namespace palvol::sim
