// Reading and writing capture directories (docs/capture-format.md).
//
// This is a trust boundary: captures come from other machines, other tools and hand edits, so
// reading validates every field and turns every nlohmann exception into an Error that names
// the file and the field. Writing applies the same rules before touching the disk, so we never
// produce a capture that our own reader would reject.
#include "palvol/hal/capture.hpp"
#include "palvol/hal/png.hpp"

#include "palvol/platform/files.hpp"

#include <nlohmann/json.hpp>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <cstdio>
#include <cstring>
#include <exception>
#include <fstream>
#include <limits>
#include <map>
#include <new>
#include <set>
#include <string>
#include <string_view>
#include <system_error>
#include <utility>
#include <vector>

namespace palvol {

namespace {

namespace fs = std::filesystem;

// ordered_json so that the written manifest keeps "format" first and fields in a readable order.
using Json = nlohmann::ordered_json;

constexpr const char* kManifestName = "capture.json";
// Larger than any real sensor; mainly stops a corrupt manifest from asking for gigabytes.
constexpr int kMaxImageSide = 16384;
// A manifest is a few kilobytes; anything this large is not a manifest.
constexpr std::uintmax_t kMaxManifestBytes = 16u * 1024u * 1024u;
// The format nests four levels deep; a hostile file with deep nesting is rejected early.
constexpr std::size_t kMaxJsonDepth = 64;
constexpr std::size_t kMaxNameLength = 64;
constexpr double kUnitNormalTolerance = 1e-3;
// nlohmann's out_of_range id for a float literal that overflows to +-inf (e.g. 1e999).
constexpr int kJsonNumberOverflow = 406;

std::string format_double(double v) {
  if (std::isnan(v)) return "nan";
  if (std::isinf(v)) return v > 0 ? "inf" : "-inf";
  std::array<char, 64> buf{};
  std::snprintf(buf.data(), buf.size(), "%.10g", v);
  return buf.data();
}

// A value as it appears in the file, shortened so a huge array cannot flood the message.
std::string shown(const Json& v) {
  // dump() prints non-finite numbers as null, which would hide the actual problem.
  if (v.is_number_float() && !std::isfinite(v.get<double>())) return format_double(v.get<double>());
  std::string s = v.dump(-1, ' ', false, Json::error_handler_t::replace);
  constexpr std::size_t kMaxShown = 60;
  if (s.size() > kMaxShown) s = s.substr(0, kMaxShown - 3) + "...";
  return s;
}

std::string member_path(const std::string& parent, std::string_view key) {
  return parent.empty() ? std::string(key) : parent + "." + std::string(key);
}

std::string element_path(const std::string& parent, std::size_t i) {
  return parent + "[" + std::to_string(i) + "]";
}

// ---------------------------------------------------------------------------------------------
// Syntax pass. nlohmann's DOM parser throws for a number literal that overflows (1e999) without
// saying where, and silently keeps the last of duplicate keys. This SAX pass tracks the field path
// so both cases (and plain syntax errors) can be reported with the field, line and byte.

class JsonSyntaxCheck final : public Json::json_sax_t {
 public:
  explicit JsonSyntaxCheck(std::string_view text) : text_(text) {}

  [[nodiscard]] const std::string& problem() const { return problem_; }

  bool null() override { return on_value(); }
  bool boolean(bool /*val*/) override { return on_value(); }
  bool number_integer(number_integer_t /*val*/) override { return on_value(); }
  bool number_unsigned(number_unsigned_t /*val*/) override { return on_value(); }
  bool number_float(number_float_t /*val*/, const string_t& /*s*/) override { return on_value(); }
  bool string(string_t& /*val*/) override { return on_value(); }
  bool binary(binary_t& /*val*/) override { return on_value(); }

  bool start_object(std::size_t /*elements*/) override { return on_value() && push(false); }
  bool end_object() override {
    stack_.pop_back();
    return true;
  }
  bool start_array(std::size_t /*elements*/) override { return on_value() && push(true); }
  bool end_array() override {
    stack_.pop_back();
    return true;
  }

  bool key(string_t& val) override {
    Frame& f = stack_.back();
    f.key = val;
    if (!f.keys.insert(val).second) {
      problem_ = at(path(false), "duplicate key (each field may appear once per object)");
      return false;
    }
    return true;
  }

  bool parse_error(std::size_t position, const std::string& last_token,
                   const Json::exception& ex) override {
    // `position` counts the bytes consumed, so the last byte read is at position - 1.
    if (ex.id == kJsonNumberOverflow) {
      // The offending value has not been reported yet, so an enclosing array's index is one short.
      const std::size_t start = position >= last_token.size() ? position - last_token.size() : 0;
      problem_ = at(path(true), "expected a finite number, got " + last_token + " (" + location(start) + ")");
    } else {
      std::string what = ex.what();
      // Drop nlohmann's "[json.exception.parse_error.101] " tag; the rest (with line and column)
      // is the useful part.
      if (const auto tag_end = what.find("] "); !what.empty() && what[0] == '[' && tag_end != std::string::npos)
        what = what.substr(tag_end + 2);
      const std::string near = path(false);
      problem_ = "invalid JSON (byte offset " + std::to_string(position > 0 ? position - 1 : 0) +
                 (near.empty() ? "" : ", near " + near) + "): " + what;
    }
    return false;
  }

