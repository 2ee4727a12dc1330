#include "palvol/hal/arch.hpp"

#include "palvol/platform/config_reader.hpp"

#include <cmath>
#include <numbers>
#include <utility>

namespace palvol {

SensorEffects SensorEffects::none() {
  SensorEffects e;
  e.noise = e.quantisation = e.projector_shadow = e.edge_dropout = e.material_dropout = false;
  e.flying_pixels = e.multipath = e.specular = e.interference = e.placement_jitter = false;
  return e;
}

Result<ArchGeometry> Arch::geometry() const {
  if (cameras.empty() || cameras.size() > static_cast<std::size_t>(kMaxCameras))
    return fail("arch " + name + ": expected 1 to " + std::to_string(kMaxCameras) + " cameras, got " +
                std::to_string(cameras.size()));
  ArchGeometry g;
  g.camera_count = static_cast<int>(cameras.size());
  for (std::size_t i = 0; i < cameras.size(); ++i) g.cameras[i] = cameras[i].model;
  return g;
}

Pose look_at(const Eigen::Vector3d& position, const Eigen::Vector3d& target, const Eigen::Vector3d& image_down) {
  const Eigen::Vector3d z = (target - position).normalized();
  Eigen::Vector3d y = image_down - z * z.dot(image_down);
  y.normalize();
  const Eigen::Vector3d x = y.cross(z);
  Pose p = Pose::Identity();
  p.linear().col(0) = x;
  p.linear().col(1) = y;
  p.linear().col(2) = z;
  p.translation() = position;
  return p;
}

Intrinsics intrinsics_from_fov(int width, int height, double hfov_deg, double vfov_deg) {
  Intrinsics k;
  k.width = width;
  k.height = height;
  const double d2r = std::numbers::pi / 180.0;
  k.fx = (width / 2.0) / std::tan(hfov_deg * d2r / 2.0);
  k.fy = (height / 2.0) / std::tan(vfov_deg * d2r / 2.0);
  // Pixel centres are at integer coordinates (OpenCV), so the image centre is (w-1)/2.
  k.cx = (width - 1) / 2.0;
  k.cy = (height - 1) / 2.0;
  return k;
}

namespace {
ArchCamera make_camera(const char* name, Technology t, int w, int h, double hfov, double vfov, bool color, bool intensity,
                       Eigen::Vector3d pos, Eigen::Vector3d target, Eigen::Vector3d down, double rmin, double rmax) {
  ArchCamera c;
  c.model.name = name;
  c.model.technology = t;
  c.model.intrinsics = intrinsics_from_fov(w, h, hfov, vfov);
  c.model.camera_to_world = look_at(pos, target, down);
  c.model.has_color = color;
  c.model.has_intensity = intensity;
  c.min_range_m = rmin;
  c.max_range_m = rmax;
  return c;
}
}  // namespace

Arch paper_arch() {
  Arch a;
  a.name = "paper-fig12";
  // Side cameras 1.5 m from the centre line, 1.4 m up, looking down ~30° at the load's side:
  // the pallet's side face is 1.1-1.3 m away, the Xtion's best range (paper §2.1, §2.4).
  a.cameras.push_back(make_camera("left", Technology::StructuredLight, 640, 480, 58.0, 45.0, true, false, {0.0, -1.5, 1.4},
                                  {0.0, 0.0, 0.55}, {0, 0, -1}, 0.8, 3.5));
  a.cameras.push_back(make_camera("right", Technology::StructuredLight, 640, 480, 58.0, 45.0, false, false, {0.0, 1.5, 1.4},
                                  {0.0, 0.0, 0.55}, {0, 0, -1}, 0.8, 3.5));
  // SR4000 on top, optical axis perpendicular to the floor (paper §2.4, Fig. 12).
  a.cameras.push_back(make_camera("top", Technology::TimeOfFlight, 176, 144, 43.6, 34.6, false, true, {0.0, 0.0, 2.5},
                                  {0.0, 0.0, 0.0}, {0, -1, 0}, 0.1, 5.0));
  a.working_volume.min = Eigen::Vector3f(-0.95f, -0.75f, 0.0f);
  a.working_volume.max = Eigen::Vector3f(0.95f, 0.75f, 2.0f);
  return a;
}

namespace {
Result<Arch> read_arch(const ConfigNode& root) {
  PALVOL_CHECK(root.reject_unknown({"name", "working_volume", "camera", "simulation"}));
  Arch a;
  PALVOL_TRY(name, root.string("name"));
  a.name = name;
  PALVOL_TRY(wv, root.table("working_volume"));
  PALVOL_CHECK(wv.reject_unknown({"min_m", "max_m"}));
  PALVOL_TRY(wmin, wv.numbers("min_m", 3, -20, 20));
  PALVOL_TRY(wmax, wv.numbers("max_m", 3, -20, 20));
  for (int i = 0; i < 3; ++i) {
    if (wmax[static_cast<std::size_t>(i)] <= wmin[static_cast<std::size_t>(i)])
      return fail(wv.where("max_m") + "each component must be greater than min_m's");
    a.working_volume.min[i] = static_cast<float>(wmin[static_cast<std::size_t>(i)]);
    a.working_volume.max[i] = static_cast<float>(wmax[static_cast<std::size_t>(i)]);
  }
  PALVOL_TRY(cams, root.tables("camera"));
  if (cams.empty() || cams.size() > static_cast<std::size_t>(kMaxCameras))
    return fail(root.where("camera") + "expected 1 to " + std::to_string(kMaxCameras) + " [[camera]] entries");
  for (const auto& c : cams) {
    PALVOL_CHECK(c.reject_unknown({"name", "technology", "width", "height", "fov_deg", "color", "intensity", "position_m",
                                   "look_at_m", "image_down", "range_m", "baseline_m"}));
    ArchCamera sc;
    PALVOL_TRY(cname, c.string("name"));
    for (const auto& other : a.cameras)
      if (other.model.name == cname) return fail(c.where("name") + "duplicate camera name \"" + cname + "\"");
    sc.model.name = cname;
    PALVOL_TRY(tech, c.choice("technology", {"structured_light", "tof"}));
    sc.model.technology = tech == "tof" ? Technology::TimeOfFlight : Technology::StructuredLight;
    PALVOL_TRY(w, c.integer("width", 8, 16384));
    PALVOL_TRY(h, c.integer("height", 8, 16384));
    PALVOL_TRY(fov, c.numbers("fov_deg", 2, 1, 170));
    sc.model.intrinsics = intrinsics_from_fov(static_cast<int>(w), static_cast<int>(h), fov[0], fov[1]);
    PALVOL_TRY(col, c.boolean_or("color", false));
    PALVOL_TRY(inten, c.boolean_or("intensity", sc.model.technology == Technology::TimeOfFlight));
    if (inten && sc.model.technology != Technology::TimeOfFlight)
      return fail(c.where("intensity") + "only a tof camera has an intensity (amplitude) image");
    if (col && sc.model.technology == Technology::TimeOfFlight)
      return fail(c.where("color") + "the simulated tof camera has no colour sensor");
    sc.model.has_color = col;
    sc.model.has_intensity = inten;
    PALVOL_TRY(pos, c.numbers("position_m", 3, -20, 20));
    PALVOL_TRY(tgt, c.numbers("look_at_m", 3, -20, 20));
    std::vector<double> down_default{0, 0, -1};
    std::vector<double> down = down_default;
    if (c.has("image_down")) {
      PALVOL_TRY(d, c.numbers("image_down", 3, -1, 1));
      down = d;
    }
    const Eigen::Vector3d p(pos[0], pos[1], pos[2]), t(tgt[0], tgt[1], tgt[2]), dn(down[0], down[1], down[2]);
    if ((t - p).norm() < 1e-3) return fail(c.where("look_at_m") + "must differ from position_m");
    const Eigen::Vector3d view = (t - p).normalized();
    if ((dn - view * view.dot(dn)).norm() < 1e-3)
      return fail(c.where("image_down") +
                  "must not be parallel to the viewing direction (set it for a camera looking straight down)");
    sc.model.camera_to_world = look_at(p, t, dn);
    const bool tof = sc.model.technology == Technology::TimeOfFlight;
    std::vector<double> range_default{tof ? 0.1 : 0.8, tof ? 5.0 : 3.5};
    std::vector<double> range = range_default;
    if (c.has("range_m")) {
      PALVOL_TRY(r, c.numbers("range_m", 2, 0.01, 100));
      if (r[1] <= r[0]) return fail(c.where("range_m") + "the maximum must exceed the minimum");
      range = r;
    }
    sc.min_range_m = range[0];
    sc.max_range_m = range[1];
    PALVOL_TRY(b, c.number_or("baseline_m", 0.075, 0.0, 1.0));
    sc.baseline_m = b;
    a.cameras.push_back(std::move(sc));
  }
  if (auto s = root.optional_table("simulation")) {
    PALVOL_CHECK(s->reject_unknown({"noise", "quantisation", "projector_shadow", "edge_dropout", "material_dropout",
                                    "flying_pixels", "multipath", "specular", "interference", "placement_jitter"}));
    SensorEffects& e = a.effects;
    bool* flags[] = {&e.noise,         &e.quantisation, &e.projector_shadow, &e.edge_dropout, &e.material_dropout,
                     &e.flying_pixels, &e.multipath,    &e.specular,         &e.interference, &e.placement_jitter};
    const char* names[] = {"noise",         "quantisation", "projector_shadow", "edge_dropout", "material_dropout",
                           "flying_pixels", "multipath",    "specular",         "interference", "placement_jitter"};
    for (std::size_t i = 0; i < std::size(names); ++i) {
      PALVOL_TRY(v, s->boolean_or(names[i], true));
      *flags[i] = v;
    }
  }
  return a;
}
}  // namespace

Result<Arch> load_arch(const std::filesystem::path& path) {
  PALVOL_TRY(root, ConfigNode::parse_file(path));
  return read_arch(root);
}

Result<Arch> parse_arch(std::string_view text, std::string source_name) {
  PALVOL_TRY(root, ConfigNode::parse_string(text, std::move(source_name)));
  return read_arch(root);
}

}  // namespace palvol
