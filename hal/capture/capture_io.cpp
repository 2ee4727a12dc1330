// Reading and writing capture directories (docs/capture-format.md).
//
// This is a trust boundary: captures come from other machines, other tools and hand edits, so
// reading validates every field (palvol/platform/json_reader.hpp: the syntax pass, then each field
// by path) and turns any exception left into an Error that names the file. Writing applies the
// same rules before touching the disk, so we never produce a capture that our own reader would
// reject.
#include "palvol/hal/capture.hpp"
#include "palvol/hal/png.hpp"

#include "palvol/base/numeric.hpp"
#include "palvol/platform/files.hpp"
#include "palvol/platform/json_reader.hpp"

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
#include <string>
#include <string_view>
#include <system_error>
#include <utility>
#include <vector>

namespace palvol {

namespace {

namespace fs = std::filesystem;

// ordered_json so that the written manifest keeps "format" first and fields in a readable order;
// the reader (palvol/platform/json_reader.hpp) reads nlohmann::json.
using Json = nlohmann::ordered_json;

constexpr const char* kManifestName = "capture.json";
// Larger than any real sensor; mainly stops a corrupt manifest from asking for gigabytes.
constexpr int kMaxImageSide = 16384;
// A manifest is a few kilobytes; anything this large is not a manifest.
constexpr std::uintmax_t kMaxManifestBytes = 16u * 1024u * 1024u;
constexpr std::size_t kMaxNameLength = 64;
// Far more than any arch (the pipeline takes kMaxCameras); refused before a camera is read, so a
// manifest listing thousands cannot make us read thousands of images.
constexpr std::size_t kMaxCaptureCameras = 64;
constexpr double kUnitNormalTolerance = 1e-3;

// ---------------------------------------------------------------------------------------------
// Field validation. Every message is "<manifest>: <field path>: expected <what>, got <value>".

// Camera names become file names (<name>.depth.png), so they are restricted to a portable set.
bool usable_camera_name(const std::string& name) {
  if (name.empty() || name.size() > kMaxNameLength) return false;
  return std::all_of(name.begin(), name.end(), [](char ch) {
    return (ch >= 'a' && ch <= 'z') || (ch >= 'A' && ch <= 'Z') || (ch >= '0' && ch <= '9') || ch == '_' || ch == '-';
  });
}

// Image references must stay inside the capture directory: a plain file name, no separators.
bool usable_file_name(const std::string& name) {
  if (name.empty() || name.size() > 255 || name == "." || name == "..") return false;
  return std::none_of(name.begin(), name.end(),
                      [](char ch) { return ch == '/' || ch == '\\' || ch == '\0' || static_cast<unsigned char>(ch) < 0x20; });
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

Result<std::string> file_name_field(const JsonReader& n) {
  PALVOL_TRY(s, n.as_string("a file name in the capture directory"));
  if (!usable_file_name(s)) return n.expected("a plain file name in the capture directory");
  return s;
}

Result<> parse_camera(const JsonReader& cam, CameraCapture& out, CameraFiles& files) {
  PALVOL_CHECK(cam.require_object("a camera object"));
  CameraModel& m = out.model;

  PALVOL_TRY(name_node, cam.member("name", "a camera name"));
  PALVOL_TRY(name, name_node.as_string("a camera name"));
  if (!usable_camera_name(name))
    return name_node.expected("a camera name usable as a file name (1-64 characters of A-Z a-z 0-9 _ -)");
  m.name = name;

  PALVOL_TRY(tech, cam.choice("technology", {"structured_light", "tof"}));
  m.technology = tech == "tof" ? Technology::TimeOfFlight : Technology::StructuredLight;

  const std::string size_what = "an integer from 1 to " + std::to_string(kMaxImageSide);
  PALVOL_TRY(width, cam.integer("width", 1, kMaxImageSide, size_what));
  PALVOL_TRY(height, cam.integer("height", 1, kMaxImageSide, size_what));
  m.intrinsics.width = static_cast<int>(width);
  m.intrinsics.height = static_cast<int>(height);
  PALVOL_TRY(fx, cam.positive("fx"));
  PALVOL_TRY(fy, cam.positive("fy"));
  PALVOL_TRY(cx, cam.number("cx"));
  PALVOL_TRY(cy, cam.number("cy"));
  m.intrinsics.fx = fx, m.intrinsics.fy = fy, m.intrinsics.cx = cx, m.intrinsics.cy = cy;

  PALVOL_TRY(depth_node, cam.member("depth", "a file name in the capture directory"));
  PALVOL_TRY(depth, file_name_field(depth_node));
  files.depth = depth;
  if (auto n = cam.optional("color")) {
    PALVOL_TRY(s, file_name_field(*n));
    files.color = s;
  }
  if (auto n = cam.optional("intensity")) {
    PALVOL_TRY(s, file_name_field(*n));
    files.intensity = s;
  }
  m.has_color = files.color.has_value();
  m.has_intensity = files.intensity.has_value();

  constexpr const char* kPoseWhat = "16 numbers (row-major 4x4 rigid transform, metres)";
  PALVOL_TRY(pose_node, cam.member("camera_to_world", kPoseWhat));
  PALVOL_TRY(pose, pose_node.as_numbers(16, kPoseWhat));
  Eigen::Matrix4d mat;
  for (int r = 0; r < 4; ++r)
    for (int c = 0; c < 4; ++c) mat(r, c) = pose[static_cast<std::size_t>(r * 4 + c)];
  if (!is_rigid(mat)) return pose_node.expected("a rigid transform (orthonormal rotation with det +1, last row 0 0 0 1)");
  m.camera_to_world.matrix() = mat;

  if (cam.has("timestamp_ns")) {
    PALVOL_TRY(t,
               cam.integer("timestamp_ns", 0, std::numeric_limits<std::int64_t>::max(), "a non-negative integer (nanoseconds)"));
    out.timestamp_ns = t;
  }
  return {};
}

Result<GroundPlane> parse_ground_plane(const JsonReader& n) {
  PALVOL_TRY(v, n.as_numbers(4, "[a, b, c, d] (4 numbers)"));
  const Eigen::Vector4d coeffs(v[0], v[1], v[2], v[3]);
  const double norm = coeffs.head<3>().norm();
  if (std::abs(norm - 1.0) > kUnitNormalTolerance)
    return n.error("expected a unit normal (a, b, c), got length " + format_number(norm));
  if (!(coeffs[2] > 0.0)) return n.error("expected the normal to point up (c > 0), got c = " + format_number(coeffs[2]));
  GroundPlane g;
  g.coeffs = coeffs;
  return g;
}

Result<Truth> parse_truth(const JsonReader& n) {
  PALVOL_CHECK(n.require_object("a truth object"));
  Truth t;
  PALVOL_TRY(volume, n.non_negative("volume_m3"));
  PALVOL_TRY(length, n.non_negative("length_mm"));
  PALVOL_TRY(width, n.non_negative("width_mm"));
  PALVOL_TRY(height, n.non_negative("height_mm"));
  t.volume_m3 = volume, t.length_mm = length, t.width_mm = width, t.height_mm = height;
  if (t.length_mm < t.width_mm)
    return n.error_at("length_mm", "expected length_mm >= width_mm (length is the longer side), got " +
                                       format_number(t.length_mm) + " < " + format_number(t.width_mm));

  if (auto boxes = n.optional("boxes")) {
    PALVOL_CHECK(boxes->require_array("an array of boxes"));
    for (std::size_t i = 0; i < boxes->size(); ++i) {
      const JsonReader box = boxes->element(i);
      PALVOL_CHECK(box.require_object("a box object"));
      BoxTruth b;
      PALVOL_TRY(center, box.numbers("center", 3, "[x, y, z] (world, metres)"));
      b.center = Eigen::Vector3d(center[0], center[1], center[2]);
      PALVOL_TRY(size_node, box.member("size", "[l, w, h] (metres)"));
      PALVOL_TRY(size, size_node.as_numbers(3, "[l, w, h] (metres)"));
      for (std::size_t k = 0; k < 3; ++k)
        if (!(size[k] > 0.0)) return size_node.element(k).expected("a positive number");
      b.size = Eigen::Vector3d(size[0], size[1], size[2]);
      PALVOL_TRY(yaw, box.number("yaw_deg", "a finite number (degrees)"));
      b.yaw_deg = yaw;
      if (auto shape = box.optional("shape")) {
        PALVOL_TRY(name, shape->as_string("\"box\" or \"cylinder\""));
        if (name != "box" && name != "cylinder") return shape->expected("\"box\" or \"cylinder\"");
        b.cylinder = name == "cylinder";
      }
      if (auto axis = box.optional("axis")) {
        PALVOL_TRY(a, axis->as_numbers(3, "[x, y, z] (a unit vector)"));
        b.axis = Eigen::Vector3d(a[0], a[1], a[2]);
        if (std::abs(b.axis.norm() - 1.0) > kUnitNormalTolerance) return axis->expected("[x, y, z] (a unit vector)");
      }
      t.boxes.push_back(b);
    }
  }

  if (auto pl = n.optional("placement")) {
    PALVOL_CHECK(pl->require_object("a placement object"));
    PALVOL_CHECK(pl->reject_unknown({"offset_mm", "rotation_deg", "overhang_mm"}));
    PlacementTruth p;
    PALVOL_TRY(offset, pl->numbers("offset_mm", 2, "[x, y] (the pallet's frame, mm)"));
    p.offset_mm = Eigen::Vector2d(offset[0], offset[1]);
    PALVOL_TRY(rotation, pl->number("rotation_deg", -90.0, 90.0));
    p.rotation_deg = rotation;
    PALVOL_TRY(overhang, pl->numbers("overhang_mm", 4, 0.0, 10000.0));
    std::copy(overhang.begin(), overhang.end(), p.overhang_mm.begin());
    t.placement = p;
  }

  // What a correct pipeline must say (random scenes); every field optional.
  if (auto node = n.optional("expect_valid")) {
    PALVOL_TRY(v, node->as_boolean());
    t.expect_valid = v;
  }
  if (auto node = n.optional("expect_reasons")) {
    PALVOL_CHECK(node->require_array("an array of quality reason names"));
    for (std::size_t i = 0; i < node->size(); ++i) {
      PALVOL_TRY(r, node->element(i).as_string("a quality reason name"));
      t.expect_reasons.push_back(r);
    }
  }
  for (const auto& [key, dst] :
       {std::pair{"arch_class", &t.arch_class}, std::pair{"scene", &t.scene}, std::pair{"description", &t.description}}) {
    if (auto node = n.optional(key)) {
      PALVOL_TRY(v, node->as_string());
      *dst = v;
    }
  }
  return t;
}

// Validates a manifest. Used by the reader and, before anything is written, by the writer.
Result<Manifest> parse_manifest(const nlohmann::json& doc, const std::string& file) {
  const JsonReader root(doc, file);
  PALVOL_CHECK(root.require_object("a JSON object"));

  Manifest out;
  PALVOL_CHECK(root.choice("format", {kCaptureFormat}));
  PALVOL_TRY(time,
             root.integer("timestamp_ns", 0, std::numeric_limits<std::int64_t>::max(), "a non-negative integer (nanoseconds)"));
  out.capture.timestamp_ns = time;

  PALVOL_TRY(cams, root.array("cameras", "a non-empty array of cameras"));
  if (cams.size() == 0) return cams.expected("a non-empty array of cameras");
  if (cams.size() > kMaxCaptureCameras)
    return cams.error("expected at most " + std::to_string(kMaxCaptureCameras) + " cameras, got " + std::to_string(cams.size()));
  std::map<std::string, std::size_t> seen;  // name -> index, for the duplicate message
  for (std::size_t i = 0; i < cams.size(); ++i) {
    const JsonReader cam = cams.element(i);
    CameraCapture cc;
    CameraFiles files;
    PALVOL_CHECK(parse_camera(cam, cc, files));
    if (const auto [it, inserted] = seen.emplace(cc.model.name, i); !inserted)
      return cam.error_at("name",
                          "duplicate camera name \"" + cc.model.name + "\" (also " + cams.element(it->second).path() + ".name)");
    out.capture.cameras.push_back(std::move(cc));
    out.files.push_back(std::move(files));
  }

  if (auto n = root.optional("ground_plane")) {
    PALVOL_TRY(g, parse_ground_plane(*n));
    out.capture.ground_plane = g;
  }
  if (auto n = root.optional("truth")) {
    PALVOL_TRY(t, parse_truth(*n));
    out.capture.truth = std::move(t);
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
Result<png::Image> load_png(const fs::path& path, const std::string& field, const Intrinsics& in, const PngLayout& layout) {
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
    return fail(p + ": image is " + std::to_string(w) + "x" + std::to_string(h) + " but " + kManifestName + " " + camera +
                ".width/height say " + manifest_size);

  auto decoded = png::read(path);
  if (!decoded) return fail(p + ": cannot decode PNG (" + decoded.error().message + ")" + where);
  png::Image m = std::move(*decoded);
  if (m.empty()) return fail(p + ": cannot decode PNG (corrupt or truncated)" + where);
  if (m.depth != layout.depth || m.channels != layout.channels)
    return fail(p + ": expected " + std::string(layout.what) + ", got " + describe_layout(m.depth, m.channels) + where);
  if (m.width != in.width || m.height != in.height)  // defensive: the header said otherwise
    return fail(p + ": image is " + std::to_string(m.width) + "x" + std::to_string(m.height) + " but " + kManifestName + " " +
                camera + ".width/height say " + manifest_size);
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
  if (fs::exists(dir, ec) && !fs::is_directory(dir, ec))
    return fail(dir.string() +
                ": not a capture directory (a capture is a directory holding capture.json; docs/capture-format.md)");
  if (const auto size = fs::file_size(manifest_path, ec); !ec && size > kMaxManifestBytes)
    return fail(file + ": " + std::to_string(size) + " bytes is too large for a manifest");
  auto text = read_text_file(manifest_path);
  if (!text) return std::unexpected(text.error());

  auto root = parse_json(*text, file);
  if (!root) return std::unexpected(root.error());

  auto manifest = parse_manifest(*root, file);
  if (!manifest) return std::unexpected(manifest.error());

  Capture capture = std::move(manifest->capture);
  if (!images) return capture;
  for (std::size_t i = 0; i < capture.cameras.size(); ++i) {
    CameraCapture& cam = capture.cameras[i];
    const CameraFiles& files = manifest->files[i];
    const std::string cam_path = "cameras[" + std::to_string(i) + "]";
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
    if (t.placement) {
      const PlacementTruth& p = *t.placement;
      tj["placement"] =
          Json{{"offset_mm", Json::array({p.offset_mm.x(), p.offset_mm.y()})},
               {"rotation_deg", p.rotation_deg},
               {"overhang_mm", Json::array({p.overhang_mm[0], p.overhang_mm[1], p.overhang_mm[2], p.overhang_mm[3]})}};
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
  if (cc.depth.size() != pixels) return fail(who + "depth has " + std::to_string(cc.depth.size()) + " pixels, expected " + dims);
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
  png::Image m{in.width, in.height, 1, 16, {}, {}};
  m.data.resize(data.size() * sizeof(std::uint16_t));
  std::memcpy(m.data.data(), data.data(), m.data.size());
  return write_png(path, m);
}

Result<> write_rgb(const fs::path& path, const std::vector<Rgb8>& data, const Intrinsics& in) {
  png::Image m{in.width, in.height, 3, 8, {}, {}};
  m.data.reserve(data.size() * 3);
  for (const Rgb8& px : data) m.data.insert(m.data.end(), {px.r, px.g, px.b});
  return write_png(path, m);
}

Result<> write_capture_impl(const Capture& capture, const fs::path& dir) {
  const fs::path manifest_path = dir / kManifestName;
  const Json root = to_json(capture);
  // Same rules as the reader, checked before the first byte is written.
  if (auto valid = parse_manifest(nlohmann::json(root), manifest_path.string()); !valid)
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
    return fail("capture has " + std::to_string(cameras.size()) + " cameras; at most " + std::to_string(kMaxCameras) +
                " are supported");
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

std::string sequence_dir_name(std::uint32_t sequence) {
  char name[24];
  std::snprintf(name, sizeof name, "seq-%08u", sequence);
  return name;
}

}  // namespace palvol
