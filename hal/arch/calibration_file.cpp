#include "palvol/hal/calibration_file.hpp"

#include "palvol/platform/config_reader.hpp"
#include "palvol/platform/files.hpp"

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

struct Reader {
  const std::string& src;
  std::string where(const std::string& field) const { return src + ": " + field + ": "; }
  Result<const json*> field(const json& obj, const std::string& key, const std::string& path) const {
    auto it = obj.find(key);
    if (it == obj.end()) return fail(where(path + key) + "missing");
    return &*it;
  }
  Result<std::string> string(const json& obj, const std::string& key, const std::string& path) const {
    PALVOL_TRY(v, field(obj, key, path));
    if (!v->is_string()) return fail(where(path + key) + "expected a string, got " + v->dump());
    return v->get<std::string>();
  }
  Result<double> number(const json& obj, const std::string& key, const std::string& path, double fallback,
                        bool required) const {
    if (!obj.contains(key)) {
      if (required) return fail(where(path + key) + "missing");
      return fallback;
    }
    const json& v = obj[key];
    if (!v.is_number() || !std::isfinite(v.get<double>()) || v.get<double>() < 0)
      return fail(where(path + key) + "expected a number >= 0, got " + v.dump());
    return v.get<double>();
  }
  Result<std::vector<double>> numbers(const json& obj, const std::string& key, const std::string& path, std::size_t n) const {
    PALVOL_TRY(v, field(obj, key, path));
    if (!v->is_array() || v->size() != n)
      return fail(where(path + key) + "expected " + std::to_string(n) + " numbers, got " + v->dump());
    std::vector<double> out;
    for (std::size_t i = 0; i < n; ++i) {
      const json& e = (*v)[i];
      if (!e.is_number() || !std::isfinite(e.get<double>()))
        return fail(where(path + key + "[" + std::to_string(i) + "]") + "expected a finite number, got " + e.dump());
      out.push_back(e.get<double>());
    }
    return out;
  }
};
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
      k["icp"] = {{"partner", cc.icp_partner}, {"fitness_mm", cc.icp_fitness_mm}, {"change_mm", cc.icp_change_mm}, {"change_deg", cc.icp_change_deg}};
    j["cameras"].push_back(k);
  }
  return j.dump(2) + "\n";
}

Result<Calibration> parse_calibration(const std::string& text, const std::string& src) {
  json j;
  try {
    j = json::parse(text);
  } catch (const json::parse_error& e) {
    return fail(src + ": invalid JSON: " + e.what());
  }
  const Reader rd{src};
  if (!j.is_object()) return fail(src + ": (root): expected a JSON object");
  PALVOL_TRY(format, rd.string(j, "format", ""));
  if (format != kCalibrationFormat)
    return fail(rd.where("format") + "expected \"" + kCalibrationFormat + "\", got \"" + format + "\"");
  Calibration c;
  PALVOL_TRY(created, rd.string(j, "created", ""));
  PALVOL_TRY(method, rd.string(j, "method", ""));
  if (method != "ground" && method != "manual" && method != "auto")
    return fail(rd.where("method") + "expected ground, manual or auto, got \"" + method + "\"");
  c.created = created;
  c.method = method;
  PALVOL_TRY(sources, rd.field(j, "sources", ""));
  if (!sources->is_array()) return fail(rd.where("sources") + "expected an array of strings");
  for (std::size_t i = 0; i < sources->size(); ++i) {
    if (!(*sources)[i].is_string()) return fail(rd.where("sources[" + std::to_string(i) + "]") + "expected a string");
    c.sources.push_back((*sources)[i].get<std::string>());
  }
  PALVOL_TRY(reference, rd.string(j, "reference_camera", ""));
  c.reference = reference;
  PALVOL_TRY(g, rd.numbers(j, "ground_plane", "", 4));
  const Eigen::Vector4d gp(g[0], g[1], g[2], g[3]);
  if (std::abs(gp.head<3>().norm() - 1.0) > 1e-3 || gp[2] <= 0)
    return fail(rd.where("ground_plane") + "expected a unit normal (a, b, c) pointing up (c > 0), got |n| = " +
                std::to_string(gp.head<3>().norm()) + ", c = " + std::to_string(gp[2]));
  c.ground.coeffs = gp;
  PALVOL_TRY(cams, rd.field(j, "cameras", ""));
  if (!cams->is_array() || cams->empty()) return fail(rd.where("cameras") + "expected a non-empty array of cameras");
  std::set<std::string> names;
  for (std::size_t i = 0; i < cams->size(); ++i) {
    const std::string path = "cameras[" + std::to_string(i) + "].";
    const json& k = (*cams)[i];
    if (!k.is_object()) return fail(rd.where(path.substr(0, path.size() - 1)) + "expected an object");
    CameraCalibration cc;
    PALVOL_TRY(name, rd.string(k, "name", path));
    if (name.empty() || !names.insert(name).second)
      return fail(rd.where(path + "name") + "expected a unique, non-empty camera name, got \"" + name + "\"");
    cc.name = name;
    PALVOL_TRY(m, rd.numbers(k, "camera_to_world", path, 16));
    Eigen::Matrix4d mat;
    for (int r = 0; r < 4; ++r)
      for (int col = 0; col < 4; ++col) mat(r, col) = m[static_cast<std::size_t>(4 * r + col)];
    if (!is_rigid(mat, 1e-6))
      return fail(rd.where(path + "camera_to_world") +
                  "not a rigid transform (orthonormal rotation, det +1, last row 0 0 0 1, within 1e-6)");
    cc.camera_to_world.matrix() = mat;
    if (k.contains("reference")) {
      if (!k["reference"].is_boolean()) return fail(rd.where(path + "reference") + "expected true or false");
      cc.reference = k["reference"].get<bool>();
    }
    PALVOL_TRY(kp, rd.number(k, "keypoints", path, 0, false));
    cc.keypoints = static_cast<int>(kp);
    PALVOL_TRY(res, rd.number(k, "residual_rms_mm", path, 0, false));
    cc.residual_rms_mm = res;
    if (k.contains("icp")) {
      const json& icp = k["icp"];
      if (!icp.is_object()) return fail(rd.where(path + "icp") + "expected an object");
      cc.icp_run = true;
      if (icp.contains("partner")) {
        if (!icp["partner"].is_string()) return fail(rd.where(path + "icp.partner") + "expected a camera name");
        cc.icp_partner = icp["partner"].get<std::string>();
      }
      PALVOL_TRY(f, rd.number(icp, "fitness_mm", path + "icp.", 0, true));
      PALVOL_TRY(cm, rd.number(icp, "change_mm", path + "icp.", 0, true));
      PALVOL_TRY(cd, rd.number(icp, "change_deg", path + "icp.", 0, true));
      cc.icp_fitness_mm = f, cc.icp_change_mm = cm, cc.icp_change_deg = cd;
    }
    c.cameras.push_back(cc);
  }
  if (!names.count(c.reference))
    return fail(rd.where("reference_camera") + "\"" + c.reference + "\" is not one of the cameras");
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
    if (!seen.insert({k.id, k.camera}).second)
      return fail(where + "keypoint " + k.id + " is given twice for camera " + k.camera);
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