 private:
  struct Frame {
    bool is_array = false;
    std::size_t next_index = 0;  // arrays: index of the next element
    std::string key;             // objects: the last key read
    std::set<std::string> keys;
  };

  static std::string at(const std::string& path, const std::string& what) {
    return path.empty() ? what : path + ": " + what;
  }

  bool on_value() {
    if (!stack_.empty() && stack_.back().is_array) ++stack_.back().next_index;
    return true;
  }

  bool push(bool is_array) {
    if (stack_.size() >= kMaxJsonDepth) {
      std::string where = path(false);
      constexpr std::size_t kMaxPathShown = 60;  // the path is as deep as the nesting
      if (where.size() > kMaxPathShown) where = where.substr(0, kMaxPathShown) + "...";
      problem_ = at(where, "nested deeper than " + std::to_string(kMaxJsonDepth) + " levels");
      return false;
    }
    stack_.push_back(Frame{is_array, 0, {}, {}});
    return true;
  }

  // The path of the current value; `pending` means the innermost array's element was not counted.
  [[nodiscard]] std::string path(bool pending) const {
    std::string out;
    for (std::size_t i = 0; i < stack_.size(); ++i) {
      const Frame& f = stack_[i];
      if (f.is_array) {
        const bool innermost = i + 1 == stack_.size();
        const std::size_t count = f.next_index + ((pending && innermost) ? 1 : 0);
        if (count > 0) out = element_path(out, count - 1);
      } else if (!f.key.empty() || i + 1 < stack_.size()) {
        out = member_path(out, f.key);
      }
    }
    return out;
  }

  // "line L, column C, byte offset O" of a 0-based byte offset (columns count bytes, from 1).
  [[nodiscard]] std::string location(std::size_t offset) const {
    const std::size_t end = std::min(offset, text_.size());
    std::size_t line = 1;
    std::size_t line_start = 0;
    for (std::size_t i = 0; i < end; ++i) {
      if (text_[i] == '\n') {
        ++line;
        line_start = i + 1;
      }
    }
    return "line " + std::to_string(line) + ", column " + std::to_string(end - line_start + 1) + ", byte offset " +
           std::to_string(offset);
  }

  std::string_view text_;
  std::vector<Frame> stack_;
  std::string problem_;
};

// ---------------------------------------------------------------------------------------------
// Field validation. Every message is "<manifest>: <field path>: expected <what>, got <value>".

struct Node {
  const Json* value = nullptr;
  std::string path;
};

class Fields {
 public:
  explicit Fields(std::string file) : file_(std::move(file)) {}

  [[nodiscard]] const std::string& file() const { return file_; }

  [[nodiscard]] std::unexpected<Error> error(const std::string& path, const std::string& what) const {
    return fail(path.empty() ? file_ + ": " + what : file_ + ": " + path + ": " + what);
  }

  [[nodiscard]] std::unexpected<Error> expected(const Node& n, std::string_view what) const {
    return error(n.path, "expected " + std::string(what) + ", got " + shown(*n.value));
  }

  // `obj` must already be an object.
  [[nodiscard]] Result<Node> required(const Node& obj, const char* key, std::string_view what) const {
    const auto it = obj.value->find(key);
    if (it == obj.value->end())
      return error(member_path(obj.path, key), "missing (expected " + std::string(what) + ")");
    return Node{&*it, member_path(obj.path, key)};
  }

  [[nodiscard]] static std::optional<Node> optional(const Node& obj, const char* key) {
    const auto it = obj.value->find(key);
    if (it == obj.value->end()) return std::nullopt;
    return Node{&*it, member_path(obj.path, key)};
  }

  [[nodiscard]] Result<double> number(const Node& n, std::string_view what = "a finite number") const {
    if (!n.value->is_number()) return expected(n, what);
    const double d = n.value->get<double>();
    if (!std::isfinite(d)) return expected(n, what);
    return d;
  }

  [[nodiscard]] Result<double> positive(const Node& n) const {
    auto d = number(n, "a positive number");
    if (d && !(*d > 0.0)) return expected(n, "a positive number");
    return d;
  }

  [[nodiscard]] Result<double> non_negative(const Node& n) const {
    auto d = number(n, "a non-negative number");
    if (d && !(*d >= 0.0)) return expected(n, "a non-negative number");
    return d;
  }

  [[nodiscard]] Result<std::int64_t> integer(const Node& n, std::int64_t lo, std::int64_t hi,
                                             std::string_view what) const {
    const Json& v = *n.value;
    if (v.is_number_unsigned()) {
      const auto u = v.get<std::uint64_t>();
      if (hi < 0 || u > static_cast<std::uint64_t>(hi)) return expected(n, what);
      const auto i = static_cast<std::int64_t>(u);
      if (i < lo) return expected(n, what);
      return i;
    }
    if (v.is_number_integer()) {
      const auto i = v.get<std::int64_t>();
      if (i < lo || i > hi) return expected(n, what);
      return i;
    }
    return expected(n, what);  // floats too: 640.0 is not a pixel count
  }

