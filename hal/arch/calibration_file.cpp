#include "palvol/hal/calibration_file.hpp"

#include "palvol/base/numeric.hpp"
#include "palvol/platform/config_reader.hpp"
#include "palvol/platform/files.hpp"
#include "palvol/platform/json_reader.hpp"

#include <nlohmann/json.hpp>

#include <cmath>
#include <set>

namespace palvol::calib {

namespace {
using nlohmann::json;

json pose_json(const Pose& p) {
  json a = json::array();
  for (int r = 0; r < 4; ++r)
    for (int c = 0; c < 4; ++c) a.push_back(p.matrix()(r, c));
  return a;
}

}  // namespace

std::string to_json(const Calibration& c) {
  json j;
  j["format"] = kCalibrationFormat;
  j["created"] = c.created;
  j["method"] = c.method;
  j["sources"] = c.sources;
  j["reference_camera"] = c.reference;
  j["ground_plane"] = {c.ground.coeffs[0], c.ground.coeffs[1], c.ground.coeffs[2], c.ground.coeffs[3]};
  j["cameras"] = json::array();
  for (const auto& cc : c.cameras) {
    json k;
    k["name"] = cc.name;
    k["camera_to_world"] = pose_json(cc.camera_to_world);
    k["reference"] = cc.reference;
    k["keypoints"] = cc.keypoints;
    k["residual_rms_mm"] = cc.residual_rms_mm;
    if (cc.icp_run)
      k["icp"] = {{"partner", cc.icp_partner},
                  {"fitness_mm", cc.icp_fitness_mm},
                  {"change_mm", cc.icp_change_mm},
                  {"change_deg", cc.icp_change_deg}};
    j["cameras"].push_back(k);
  }
  return j.dump(2) + "\n";
}

namespace {

// What a file given as a calibration is when it is none (a TOML file, a capture manifest, a
// scene): said with what a calibration file is, before any field is read.
std::unexpected<Error> not_a_calibration(const std::string& src, const std::string& what) {
  return fail(src + ": not a calibration file (" + what + "; a calibration is the JSON file with \"format\": \"" +
              kCalibrationFormat + "\" that `palvol calibrate ... --out FILE` writes, docs/calibration.md)");
}

Result<> is_calibration(const Result<nlohmann::json>& doc, const std::string& src) {
  // Not JSON: the reader's message (it names the file and the place), and what was expected,
  // kept short: the daemon logs it in one line with what it does next.
  if (!doc) return fail(doc.error().message + " (expected a calibration file: JSON, \"format\": \"" + kCalibrationFormat + "\")");
  if (!doc->is_object()) return not_a_calibration(src, "JSON, but not an object");
  const auto format = doc->find("format");
  if (format == doc->end() || !format->is_string()) return not_a_calibration(src, "it has no \"format\"");
  const std::string f = format->get_ref<const std::string&>().substr(0, 60);
  // Another version of the calibration format is a calibration still: its field says so below.
  if (f.rfind("palvol-calibration/", 0) != 0) return not_a_calibration(src, "its format is \"" + f + "\"");
  return {};
}

}  // namespace

Result<Calibration> parse_calibration(const std::string& text, const std::string& src) {
  auto parsed = parse_json(text, src);
  PALVOL_CHECK(is_calibration(parsed, src));
  const nlohmann::json& doc = *parsed;
  const JsonReader root(doc, src);
  PALVOL_CHECK(root.choice("format", {kCalibrationFormat}));
  Calibration c;
  PALVOL_TRY(created, root.string("created"));
  PALVOL_TRY(method, root.choice("method", {"ground", "manual", "auto", "relevel"}));
  c.created = created;
  c.method = method;
  PALVOL_TRY(sources, root.array("sources", "an array of strings"));
  for (std::size_t i = 0; i < sources.size(); ++i) {
    PALVOL_TRY(s, sources.element(i).as_string());
    c.sources.push_back(s);
  }
  PALVOL_TRY(reference, root.string("reference_camera", "a camera name"));
  c.reference = reference;
  PALVOL_TRY(g, root.numbers("ground_plane", 4, "[a, b, c, d] (4 numbers)"));
  const Eigen::Vector4d gp(g[0], g[1], g[2], g[3]);
  if (std::abs(gp.head<3>().norm() - 1.0) > 1e-3 || gp[2] <= 0)
    return root.error_at("ground_plane", "expected a unit normal (a, b, c) pointing up (c > 0), got |n| = " +
                                             format_number(gp.head<3>().norm()) + ", c = " + format_number(gp[2]));
  c.ground.coeffs = gp;
  PALVOL_TRY(cams, root.array("cameras", "a non-empty array of cameras"));
  if (cams.size() == 0) return cams.expected("a non-empty array of cameras");
  std::set<std::string> names;
  for (std::size_t i = 0; i < cams.size(); ++i) {
    const JsonReader k = cams.element(i);
    PALVOL_CHECK(k.require_object("an object"));
    CameraCalibration cc;
    PALVOL_TRY(name, k.string("name", "a camera name"));
    if (name.empty() || !names.insert(name).second)
      return k.error_at("name", "expected a unique, non-empty camera name, got \"" + name + "\"");
    cc.name = name;
    PALVOL_TRY(m, k.numbers("camera_to_world", 16, "16 numbers (row-major 4x4 rigid transform, metres)"));
    Eigen::Matrix4d mat;
    for (int r = 0; r < 4; ++r)
      for (int col = 0; col < 4; ++col) mat(r, col) = m[static_cast<std::size_t>(4 * r + col)];
    if (!is_rigid(mat, 1e-6))
      return k.error_at("camera_to_world", "not a rigid transform (orthonormal rotation, det +1, last row 0 0 0 1, within 1e-6)");
    cc.camera_to_world.matrix() = mat;
    if (k.has("reference")) {
      PALVOL_TRY(ref, k.boolean("reference"));
      cc.reference = ref;
    }
    if (k.has("keypoints")) {
      PALVOL_TRY(kp, k.non_negative("keypoints"));
      cc.keypoints = static_cast<int>(kp);
    }
    if (k.has("residual_rms_mm")) {
      PALVOL_TRY(res, k.non_negative("residual_rms_mm"));
      cc.residual_rms_mm = res;
    }
    if (auto icp = k.optional("icp")) {
      PALVOL_CHECK(icp->require_object("an object"));
      cc.icp_run = true;
      if (icp->has("partner")) {
        PALVOL_TRY(partner, icp->string("partner", "a camera name"));
        cc.icp_partner = partner;
      }
      PALVOL_TRY(f, icp->non_negative("fitness_mm"));
      PALVOL_TRY(cm, icp->non_negative("change_mm"));
      PALVOL_TRY(cd, icp->non_negative("change_deg"));
      cc.icp_fitness_mm = f, cc.icp_change_mm = cm, cc.icp_change_deg = cd;
    }
    c.cameras.push_back(cc);
  }
  if (!names.count(c.reference)) return root.error_at("reference_camera", "\"" + c.reference + "\" is not one of the cameras");
  return c;
}

Result<Calibration> read_calibration(const std::filesystem::path& path) {
  PALVOL_TRY(text, read_text_file(path));
  return parse_calibration(text, path.string());
}

Result<> write_calibration(const std::filesystem::path& path, const Calibration& c) {
  return write_file_atomic(path, to_json(c));
}

Result<std::vector<Keypoint>> parse_keypoints(const std::string& text, const std::string& source) {
  std::vector<Keypoint> out;
  std::istringstream in(text);
  std::string line;
  int n = 0;
  std::set<std::pair<std::string, std::string>> seen;
  while (std::getline(in, line)) {
    ++n;
    if (auto h = line.find('#'); h != std::string::npos) line.resize(h);
    std::istringstream ls(line);
    std::vector<std::string> tok;
    for (std::string t; ls >> t;) tok.push_back(t);
    if (tok.empty()) continue;
    const std::string where = source + ":" + std::to_string(n) + ": ";
    if (tok.size() != 4) return fail(where + "expected \"ID CAMERA U V\", got " + std::to_string(tok.size()) + " fields");
    Keypoint k;
    k.id = tok[0];
    k.camera = tok[1];
    k.line = n;
    for (int i = 0; i < 2; ++i) {
      const std::string& s = tok[static_cast<std::size_t>(2 + i)];
      char* end = nullptr;
      const double val = std::strtod(s.c_str(), &end);
      if (end == s.c_str() || *end != '\0' || !std::isfinite(val))
        return fail(where + (i ? "V" : "U") + ": expected a pixel coordinate, got \"" + s + "\"");
      (i ? k.v : k.u) = val;
    }
    if (!seen.insert({k.id, k.camera}).second) return fail(where + "keypoint " + k.id + " is given twice for camera " + k.camera);
    out.push_back(k);
  }
  return out;
}

Result<std::vector<Keypoint>> read_keypoints(const std::filesystem::path& path) {
  PALVOL_TRY(text, read_text_file(path));
  return parse_keypoints(text, path.string());
}

std::string format_keypoints(std::span<const Keypoint> points) {
  std::string s = "# palvol keypoints (docs/calibration.md): ID CAMERA U V, pixels of the depth image\n";
  char b[160];
  for (const auto& k : points) {
    std::snprintf(b, sizeof b, "%s %s %.2f %.2f\n", k.id.c_str(), k.camera.c_str(), k.u, k.v);
    s += b;
  }
  return s;
}

Result<Target> read_target(const std::filesystem::path& path) {
  PALVOL_TRY(doc, ConfigNode::parse_file(path));
  PALVOL_CHECK(doc.reject_unknown({"name", "size_m"}));
  PALVOL_TRY(s, doc.numbers("size_m", 3, 0.05, 3.0));
  Target t;
  t.size = {std::max(s[0], s[1]), std::min(s[0], s[1]), s[2]};
  return t;
}

}  // namespace palvol::calib