  [[nodiscard]] Result<std::string> string(const Node& n, std::string_view what = "a string") const {
    if (!n.value->is_string()) return expected(n, what);
    return n.value->get<std::string>();
  }

  // An array of exactly `count` finite numbers; element errors name the element.
  [[nodiscard]] Result<std::vector<double>> numbers(const Node& n, std::size_t count,
                                                    std::string_view what) const {
    if (!n.value->is_array()) return expected(n, what);
    if (n.value->size() != count)
      return error(n.path, "expected " + std::string(what) + ", got an array of " +
                               std::to_string(n.value->size()));
    std::vector<double> out;
    out.reserve(count);
    for (std::size_t i = 0; i < count; ++i) {
      auto d = number(Node{&(*n.value)[i], element_path(n.path, i)});
      if (!d) return std::unexpected(d.error());
      out.push_back(*d);
    }
    return out;
  }

 private:
  std::string file_;
};

// Camera names become file names (<name>.depth.png), so they are restricted to a portable set.
bool usable_camera_name(const std::string& name) {
  if (name.empty() || name.size() > kMaxNameLength) return false;
  return std::all_of(name.begin(), name.end(), [](char ch) {
    return (ch >= 'a' && ch <= 'z') || (ch >= 'A' && ch <= 'Z') || (ch >= '0' && ch <= '9') || ch == '_' ||
           ch == '-';
  });
}

// Image references must stay inside the capture directory: a plain file name, no separators.
bool usable_file_name(const std::string& name) {
  if (name.empty() || name.size() > 255 || name == "." || name == "..") return false;
  return std::none_of(name.begin(), name.end(), [](char ch) {
    return ch == '/' || ch == '\\' || ch == '\0' || static_cast<unsigned char>(ch) < 0x20;
  });
}

struct CameraFiles {
  std::string depth;
  std::optional<std::string> color;
  std::optional<std::string> intensity;
};

struct Manifest {
  Capture capture;  // everything except pixels
  std::vector<CameraFiles> files;
};

Result<std::string> file_name_field(const Fields& f, const Node& n) {
  auto s = f.string(n, "a file name in the capture directory");
  if (!s) return s;
  if (!usable_file_name(*s)) return f.expected(n, "a plain file name in the capture directory");
  return s;
}

Result<> parse_camera(const Fields& f, const Node& cam, CameraCapture& out, CameraFiles& files) {
  if (!cam.value->is_object()) return f.expected(cam, "a camera object");
  CameraModel& m = out.model;

  auto name_node = f.required(cam, "name", "a camera name");
  if (!name_node) return std::unexpected(name_node.error());
  auto name = f.string(*name_node, "a camera name");
  if (!name) return std::unexpected(name.error());
  if (!usable_camera_name(*name))
    return f.expected(*name_node, "a camera name usable as a file name (1-64 characters of A-Z a-z 0-9 _ -)");
  m.name = *name;

  auto tech_node = f.required(cam, "technology", "\"structured_light\" or \"tof\"");
  if (!tech_node) return std::unexpected(tech_node.error());
  const Json& tech = *tech_node->value;
  if (tech == "structured_light") {
    m.technology = Technology::StructuredLight;
  } else if (tech == "tof") {
    m.technology = Technology::TimeOfFlight;
  } else {
    return f.expected(*tech_node, "\"structured_light\" or \"tof\"");
  }

  const std::string size_what = "an integer from 1 to " + std::to_string(kMaxImageSide);
  for (const auto& [key, dst] : {std::pair{"width", &m.intrinsics.width}, std::pair{"height", &m.intrinsics.height}}) {
    auto n = f.required(cam, key, size_what);
    if (!n) return std::unexpected(n.error());
    auto v = f.integer(*n, 1, kMaxImageSide, size_what);
    if (!v) return std::unexpected(v.error());
    *dst = static_cast<int>(*v);
  }

  for (const auto& [key, dst] : {std::pair{"fx", &m.intrinsics.fx}, std::pair{"fy", &m.intrinsics.fy}}) {
    auto n = f.required(cam, key, "a positive number");
    if (!n) return std::unexpected(n.error());
    auto v = f.positive(*n);
    if (!v) return std::unexpected(v.error());
    *dst = *v;
  }
  for (const auto& [key, dst] : {std::pair{"cx", &m.intrinsics.cx}, std::pair{"cy", &m.intrinsics.cy}}) {
    auto n = f.required(cam, key, "a finite number");
    if (!n) return std::unexpected(n.error());
    auto v = f.number(*n);
    if (!v) return std::unexpected(v.error());
    *dst = *v;
  }

  auto depth_node = f.required(cam, "depth", "a file name in the capture directory");
  if (!depth_node) return std::unexpected(depth_node.error());
  auto depth = file_name_field(f, *depth_node);
  if (!depth) return std::unexpected(depth.error());
  files.depth = *depth;

  if (auto n = Fields::optional(cam, "color")) {
    auto s = file_name_field(f, *n);
    if (!s) return std::unexpected(s.error());
    files.color = *s;
  }
  if (auto n = Fields::optional(cam, "intensity")) {
    auto s = file_name_field(f, *n);
    if (!s) return std::unexpected(s.error());
    files.intensity = *s;
  }
  m.has_color = files.color.has_value();
  m.has_intensity = files.intensity.has_value();

  constexpr const char* kPoseWhat = "16 numbers (row-major 4x4 rigid transform, metres)";
  auto pose_node = f.required(cam, "camera_to_world", kPoseWhat);
  if (!pose_node) return std::unexpected(pose_node.error());
  auto pose = f.numbers(*pose_node, 16, kPoseWhat);
  if (!pose) return std::unexpected(pose.error());
  Eigen::Matrix4d mat;
  for (int r = 0; r < 4; ++r)
    for (int c = 0; c < 4; ++c) mat(r, c) = (*pose)[static_cast<std::size_t>(r * 4 + c)];
  if (!is_rigid(mat))
    return f.error(pose_node->path,
                   "expected a rigid transform (orthonormal rotation with det +1, last row 0 0 0 1), got " +
                       shown(*pose_node->value));
  m.camera_to_world.matrix() = mat;

  if (auto n = Fields::optional(cam, "timestamp_ns")) {
    auto t = f.integer(*n, 0, std::numeric_limits<std::int64_t>::max(), "a non-negative integer (nanoseconds)");
    if (!t) return std::unexpected(t.error());
    out.timestamp_ns = *t;
  }
  return {};
}

Result<GroundPlane> parse_ground_plane(const Fields& f, const Node& n) {
  auto v = f.numbers(n, 4, "[a, b, c, d] (4 numbers)");
  if (!v) return std::unexpected(v.error());
  const Eigen::Vector4d coeffs((*v)[0], (*v)[1], (*v)[2], (*v)[3]);
  const double norm = coeffs.head<3>().norm();
  if (std::abs(norm - 1.0) > kUnitNormalTolerance)
    return f.error(n.path, "expected a unit normal (a, b, c), got length " + format_double(norm));
  if (!(coeffs[2] > 0.0))
    return f.error(n.path, "expected the normal to point up (c > 0), got c = " + format_double(coeffs[2]));
  GroundPlane g;
  g.coeffs = coeffs;
  return g;
}

Result<Truth> parse_truth(const Fields& f, const Node& n) {
  if (!n.value->is_object()) return f.expected(n, "a truth object");
  Truth t;
  for (const auto& [key, dst] : {std::pair{"volume_m3", &t.volume_m3}, std::pair{"length_mm", &t.length_mm},
                                 std::pair{"width_mm", &t.width_mm}, std::pair{"height_mm", &t.height_mm}}) {
    auto node = f.required(n, key, "a non-negative number");
    if (!node) return std::unexpected(node.error());
    auto v = f.non_negative(*node);
    if (!v) return std::unexpected(v.error());
    *dst = *v;
  }
  if (t.length_mm < t.width_mm)
    return f.error(member_path(n.path, "length_mm"),
                   "expected length_mm >= width_mm (length is the longer side), got " +
                       format_double(t.length_mm) + " < " + format_double(t.width_mm));

  if (auto boxes = Fields::optional(n, "boxes")) {
    if (!boxes->value->is_array()) return f.expected(*boxes, "an array of boxes");
    for (std::size_t i = 0; i < boxes->value->size(); ++i) {
      const Node box{&(*boxes->value)[i], element_path(boxes->path, i)};
      if (!box.value->is_object()) return f.expected(box, "a box object");
      BoxTruth b;
      auto center_node = f.required(box, "center", "[x, y, z] (world, metres)");
      if (!center_node) return std::unexpected(center_node.error());
      auto center = f.numbers(*center_node, 3, "[x, y, z] (world, metres)");
      if (!center) return std::unexpected(center.error());
      b.center = Eigen::Vector3d((*center)[0], (*center)[1], (*center)[2]);

      auto size_node = f.required(box, "size", "[l, w, h] (metres)");
      if (!size_node) return std::unexpected(size_node.error());
      auto size = f.numbers(*size_node, 3, "[l, w, h] (metres)");
      if (!size) return std::unexpected(size.error());
      for (std::size_t k = 0; k < 3; ++k) {
        if (!((*size)[k] > 0.0))
          return f.expected(Node{&(*size_node->value)[k], element_path(size_node->path, k)}, "a positive number");
      }
      b.size = Eigen::Vector3d((*size)[0], (*size)[1], (*size)[2]);

      auto yaw_node = f.required(box, "yaw_deg", "a finite number (degrees)");
      if (!yaw_node) return std::unexpected(yaw_node.error());
      auto yaw = f.number(*yaw_node, "a finite number (degrees)");
      if (!yaw) return std::unexpected(yaw.error());
      b.yaw_deg = *yaw;
      if (auto shape_node = Fields::optional(box, "shape")) {
        auto shape = f.string(*shape_node, "\"box\" or \"cylinder\"");
        if (!shape) return std::unexpected(shape.error());
        if (*shape != "box" && *shape != "cylinder") return f.expected(*shape_node, "\"box\" or \"cylinder\"");
        b.cylinder = *shape == "cylinder";
      }
      if (auto axis_node = Fields::optional(box, "axis")) {
        auto axis = f.numbers(*axis_node, 3, "[x, y, z] (a unit vector)");
        if (!axis) return std::unexpected(axis.error());
        b.axis = Eigen::Vector3d((*axis)[0], (*axis)[1], (*axis)[2]);
        if (std::abs(b.axis.norm() - 1.0) > kUnitNormalTolerance) return f.expected(*axis_node, "[x, y, z] (a unit vector)");
      }
      t.boxes.push_back(b);
    }
  }

  // What a correct pipeline must say (random scenes); every field optional.
  if (auto node = Fields::optional(n, "expect_valid")) {
    if (!node->value->is_boolean()) return f.expected(*node, "true or false");
    t.expect_valid = node->value->get<bool>();
  }
  if (auto node = Fields::optional(n, "expect_reasons")) {
    if (!node->value->is_array()) return f.expected(*node, "an array of quality reason names");
    for (std::size_t i = 0; i < node->value->size(); ++i) {
      auto r = f.string(Node{&(*node->value)[i], element_path(node->path, i)}, "a quality reason name");
      if (!r) return std::unexpected(r.error());
      t.expect_reasons.push_back(*r);
    }
  }
  for (const auto& [key, dst] : {std::pair{"arch_class", &t.arch_class}, std::pair{"scene", &t.scene},
                                 std::pair{"description", &t.description}}) {
    if (auto node = Fields::optional(n, key)) {
      auto v = f.string(*node);
      if (!v) return std::unexpected(v.error());
      *dst = *v;
    }
  }
  return t;
}

// Validates a manifest. Used by the reader and, before anything is written, by the writer.
Result<Manifest> parse_manifest(const Json& root_json, const std::string& file) {
  const Fields f(file);
  const Node root{&root_json, ""};
  if (!root_json.is_object()) return f.expected(root, "a JSON object");

  Manifest out;
  auto format_node = f.required(root, "format", std::string("\"") + kCaptureFormat + "\"");
  if (!format_node) return std::unexpected(format_node.error());
  if (*format_node->value != kCaptureFormat)
    return f.expected(*format_node, std::string("\"") + kCaptureFormat + "\"");

  constexpr const char* kTimeWhat = "a non-negative integer (nanoseconds)";
  auto time_node = f.required(root, "timestamp_ns", kTimeWhat);
  if (!time_node) return std::unexpected(time_node.error());
  auto time = f.integer(*time_node, 0, std::numeric_limits<std::int64_t>::max(), kTimeWhat);
  if (!time) return std::unexpected(time.error());
  out.capture.timestamp_ns = *time;

  auto cams = f.required(root, "cameras", "a non-empty array of cameras");
  if (!cams) return std::unexpected(cams.error());
  if (!cams->value->is_array() || cams->value->empty()) return f.expected(*cams, "a non-empty array of cameras");
  std::map<std::string, std::size_t> seen;  // name -> index, for the duplicate message
  for (std::size_t i = 0; i < cams->value->size(); ++i) {
    const Node cam{&(*cams->value)[i], element_path(cams->path, i)};
    CameraCapture cc;
    CameraFiles files;
    if (auto r = parse_camera(f, cam, cc, files); !r) return std::unexpected(r.error());
    if (const auto [it, inserted] = seen.emplace(cc.model.name, i); !inserted)
      return f.error(member_path(cam.path, "name"), "duplicate camera name \"" + cc.model.name + "\" (also " +
                                                        element_path(cams->path, it->second) + ".name)");
    out.capture.cameras.push_back(std::move(cc));
    out.files.push_back(std::move(files));
  }

  if (auto n = Fields::optional(root, "ground_plane")) {
    auto g = parse_ground_plane(f, *n);
    if (!g) return std::unexpected(g.error());
    out.capture.ground_plane = *g;
  }
  if (auto n = Fields::optional(root, "truth")) {
    auto t = parse_truth(f, *n);
    if (!t) return std::unexpected(t.error());
    out.capture.truth = std::move(*t);
  }
  return out;
}

// ---------------------------------------------------------------------------------------------
// PNG files.

// The sample layout a PNG decoded to, e.g. "16-bit single-channel" or "8-bit 3-channel".
std::string describe_layout(int depth, int channels) {
  return std::to_string(depth) + "-bit " +
         (channels == 1 ? std::string("single-channel") : std::to_string(channels) + "-channel");
}

// What a manifest image field must decode to.
struct PngLayout {
  int depth;
  int channels;
  std::string_view what;  // for messages: "a 16-bit single-channel PNG"
};
constexpr PngLayout kGray16{16, 1, "a 16-bit single-channel PNG"};
constexpr PngLayout kRgb8{8, 3, "an 8-bit 3-channel PNG"};

std::uint32_t big_endian_u32(const unsigned char* p) {
  return (static_cast<std::uint32_t>(p[0]) << 24) | (static_cast<std::uint32_t>(p[1]) << 16) |
         (static_cast<std::uint32_t>(p[2]) << 8) | static_cast<std::uint32_t>(p[3]);
}

// Loads one image named by the manifest field `field` (e.g. "cameras[0].depth"). The size is
// checked from the PNG header before decoding, so a bogus file cannot make us decode a huge image.
Result<png::Image> load_png(const fs::path& path, const std::string& field, const Intrinsics& in,
                            const PngLayout& layout) {
  const std::string where = " (" + field + " in " + std::string(kManifestName) + ")";
  const std::string p = path.string();
  std::error_code ec;
  if (!fs::exists(path, ec)) return fail(p + ": file not found" + where);
  if (!fs::is_regular_file(path, ec)) return fail(p + ": not a regular file" + where);

  std::array<unsigned char, 24> head{};
  {
    std::ifstream file(path, std::ios::binary);
    if (!file) return fail(p + ": cannot open" + where);
    file.read(reinterpret_cast<char*>(head.data()), static_cast<std::streamsize>(head.size()));
    if (file.gcount() != static_cast<std::streamsize>(head.size())) return fail(p + ": not a PNG file" + where);
  }
  static constexpr std::array<unsigned char, 8> kSignature{0x89, 'P', 'N', 'G', '\r', '\n', 0x1a, '\n'};
  if (!std::equal(kSignature.begin(), kSignature.end(), head.begin()) ||
      std::string_view(reinterpret_cast<const char*>(head.data() + 12), 4) != "IHDR")
    return fail(p + ": not a PNG file" + where);
  const std::uint32_t w = big_endian_u32(head.data() + 16);
  const std::uint32_t h = big_endian_u32(head.data() + 20);
  const std::string manifest_size = std::to_string(in.width) + "x" + std::to_string(in.height);
  const std::string camera = field.substr(0, field.rfind('.'));
  if (w != static_cast<std::uint32_t>(in.width) || h != static_cast<std::uint32_t>(in.height))
    return fail(p + ": image is " + std::to_string(w) + "x" + std::to_string(h) + " but " + kManifestName + " " +
                camera + ".width/height say " + manifest_size);

  auto decoded = png::read(path);
  if (!decoded) return fail(p + ": cannot decode PNG (" + decoded.error().message + ")" + where);
  png::Image m = std::move(*decoded);
  if (m.empty()) return fail(p + ": cannot decode PNG (corrupt or truncated)" + where);
  if (m.depth != layout.depth || m.channels != layout.channels)
    return fail(p + ": expected " + std::string(layout.what) + ", got " + describe_layout(m.depth, m.channels) +
                where);
  if (m.width != in.width || m.height != in.height)  // defensive: the header said otherwise
    return fail(p + ": image is " + std::to_string(m.width) + "x" + std::to_string(m.height) + " but " +
                kManifestName + " " + camera + ".width/height say " + manifest_size);
  return m;
}

// png::Image rows are packed and its 16-bit samples native-endian, so the bytes are the pixels.
std::vector<std::uint16_t> gray16_pixels(const png::Image& m) {
  std::vector<std::uint16_t> out(static_cast<std::size_t>(m.width) * static_cast<std::size_t>(m.height));
  std::memcpy(out.data(), m.data.data(), out.size() * sizeof(std::uint16_t));
  return out;
}

// Both are RGB order.
std::vector<Rgb8> rgb_pixels(const png::Image& m) {
  std::vector<Rgb8> out(static_cast<std::size_t>(m.width) * static_cast<std::size_t>(m.height));
  const std::uint8_t* src = m.data.data();
  for (Rgb8& px : out) {
    px = Rgb8{src[0], src[1], src[2]};
    src += 3;
  }
  return out;
}

Result<Capture> read_capture_impl(const fs::path& dir, bool images) {
  const fs::path manifest_path = dir / kManifestName;
  const std::string file = manifest_path.string();
  std::error_code ec;
  if (const auto size = fs::file_size(manifest_path, ec); !ec && size > kMaxManifestBytes)
    return fail(file + ": " + std::to_string(size) + " bytes is too large for a manifest");
  auto text = read_text_file(manifest_path);
  if (!text) return std::unexpected(text.error());

  JsonSyntaxCheck check(*text);
  if (!Json::sax_parse(*text, &check)) {
    const std::string& problem = check.problem();
    return fail(file + ": " + (problem.empty() ? std::string("invalid JSON") : problem));
  }
  Json root;
  try {
    root = Json::parse(*text);
  } catch (const Json::exception& e) {
    return fail(file + ": invalid JSON: " + e.what());  // the syntax pass should have caught this
  }

  auto manifest = parse_manifest(root, file);
  if (!manifest) return std::unexpected(manifest.error());

  Capture capture = std::move(manifest->capture);
  if (!images) return capture;
  for (std::size_t i = 0; i < capture.cameras.size(); ++i) {
    CameraCapture& cam = capture.cameras[i];
    const CameraFiles& files = manifest->files[i];
    const std::string cam_path = element_path("cameras", i);
    const Intrinsics& in = cam.model.intrinsics;

    auto depth = load_png(dir / files.depth, cam_path + ".depth", in, kGray16);
    if (!depth) return std::unexpected(depth.error());
    cam.depth = gray16_pixels(*depth);

    if (files.color) {
      auto color = load_png(dir / *files.color, cam_path + ".color", in, kRgb8);
      if (!color) return std::unexpected(color.error());
      cam.color = rgb_pixels(*color);
    }
    if (files.intensity) {
      auto intensity = load_png(dir / *files.intensity, cam_path + ".intensity", in, kGray16);
      if (!intensity) return std::unexpected(intensity.error());
      cam.intensity = gray16_pixels(*intensity);
    }
  }
  return capture;
}

// ---------------------------------------------------------------------------------------------
// Writing.

Json pose_json(const Pose& pose) {
  Json a = Json::array();
  const Eigen::Matrix4d& m = pose.matrix();
  for (int r = 0; r < 4; ++r)
    for (int c = 0; c < 4; ++c) a.push_back(m(r, c));
  return a;
}

Json to_json(const Capture& capture) {
  Json root = Json::object();
  root["format"] = kCaptureFormat;
  root["timestamp_ns"] = capture.timestamp_ns;
  Json cams = Json::array();
  for (const CameraCapture& cc : capture.cameras) {
    const CameraModel& m = cc.model;
    Json c = Json::object();
    c["name"] = m.name;
    c["technology"] = m.technology == Technology::TimeOfFlight ? "tof" : "structured_light";
    c["width"] = m.intrinsics.width;
    c["height"] = m.intrinsics.height;
    c["fx"] = m.intrinsics.fx;
    c["fy"] = m.intrinsics.fy;
    c["cx"] = m.intrinsics.cx;
    c["cy"] = m.intrinsics.cy;
    c["depth"] = m.name + ".depth.png";
    if (m.has_color) c["color"] = m.name + ".color.png";
    if (m.has_intensity) c["intensity"] = m.name + ".intensity.png";
    c["camera_to_world"] = pose_json(m.camera_to_world);
    if (cc.timestamp_ns) c["timestamp_ns"] = *cc.timestamp_ns;
    cams.push_back(std::move(c));
  }
  root["cameras"] = std::move(cams);
  if (capture.ground_plane) {
    const Eigen::Vector4d& g = capture.ground_plane->coeffs;
    root["ground_plane"] = Json::array({g[0], g[1], g[2], g[3]});
  }
  if (capture.truth) {
    const Truth& t = *capture.truth;
    Json tj = Json::object();
    tj["volume_m3"] = t.volume_m3;
    tj["length_mm"] = t.length_mm;
    tj["width_mm"] = t.width_mm;
    tj["height_mm"] = t.height_mm;
    if (!t.boxes.empty()) {
      Json boxes = Json::array();
      for (const BoxTruth& b : t.boxes) {
        Json bj = Json::object();
        bj["center"] = Json::array({b.center.x(), b.center.y(), b.center.z()});
        bj["size"] = Json::array({b.size.x(), b.size.y(), b.size.z()});
        bj["yaw_deg"] = b.yaw_deg;
        if (b.cylinder) {
          bj["shape"] = "cylinder";
          bj["axis"] = Json::array({b.axis.x(), b.axis.y(), b.axis.z()});
        }
        boxes.push_back(std::move(bj));
      }
      tj["boxes"] = std::move(boxes);
    }
    if (t.expect_valid) tj["expect_valid"] = *t.expect_valid;
    if (t.expect_valid || !t.expect_reasons.empty()) {
      Json reasons = Json::array();
      for (const auto& r : t.expect_reasons) reasons.push_back(r);
      tj["expect_reasons"] = std::move(reasons);
    }
    if (!t.arch_class.empty()) tj["arch_class"] = t.arch_class;
    if (!t.scene.empty()) tj["scene"] = t.scene;
    if (!t.description.empty()) tj["description"] = t.description;
    root["truth"] = std::move(tj);
  }
  return root;
}

// The pixel buffers must match the intrinsics and the has_* flags, or the images would not
// agree with the manifest.
Result<> check_buffers(const CameraCapture& cc, std::size_t index) {
  const CameraModel& m = cc.model;
  const std::string who = "write_capture: cameras[" + std::to_string(index) + "] (\"" + m.name + "\"): ";
  const auto pixels = static_cast<std::size_t>(m.intrinsics.width) * static_cast<std::size_t>(m.intrinsics.height);
  const std::string dims = std::to_string(m.intrinsics.width) + "x" + std::to_string(m.intrinsics.height);
  if (cc.depth.size() != pixels)
    return fail(who + "depth has " + std::to_string(cc.depth.size()) + " pixels, expected " + dims);
  if (m.has_color != !cc.color.empty())
    return fail(who + "has_color is " + (m.has_color ? "true" : "false") + " but the colour image is " +
                (cc.color.empty() ? "empty" : "present"));
  if (!cc.color.empty() && cc.color.size() != pixels)
    return fail(who + "color has " + std::to_string(cc.color.size()) + " pixels, expected " + dims);
  if (m.has_intensity != !cc.intensity.empty())
    return fail(who + "has_intensity is " + (m.has_intensity ? "true" : "false") + " but the intensity image is " +
                (cc.intensity.empty() ? "empty" : "present"));
  if (!cc.intensity.empty() && cc.intensity.size() != pixels)
    return fail(who + "intensity has " + std::to_string(cc.intensity.size()) + " pixels, expected " + dims);
  return {};
}

// Encodes in memory and writes through write_file_atomic, so a PNG is either complete and
// fsync'ed or absent; the manifest written after it can rely on it.
Result<> write_png(const fs::path& path, const png::Image& image) {
  std::vector<unsigned char> buf;
  if (auto r = png::encode(image, buf); !r) return fail(path.string() + ": " + r.error().message);
  return write_file_atomic(path, std::string_view(reinterpret_cast<const char*>(buf.data()), buf.size()));
}

// check_buffers() has matched the buffer sizes to the intrinsics.
Result<> write_gray16(const fs::path& path, const std::vector<std::uint16_t>& data, const Intrinsics& in) {
  png::Image m{in.width, in.height, 1, 16, {}};
  m.data.resize(data.size() * sizeof(std::uint16_t));
  std::memcpy(m.data.data(), data.data(), m.data.size());
  return write_png(path, m);
}

Result<> write_rgb(const fs::path& path, const std::vector<Rgb8>& data, const Intrinsics& in) {
  png::Image m{in.width, in.height, 3, 8, {}};
  m.data.reserve(data.size() * 3);
  for (const Rgb8& px : data) m.data.insert(m.data.end(), {px.r, px.g, px.b});
  return write_png(path, m);
}

Result<> write_capture_impl(const Capture& capture, const fs::path& dir) {
  const fs::path manifest_path = dir / kManifestName;
  const Json root = to_json(capture);
  // Same rules as the reader, checked before the first byte is written.
  if (auto valid = parse_manifest(root, manifest_path.string()); !valid)
    return fail("write_capture: " + valid.error().message);
  for (std::size_t i = 0; i < capture.cameras.size(); ++i)
    if (auto r = check_buffers(capture.cameras[i], i); !r) return r;

  std::error_code ec;
  fs::create_directories(dir, ec);
  if (ec) return fail(dir.string() + ": cannot create directory: " + ec.message());
  // When overwriting a capture, drop the old manifest first: until the new one appears, the
  // directory is an incomplete capture rather than an old manifest paired with new images.
  fs::remove(manifest_path, ec);
  if (ec) return fail(manifest_path.string() + ": cannot remove the old manifest: " + ec.message());

  for (const CameraCapture& cc : capture.cameras) {
    const CameraModel& m = cc.model;
    if (auto r = write_gray16(dir / (m.name + ".depth.png"), cc.depth, m.intrinsics); !r) return r;
    if (m.has_color)
      if (auto r = write_rgb(dir / (m.name + ".color.png"), cc.color, m.intrinsics); !r) return r;
    if (m.has_intensity)
      if (auto r = write_gray16(dir / (m.name + ".intensity.png"), cc.intensity, m.intrinsics); !r) return r;
  }
  // nlohmann prints doubles with the shortest representation that parses back to the same
  // double (at most max_digits10 significant digits), so poses round-trip exactly.
  return write_file_atomic(manifest_path, root.dump(2) + "\n");
}

}  // namespace

FrameView CameraCapture::view() const {
  const Intrinsics& in = model.intrinsics;
  const auto pixels = static_cast<std::size_t>(std::max(in.width, 0)) * static_cast<std::size_t>(std::max(in.height, 0));
  FrameView f;
  // A buffer that disagrees with the intrinsics stays an empty view rather than an overrun.
  if (pixels > 0 && depth.size() == pixels) f.depth = {depth.data(), in.width, in.height, in.width};
  if (pixels > 0 && color.size() == pixels) f.color = {color.data(), in.width, in.height, in.width};
  if (pixels > 0 && intensity.size() == pixels) f.intensity = {intensity.data(), in.width, in.height, in.width};
  f.timestamp_ns = timestamp_ns.value_or(0);
  return f;
}

Result<ArchGeometry> Capture::geometry() const {
  if (cameras.size() > static_cast<std::size_t>(kMaxCameras))
    return fail("capture has " + std::to_string(cameras.size()) + " cameras; at most " +
                std::to_string(kMaxCameras) + " are supported");
  ArchGeometry g;
  for (std::size_t i = 0; i < cameras.size(); ++i) g.cameras[i] = cameras[i].model;
  g.camera_count = static_cast<int>(cameras.size());
  g.ground = ground_plane.value_or(GroundPlane{});
  return g;
}

Result<Capture> read_capture(const std::filesystem::path& dir) {
  try {
    return read_capture_impl(dir, true);
  } catch (const std::bad_alloc&) {
    return fail(dir.string() + ": out of memory while reading the capture");
  } catch (const std::exception& e) {
    return fail(dir.string() + ": unexpected error while reading the capture: " + e.what());
  } catch (...) {
    return fail(dir.string() + ": unexpected error while reading the capture");
  }
}

Result<Capture> read_capture_manifest(const std::filesystem::path& dir) {
  try {
    return read_capture_impl(dir, false);
  } catch (const std::exception& e) {
    return fail(dir.string() + ": unexpected error while reading the manifest: " + e.what());
  } catch (...) {
    return fail(dir.string() + ": unexpected error while reading the manifest");
  }
}

Result<> write_capture(const Capture& capture, const std::filesystem::path& dir) {
  try {
    return write_capture_impl(capture, dir);
  } catch (const std::bad_alloc&) {
    return fail(dir.string() + ": out of memory while writing the capture");
  } catch (const std::exception& e) {
    return fail(dir.string() + ": unexpected error while writing the capture: " + e.what());
  } catch (...) {
    return fail(dir.string() + ": unexpected error while writing the capture");
  }
}

}  // namespace palvol
