// Capture format (docs/capture-format.md): round trip, what external readers see, and one test
// per malformed case. Expectations are written independently of the implementation: pixels are
// checked through OpenCV directly and the manifest through nlohmann::json directly.
#include "palvol/hal/capture.hpp"
#include "palvol/hal/png.hpp"

#include <gtest/gtest.h>

#include <nlohmann/json.hpp>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include "test_support.hpp"

#include <unistd.h>
#include <algorithm>
#include <atomic>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <string_view>
#include <vector>

namespace palvol {
namespace {

namespace fs = std::filesystem;
using nlohmann::json;
using palvol::testing::TempDir;

Pose make_pose(double angle, const Eigen::Vector3d& axis, const Eigen::Vector3d& t) {
  Pose p = Pose::Identity();
  p.linear() = Eigen::AngleAxisd(angle, axis.normalized()).toRotationMatrix();
  p.translation() = t;
  return p;
}

// Covers 0 (no data), 65535 and values whose high and low bytes differ (catches byte swaps).
std::vector<std::uint16_t> pattern16(int w, int h, int seed) {
  std::vector<std::uint16_t> v(static_cast<std::size_t>(w) * static_cast<std::size_t>(h));
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x)
      v[static_cast<std::size_t>(y * w + x)] = static_cast<std::uint16_t>((x * 1031 + y * 977 + seed * 7919) % 65536);
  v[0] = 0;
  v[1] = 65535;
  v[2] = 0x0102;
  return v;
}

// Distinct r, g, b so that a channel swap is detected.
std::vector<Rgb8> pattern_rgb(int w, int h) {
  std::vector<Rgb8> v(static_cast<std::size_t>(w) * static_cast<std::size_t>(h));
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x)
      v[static_cast<std::size_t>(y * w + x)] = Rgb8{static_cast<std::uint8_t>(x * 4), static_cast<std::uint8_t>(y * 5 + 1),
                                                    static_cast<std::uint8_t>((x + y) * 3 + 2)};
  return v;
}

// cameras[0] = "top": structured light with colour; cameras[1] = "side": ToF with intensity.
Capture make_capture() {
  Capture c;
  c.timestamp_ns = 1'700'000'000'123'456'789;

  CameraCapture top;
  top.model.name = "top";
  top.model.technology = Technology::StructuredLight;
  top.model.intrinsics = Intrinsics{64, 48, 57.123456789012345, 58.987654321098765, 31.7, 23.2};
  top.model.camera_to_world =
      make_pose(3.0, Eigen::Vector3d(0.1, -0.2, 1.0), Eigen::Vector3d(0.12345678901234567, -0.987654321, 2.5));
  top.model.has_color = true;
  top.depth = pattern16(64, 48, 1);
  top.color = pattern_rgb(64, 48);
  c.cameras.push_back(top);

  CameraCapture side;
  side.model.name = "side";
  side.model.technology = Technology::TimeOfFlight;
  side.model.intrinsics = Intrinsics{40, 30, 35.5, 35.25, 19.5, 14.5};
  side.model.camera_to_world = make_pose(1.9, Eigen::Vector3d(1.0, 0.3, -0.2), Eigen::Vector3d(1.0 / 3.0, 1.45, 1.1));
  side.model.has_intensity = true;
  side.depth = pattern16(40, 30, 2);
  side.intensity = pattern16(40, 30, 3);
  side.timestamp_ns = 1'700'000'000'123'000'000;
  c.cameras.push_back(side);

  GroundPlane g;
  const Eigen::Vector3d n = Eigen::Vector3d(0.01, -0.02, 1.0).normalized();
  g.coeffs = Eigen::Vector4d(n.x(), n.y(), n.z(), -0.0031);
  c.ground_plane = g;

  Truth t;
  t.volume_m3 = 0.512345;
  t.length_mm = 1200.5;
  t.width_mm = 800.25;
  t.height_mm = 950.0;
  t.boxes.push_back(BoxTruth{Eigen::Vector3d(0.1, 0.2, 0.45), Eigen::Vector3d(0.6, 0.4, 0.3), 12.5});
  t.boxes.push_back(BoxTruth{Eigen::Vector3d(-0.3, 0.0, 0.6), Eigen::Vector3d(0.5, 0.5, 0.6), -30.0});
  c.truth = t;
  return c;
}

json load_manifest(const fs::path& dir) {
  std::ifstream in(dir / "capture.json");
  return json::parse(in);
}

void save_text(const fs::path& path, const std::string& text) {
  std::ofstream out(path, std::ios::binary | std::ios::trunc);
  out << text;
}

void save_manifest(const fs::path& dir, const json& j) { save_text(dir / "capture.json", j.dump(2)); }

std::string read_error(const fs::path& dir) {
  const auto r = read_capture(dir);
  if (r.has_value()) return "<read_capture accepted the capture>";
  return r.error().message;
}

// Every part must appear in the message (file and field, mainly).
#define EXPECT_ERROR_HAS(message, ...)                                                               \
  do {                                                                                               \
    const std::string msg_ = (message);                                                              \
    const std::vector<std::string> parts_{__VA_ARGS__}; /* owns the strings: no dangling */          \
    for (const std::string& part_ : parts_)                                                          \
      EXPECT_NE(msg_.find(part_), std::string::npos) << "expected \"" << part_ << "\" in: " << msg_; \
  } while (false)

void expect_pose_near(const Pose& a, const Pose& b, double tol) {
  EXPECT_LE((a.matrix() - b.matrix()).cwiseAbs().maxCoeff(), tol);
}

// ------------------------------------------------------------------------------------------
// Round trip

TEST(CaptureRoundTrip, TwoCamerasValuesAndPixelsAreEqual) {
  TempDir tmp;
  const Capture in = make_capture();
  ASSERT_TRUE(write_capture(in, tmp.path()).has_value());
  const auto out = read_capture(tmp.path());
  ASSERT_TRUE(out.has_value()) << out.error().message;

  EXPECT_EQ(out->timestamp_ns, in.timestamp_ns);
  ASSERT_EQ(out->cameras.size(), 2u);
  for (std::size_t i = 0; i < 2; ++i) {
    const CameraCapture& a = in.cameras[i];
    const CameraCapture& b = out->cameras[i];
    EXPECT_EQ(b.model.name, a.model.name);
    EXPECT_EQ(b.model.technology, a.model.technology);
    EXPECT_EQ(b.model.intrinsics.width, a.model.intrinsics.width);
    EXPECT_EQ(b.model.intrinsics.height, a.model.intrinsics.height);
    EXPECT_EQ(b.model.intrinsics.fx, a.model.intrinsics.fx);
    EXPECT_EQ(b.model.intrinsics.fy, a.model.intrinsics.fy);
    EXPECT_EQ(b.model.intrinsics.cx, a.model.intrinsics.cx);
    EXPECT_EQ(b.model.intrinsics.cy, a.model.intrinsics.cy);
    expect_pose_near(b.model.camera_to_world, a.model.camera_to_world, 1e-12);
    EXPECT_EQ(b.model.has_color, a.model.has_color);
    EXPECT_EQ(b.model.has_intensity, a.model.has_intensity);
    EXPECT_EQ(b.depth, a.depth);
    EXPECT_EQ(b.intensity, a.intensity);
    ASSERT_EQ(b.color.size(), a.color.size());
    for (std::size_t k = 0; k < a.color.size(); ++k) {
      ASSERT_EQ(b.color[k].r, a.color[k].r) << k;
      ASSERT_EQ(b.color[k].g, a.color[k].g) << k;
      ASSERT_EQ(b.color[k].b, a.color[k].b) << k;
    }
    EXPECT_EQ(b.timestamp_ns, a.timestamp_ns);
  }
  EXPECT_TRUE(out->cameras[0].model.has_color);
  EXPECT_FALSE(out->cameras[0].model.has_intensity);
  EXPECT_FALSE(out->cameras[1].model.has_color);
  EXPECT_TRUE(out->cameras[1].model.has_intensity);
  EXPECT_FALSE(out->cameras[0].timestamp_ns.has_value());

  ASSERT_TRUE(out->ground_plane.has_value());
  EXPECT_LE((out->ground_plane->coeffs - in.ground_plane->coeffs).cwiseAbs().maxCoeff(), 1e-15);
  ASSERT_TRUE(out->truth.has_value());
  EXPECT_EQ(out->truth->volume_m3, in.truth->volume_m3);
  EXPECT_EQ(out->truth->length_mm, in.truth->length_mm);
  EXPECT_EQ(out->truth->width_mm, in.truth->width_mm);
  EXPECT_EQ(out->truth->height_mm, in.truth->height_mm);
  ASSERT_EQ(out->truth->boxes.size(), 2u);
  for (std::size_t i = 0; i < 2; ++i) {
    EXPECT_EQ(out->truth->boxes[i].center, in.truth->boxes[i].center);
    EXPECT_EQ(out->truth->boxes[i].size, in.truth->boxes[i].size);
    EXPECT_EQ(out->truth->boxes[i].yaw_deg, in.truth->boxes[i].yaw_deg);
  }
}

TEST(CaptureRoundTrip, PoseIsBitExact) {
  TempDir tmp;
  const Capture in = make_capture();
  ASSERT_TRUE(write_capture(in, tmp.path()).has_value());
  const auto out = read_capture(tmp.path());
  ASSERT_TRUE(out.has_value()) << out.error().message;
  // Full-precision printing: not just close, identical.
  EXPECT_TRUE(out->cameras[0].model.camera_to_world.matrix() == in.cameras[0].model.camera_to_world.matrix());
  EXPECT_TRUE(out->cameras[1].model.camera_to_world.matrix() == in.cameras[1].model.camera_to_world.matrix());
}

TEST(CaptureRoundTrip, OptionalPartsAbsent) {
  TempDir tmp;
  Capture in = make_capture();
  in.ground_plane.reset();
  in.truth.reset();
  in.cameras[0].model.has_color = false;
  in.cameras[0].color.clear();
  ASSERT_TRUE(write_capture(in, tmp.path()).has_value());

  const json j = load_manifest(tmp.path());
  EXPECT_FALSE(j.contains("ground_plane"));
  EXPECT_FALSE(j.contains("truth"));
  EXPECT_FALSE(j["cameras"][0].contains("color"));
  EXPECT_FALSE(j["cameras"][0].contains("timestamp_ns"));
  EXPECT_FALSE(fs::exists(tmp.path() / "top.color.png"));

  const auto out = read_capture(tmp.path());
  ASSERT_TRUE(out.has_value()) << out.error().message;
  EXPECT_FALSE(out->ground_plane.has_value());
  EXPECT_FALSE(out->truth.has_value());
  EXPECT_FALSE(out->cameras[0].model.has_color);
  EXPECT_TRUE(out->cameras[0].color.empty());
}

TEST(CaptureRoundTrip, TruthWithoutBoxes) {
  TempDir tmp;
  Capture in = make_capture();
  in.truth->boxes.clear();
  ASSERT_TRUE(write_capture(in, tmp.path()).has_value());
  EXPECT_FALSE(load_manifest(tmp.path())["truth"].contains("boxes"));
  const auto out = read_capture(tmp.path());
  ASSERT_TRUE(out.has_value()) << out.error().message;
  ASSERT_TRUE(out->truth.has_value());
  EXPECT_TRUE(out->truth->boxes.empty());
}

TEST(CaptureRoundTrip, UnknownFieldsAreAllowed) {
  TempDir tmp;
  ASSERT_TRUE(write_capture(make_capture(), tmp.path()).has_value());
  json j = load_manifest(tmp.path());
  j["vendor_notes"] = {{"operator", "anna"}, {"firmware", 3}};
  j["cameras"][0]["serial"] = "SN-1234";
  j["truth"]["boxes"][0]["label"] = "crate";
  save_manifest(tmp.path(), j);
  const auto out = read_capture(tmp.path());
  ASSERT_TRUE(out.has_value()) << out.error().message;
  EXPECT_EQ(out->cameras[0].model.name, "top");
}

TEST(CaptureRoundTrip, ReaderAcceptsHandWrittenManifest) {
  // As another tool would write it: integers where numbers are expected, other file names.
  TempDir tmp;
  cv::Mat depth(2, 3, CV_16UC1, cv::Scalar(1500));
  ASSERT_TRUE(cv::imwrite((tmp.path() / "d.png").string(), depth));
  save_text(tmp.path() / "capture.json", R"({
    "format": "palvol-capture/1", "timestamp_ns": 5,
    "cameras": [{"name": "cam-A_1", "technology": "tof", "width": 3, "height": 2,
                 "fx": 2, "fy": 2, "cx": 1, "cy": 1, "depth": "d.png",
                 "camera_to_world": [1,0,0,0, 0,1,0,0, 0,0,1,2, 0,0,0,1]}],
    "ground_plane": [0, 0, 1, 0]
  })");
  const auto out = read_capture(tmp.path());
  ASSERT_TRUE(out.has_value()) << out.error().message;
  ASSERT_EQ(out->cameras.size(), 1u);
  EXPECT_EQ(out->cameras[0].model.technology, Technology::TimeOfFlight);
  EXPECT_EQ(out->cameras[0].model.camera_to_world.translation().z(), 2.0);
  EXPECT_EQ(out->cameras[0].depth, std::vector<std::uint16_t>(6, 1500));
}

// ------------------------------------------------------------------------------------------
// What other tools see

TEST(CaptureExternalReader, DepthAndIntensityPngsAre16BitGreyForOpenCV) {
  TempDir tmp;
  const Capture in = make_capture();
  ASSERT_TRUE(write_capture(in, tmp.path()).has_value());

  const cv::Mat depth = cv::imread((tmp.path() / "top.depth.png").string(), cv::IMREAD_UNCHANGED);
  ASSERT_EQ(depth.type(), CV_16UC1);
  ASSERT_EQ(depth.cols, 64);
  ASSERT_EQ(depth.rows, 48);
  for (int y = 0; y < 48; ++y)
    for (int x = 0; x < 64; ++x)
      ASSERT_EQ(depth.at<std::uint16_t>(y, x), in.cameras[0].depth[static_cast<std::size_t>(y * 64 + x)]) << x << "," << y;

  const cv::Mat intensity = cv::imread((tmp.path() / "side.intensity.png").string(), cv::IMREAD_UNCHANGED);
  ASSERT_EQ(intensity.type(), CV_16UC1);
  ASSERT_EQ(intensity.cols, 40);
  ASSERT_EQ(intensity.rows, 30);
  for (int y = 0; y < 30; ++y)
    for (int x = 0; x < 40; ++x)
      ASSERT_EQ(intensity.at<std::uint16_t>(y, x), in.cameras[1].intensity[static_cast<std::size_t>(y * 40 + x)]);
}

TEST(CaptureExternalReader, ColorPngIsRgbOnDisk) {
  TempDir tmp;
  const Capture in = make_capture();
  ASSERT_TRUE(write_capture(in, tmp.path()).has_value());
  // OpenCV hands PNG colour back as BGR; the file itself is RGB.
  const cv::Mat bgr = cv::imread((tmp.path() / "top.color.png").string(), cv::IMREAD_UNCHANGED);
  ASSERT_EQ(bgr.type(), CV_8UC3);
  for (int y = 0; y < 48; ++y)
    for (int x = 0; x < 64; ++x) {
      const Rgb8 e = in.cameras[0].color[static_cast<std::size_t>(y * 64 + x)];
      const cv::Vec3b p = bgr.at<cv::Vec3b>(y, x);
      ASSERT_EQ(p[0], e.b);
      ASSERT_EQ(p[1], e.g);
      ASSERT_EQ(p[2], e.r);
    }
  // PNG colour type 2 (truecolour, 8 bits) in the IHDR chunk.
  std::ifstream f(tmp.path() / "top.color.png", std::ios::binary);
  std::string head(26, '\0');
  f.read(head.data(), 26);
  EXPECT_EQ(static_cast<int>(static_cast<unsigned char>(head[24])), 8);
  EXPECT_EQ(static_cast<int>(static_cast<unsigned char>(head[25])), 2);
}

TEST(CaptureExternalReader, ManifestIsPlainJsonWithDocumentedFields) {
  TempDir tmp;
  const Capture in = make_capture();
  ASSERT_TRUE(write_capture(in, tmp.path()).has_value());
  const json j = load_manifest(tmp.path());
  EXPECT_EQ(j["format"], "palvol-capture/1");
  EXPECT_EQ(j["timestamp_ns"].get<std::int64_t>(), in.timestamp_ns);
  ASSERT_EQ(j["cameras"].size(), 2u);
  const json& top = j["cameras"][0];
  EXPECT_EQ(top["name"], "top");
  EXPECT_EQ(top["technology"], "structured_light");
  EXPECT_EQ(top["width"], 64);
  EXPECT_EQ(top["height"], 48);
  EXPECT_EQ(top["depth"], "top.depth.png");
  EXPECT_EQ(top["color"], "top.color.png");
  EXPECT_FALSE(top.contains("intensity"));
  // Row-major: the translation is the last column, elements 3, 7 and 11.
  ASSERT_EQ(top["camera_to_world"].size(), 16u);
  const Eigen::Matrix4d m = in.cameras[0].model.camera_to_world.matrix();
  EXPECT_EQ(top["camera_to_world"][3].get<double>(), m(0, 3));
  EXPECT_EQ(top["camera_to_world"][7].get<double>(), m(1, 3));
  EXPECT_EQ(top["camera_to_world"][11].get<double>(), m(2, 3));
  EXPECT_EQ(top["camera_to_world"][1].get<double>(), m(0, 1));
  EXPECT_EQ(top["camera_to_world"][15].get<double>(), 1.0);
  const json& side = j["cameras"][1];
  EXPECT_EQ(side["technology"], "tof");
  EXPECT_EQ(side["intensity"], "side.intensity.png");
  EXPECT_EQ(side["timestamp_ns"].get<std::int64_t>(), *in.cameras[1].timestamp_ns);
  ASSERT_EQ(j["ground_plane"].size(), 4u);
  EXPECT_EQ(j["ground_plane"][3].get<double>(), -0.0031);
  EXPECT_EQ(j["truth"]["length_mm"].get<double>(), 1200.5);
  EXPECT_EQ(j["truth"]["boxes"][1]["yaw_deg"].get<double>(), -30.0);

  // Nothing else (temporary files) is left behind.
  int files = 0;
  for (const auto& e : fs::directory_iterator(tmp.path())) {
    EXPECT_NE(e.path().filename().string().front(), '.') << e.path();
    ++files;
  }
  EXPECT_EQ(files, 5);  // capture.json + top.depth, top.color, side.depth, side.intensity
}

// ------------------------------------------------------------------------------------------
// Writer

TEST(CaptureWriter, CreatesMissingDirectories) {
  TempDir tmp;
  const fs::path dir = tmp.path() / "a" / "b";
  ASSERT_TRUE(write_capture(make_capture(), dir).has_value());
  EXPECT_TRUE(read_capture(dir).has_value());
}

TEST(CaptureWriter, OverwritesAnExistingCapture) {
  TempDir tmp;
  ASSERT_TRUE(write_capture(make_capture(), tmp.path()).has_value());
  Capture second = make_capture();
  second.timestamp_ns = 42;
  second.cameras[0].depth.assign(second.cameras[0].depth.size(), 777);
  ASSERT_TRUE(write_capture(second, tmp.path()).has_value());
  const auto out = read_capture(tmp.path());
  ASSERT_TRUE(out.has_value()) << out.error().message;
  EXPECT_EQ(out->timestamp_ns, 42);
  EXPECT_EQ(out->cameras[0].depth, second.cameras[0].depth);
}

TEST(CaptureWriter, RejectsDepthBufferOfWrongSize) {
  TempDir tmp;
  Capture c = make_capture();
  c.cameras[1].depth.pop_back();
  const auto r = write_capture(c, tmp.path() / "out");
  ASSERT_FALSE(r.has_value());
  EXPECT_ERROR_HAS(r.error().message, "cameras[1]", "side", "depth", "40x30");
  EXPECT_FALSE(fs::exists(tmp.path() / "out"));  // validated before anything is written
}

TEST(CaptureWriter, RejectsColorFlagWithoutImage) {
  TempDir tmp;
  Capture c = make_capture();
  c.cameras[1].model.has_color = true;
  const auto r = write_capture(c, tmp.path() / "out");
  ASSERT_FALSE(r.has_value());
  EXPECT_ERROR_HAS(r.error().message, "cameras[1]", "has_color");
}

TEST(CaptureWriter, RejectsNonFinitePose) {
  TempDir tmp;
  Capture c = make_capture();
  c.cameras[0].model.camera_to_world.matrix()(1, 3) = std::nan("");
  const auto r = write_capture(c, tmp.path() / "out");
  ASSERT_FALSE(r.has_value());
  EXPECT_ERROR_HAS(r.error().message, "capture.json", "cameras[0].camera_to_world[7]", "nan");
  EXPECT_FALSE(fs::exists(tmp.path() / "out"));
}

TEST(CaptureWriter, RejectsCameraNameThatIsNotAFileName) {
  TempDir tmp;
  Capture c = make_capture();
  c.cameras[0].model.name = "../escape";
  const auto r = write_capture(c, tmp.path() / "out");
  ASSERT_FALSE(r.has_value());
  EXPECT_ERROR_HAS(r.error().message, "cameras[0].name");
  EXPECT_FALSE(fs::exists(tmp.path() / "escape.depth.png"));
}

TEST(CaptureWriter, RejectsInvalidTruthAndGroundPlane) {
  TempDir tmp;
  Capture c = make_capture();
  c.truth->width_mm = 2000.0;  // longer than length
  auto r = write_capture(c, tmp.path() / "out");
  ASSERT_FALSE(r.has_value());
  EXPECT_ERROR_HAS(r.error().message, "truth.length_mm");

  c = make_capture();
  c.ground_plane->coeffs = Eigen::Vector4d(0.0, 0.0, -1.0, 0.0);
  r = write_capture(c, tmp.path() / "out");
  ASSERT_FALSE(r.has_value());
  EXPECT_ERROR_HAS(r.error().message, "ground_plane");
}

// ------------------------------------------------------------------------------------------
// Geometry and frame views

TEST(CaptureGeometry, FillsCamerasAndGround) {
  const Capture c = make_capture();
  const auto g = c.geometry();
  ASSERT_TRUE(g.has_value()) << g.error().message;
  EXPECT_EQ(g->camera_count, 2);
  EXPECT_EQ(g->view().size(), 2u);
  EXPECT_EQ(g->cameras[0].name, "top");
  EXPECT_EQ(g->cameras[1].name, "side");
  EXPECT_EQ(g->cameras[1].technology, Technology::TimeOfFlight);
  EXPECT_EQ(g->cameras[1].intrinsics.fx, 35.5);
  EXPECT_TRUE(g->cameras[1].has_intensity);
  EXPECT_EQ(g->ground.coeffs, c.ground_plane->coeffs);
}

TEST(CaptureGeometry, NoGroundPlaneMeansFloorAtZ0) {
  Capture c = make_capture();
  c.ground_plane.reset();
  const auto g = c.geometry();
  ASSERT_TRUE(g.has_value());
  EXPECT_EQ(g->ground.coeffs, Eigen::Vector4d(0.0, 0.0, 1.0, 0.0));
}

TEST(CaptureGeometry, FailsAboveMaxCameras) {
  Capture c;
  c.cameras.resize(static_cast<std::size_t>(kMaxCameras));
  EXPECT_TRUE(c.geometry().has_value());
  c.cameras.resize(static_cast<std::size_t>(kMaxCameras) + 1);
  const auto g = c.geometry();
  ASSERT_FALSE(g.has_value());
  EXPECT_ERROR_HAS(g.error().message, std::to_string(kMaxCameras + 1), std::to_string(kMaxCameras));
}

TEST(CaptureFrameView, PointsAtTheBuffers) {
  const Capture c = make_capture();
  const FrameView top = c.cameras[0].view();
  EXPECT_EQ(top.depth.data, c.cameras[0].depth.data());
  EXPECT_EQ(top.depth.width, 64);
  EXPECT_EQ(top.depth.height, 48);
  EXPECT_EQ(top.depth.stride, 64);
  EXPECT_EQ(top.depth.at(5, 7), c.cameras[0].depth[7 * 64 + 5]);
  EXPECT_EQ(top.color.data, c.cameras[0].color.data());
  EXPECT_TRUE(top.intensity.empty());
  const FrameView side = c.cameras[1].view();
  EXPECT_TRUE(side.color.empty());
  EXPECT_EQ(side.intensity.data, c.cameras[1].intensity.data());
  EXPECT_EQ(side.timestamp_ns, *c.cameras[1].timestamp_ns);
}

// ------------------------------------------------------------------------------------------
// Malformed captures: each starts from a valid one and breaks one thing.

class MalformedCapture : public ::testing::Test {
 protected:
  void SetUp() override {
    ASSERT_TRUE(write_capture(make_capture(), dir()).has_value());
    manifest_ = load_manifest(dir());
  }
  [[nodiscard]] const fs::path& dir() const { return tmp_.path(); }
  // Edits the manifest and writes it back.
  template <typename F>
  void edit(F&& f) {
    f(manifest_);
    save_manifest(dir(), manifest_);
  }
  [[nodiscard]] std::string error() const { return read_error(dir()); }
  [[nodiscard]] std::string png(const char* name) const { return (dir() / name).string(); }

  TempDir tmp_;
  json manifest_;
};

TEST_F(MalformedCapture, MissingManifest) {
  fs::remove(dir() / "capture.json");
  EXPECT_ERROR_HAS(error(), "capture.json", "cannot open");
}

TEST_F(MalformedCapture, MissingDirectory) { EXPECT_ERROR_HAS(read_error(dir() / "nope"), "nope/capture.json"); }

TEST_F(MalformedCapture, InvalidJsonGivesLineAndByte) {
  save_text(dir() / "capture.json", "{\n  \"format\": \"palvol-capture/1\",\n  \"timestamp_ns\": 1\n  \"cameras\": []\n}\n");
  const std::string e = error();
  EXPECT_ERROR_HAS(e, "capture.json: invalid JSON (byte offset ", "near timestamp_ns", "line 4");
}

TEST_F(MalformedCapture, TruncatedJson) {
  const std::string text = manifest_.dump(2);
  save_text(dir() / "capture.json", text.substr(0, text.size() / 2));
  EXPECT_ERROR_HAS(error(), "capture.json", "invalid JSON", "line ");
}

TEST_F(MalformedCapture, EmptyManifest) {
  save_text(dir() / "capture.json", "");
  EXPECT_ERROR_HAS(error(), "capture.json", "invalid JSON");
}

TEST_F(MalformedCapture, BinaryGarbageManifest) {
  std::string garbage;
  for (int i = 0; i < 512; ++i) garbage.push_back(static_cast<char>((i * 37 + 11) % 256));
  save_text(dir() / "capture.json", garbage);
  EXPECT_ERROR_HAS(error(), "capture.json", "invalid JSON");
}

TEST_F(MalformedCapture, TrailingGarbageAfterJson) {
  save_text(dir() / "capture.json", manifest_.dump() + " {}");
  EXPECT_ERROR_HAS(error(), "capture.json", "invalid JSON");
}

TEST_F(MalformedCapture, RootIsNotAnObject) {
  save_text(dir() / "capture.json", "[1, 2, 3]");
  EXPECT_ERROR_HAS(error(), "capture.json", "expected a JSON object");
}

TEST_F(MalformedCapture, DuplicateJsonKey) {
  std::string text = manifest_.dump(2);
  const auto at = text.find("\"fx\"");
  ASSERT_NE(at, std::string::npos);
  text.insert(at, "\"fx\": 1.0, ");
  save_text(dir() / "capture.json", text);
  EXPECT_ERROR_HAS(error(), "capture.json", "cameras[0].fx", "duplicate key");
}

TEST_F(MalformedCapture, DeeplyNestedJson) {
  edit([](json& j) { j["extra"] = "NEST"; });
  std::string text = manifest_.dump();
  const auto at = text.find("\"NEST\"");
  text.replace(at, 6, std::string(100, '[') + std::string(100, ']'));
  save_text(dir() / "capture.json", text);
  EXPECT_ERROR_HAS(error(), "capture.json", "extra", "nested deeper");
}

TEST_F(MalformedCapture, TopLevelOverflowAndNesting) {
  save_text(dir() / "capture.json", "1e999");
  EXPECT_ERROR_HAS(error(), "capture.json: expected a finite number, got 1e999 (line 1, column 1, byte offset 0)");
  save_text(dir() / "capture.json", std::string(200, '['));
  EXPECT_ERROR_HAS(error(), "capture.json: [0][0]", "...: nested deeper than 64 levels");
}

TEST_F(MalformedCapture, WrongFormat) {
  edit([](json& j) { j["format"] = "palvol-capture/2"; });
  EXPECT_ERROR_HAS(error(), "capture.json: format: expected \"palvol-capture/1\", got \"palvol-capture/2\"");
}

TEST_F(MalformedCapture, MissingFormat) {
  edit([](json& j) { j.erase("format"); });
  EXPECT_ERROR_HAS(error(), "capture.json: format: missing");
}

TEST_F(MalformedCapture, MissingTimestamp) {
  edit([](json& j) { j.erase("timestamp_ns"); });
  EXPECT_ERROR_HAS(error(), "capture.json: timestamp_ns: missing");
}

TEST_F(MalformedCapture, TimestampNotAnInteger) {
  edit([](json& j) { j["timestamp_ns"] = 1.5; });
  EXPECT_ERROR_HAS(error(), "capture.json: timestamp_ns: expected a non-negative integer", "got 1.5");
  edit([](json& j) { j["timestamp_ns"] = "123"; });
  EXPECT_ERROR_HAS(error(), "capture.json: timestamp_ns: expected", "got \"123\"");
  edit([](json& j) { j["timestamp_ns"] = -1; });
  EXPECT_ERROR_HAS(error(), "capture.json: timestamp_ns: expected", "got -1");
}

TEST_F(MalformedCapture, CamerasNotAnArray) {
  edit([](json& j) { j["cameras"] = {{"name", "top"}}; });
  EXPECT_ERROR_HAS(error(), "capture.json: cameras: expected a non-empty array");
}

TEST_F(MalformedCapture, NoCameras) {
  edit([](json& j) { j["cameras"] = json::array(); });
  EXPECT_ERROR_HAS(error(), "capture.json: cameras: expected a non-empty array", "got []");
}

TEST_F(MalformedCapture, CameraNotAnObject) {
  edit([](json& j) { j["cameras"][1] = 7; });
  EXPECT_ERROR_HAS(error(), "capture.json: cameras[1]: expected a camera object, got 7");
}

TEST_F(MalformedCapture, MissingCameraField) {
  for (const char* key : {"name", "technology", "width", "height", "fx", "fy", "cx", "cy", "depth", "camera_to_world"}) {
    SCOPED_TRACE(key);
    json j = manifest_;
    j["cameras"][1].erase(key);
    save_manifest(dir(), j);
    EXPECT_ERROR_HAS(error(), "capture.json: cameras[1]." + std::string(key) + ": missing");
  }
}

TEST_F(MalformedCapture, MistypedCameraField) {
  edit([](json& j) { j["cameras"][0]["width"] = "64"; });
  EXPECT_ERROR_HAS(error(), "capture.json: cameras[0].width: expected an integer from 1 to 16384, got \"64\"");
  edit([](json& j) { j["cameras"][0]["width"] = 64.0; });
  EXPECT_ERROR_HAS(error(), "capture.json: cameras[0].width: expected an integer");
  edit([](json& j) {
    j["cameras"][0]["width"] = 64;
    j["cameras"][0]["name"] = 5;
  });
  EXPECT_ERROR_HAS(error(), "capture.json: cameras[0].name: expected a camera name, got 5");
  edit([](json& j) {
    j["cameras"][0]["name"] = "top";
    j["cameras"][0]["cx"] = json::array({1});
  });
  EXPECT_ERROR_HAS(error(), "capture.json: cameras[0].cx: expected a finite number, got [1]");
  edit([](json& j) {
    j["cameras"][0]["cx"] = 31.7;
    j["cameras"][0]["depth"] = true;
  });
  EXPECT_ERROR_HAS(error(), "capture.json: cameras[0].depth: expected a file name", "got true");
  edit([](json& j) {
    j["cameras"][0]["depth"] = "top.depth.png";
    j["cameras"][1]["timestamp_ns"] = "soon";
  });
  EXPECT_ERROR_HAS(error(), "capture.json: cameras[1].timestamp_ns: expected a non-negative integer");
}

TEST_F(MalformedCapture, DuplicateCameraNames) {
  edit([](json& j) { j["cameras"][1]["name"] = "top"; });
  EXPECT_ERROR_HAS(error(), "capture.json: cameras[1].name: duplicate camera name \"top\"", "cameras[0].name");
}

TEST_F(MalformedCapture, CameraNameUnusableAsFileName) {
  for (const char* name : {"", "../up", "a/b", "a b", ".hidden", "x.y", "na\\me",
                           "0123456789012345678901234567890123456789012345678901234567890123456789"}) {
    SCOPED_TRACE(name);
    json j = manifest_;
    j["cameras"][0]["name"] = name;
    save_manifest(dir(), j);
    EXPECT_ERROR_HAS(error(), "capture.json: cameras[0].name: expected a camera name usable as a file name");
  }
}

TEST_F(MalformedCapture, UnknownTechnology) {
  edit([](json& j) { j["cameras"][1]["technology"] = "lidar"; });
  EXPECT_ERROR_HAS(error(), "capture.json: cameras[1].technology: expected \"structured_light\" or \"tof\", got \"lidar\"");
  edit([](json& j) { j["cameras"][1]["technology"] = 1; });
  EXPECT_ERROR_HAS(error(), "capture.json: cameras[1].technology: expected", "got 1");
}

TEST_F(MalformedCapture, NonPositiveImageSize) {
  edit([](json& j) { j["cameras"][0]["width"] = 0; });
  EXPECT_ERROR_HAS(error(), "capture.json: cameras[0].width: expected an integer from 1 to 16384, got 0");
  edit([](json& j) {
    j["cameras"][0]["width"] = 64;
    j["cameras"][0]["height"] = -48;
  });
  EXPECT_ERROR_HAS(error(), "capture.json: cameras[0].height: expected an integer from 1 to 16384, got -48");
}

TEST_F(MalformedCapture, AbsurdImageSize) {
  edit([](json& j) { j["cameras"][1]["height"] = 100000; });
  EXPECT_ERROR_HAS(error(), "capture.json: cameras[1].height: expected an integer from 1 to 16384, got 100000");
  edit([](json& j) { j["cameras"][1]["height"] = 18446744073709551615ull; });
  EXPECT_ERROR_HAS(error(), "capture.json: cameras[1].height: expected an integer");
}

TEST_F(MalformedCapture, NonPositiveFocalLength) {
  edit([](json& j) { j["cameras"][1]["fx"] = -3; });
  EXPECT_ERROR_HAS(error(), "capture.json: cameras[1].fx: expected a positive number, got -3");
  edit([](json& j) {
    j["cameras"][1]["fx"] = 35.5;
    j["cameras"][1]["fy"] = 0;
  });
  EXPECT_ERROR_HAS(error(), "capture.json: cameras[1].fy: expected a positive number, got 0");
}

TEST_F(MalformedCapture, NumberGivenAsString) {
  edit([](json& j) { j["cameras"][0]["fy"] = "NaN"; });
  EXPECT_ERROR_HAS(error(), "capture.json: cameras[0].fy: expected a positive number, got \"NaN\"");
}

TEST_F(MalformedCapture, HugeExponentInField) {
  edit([](json& j) { j["cameras"][1]["cy"] = 4242.125; });
  std::string text = manifest_.dump(2);
  const auto at = text.find("4242.125");
  ASSERT_NE(at, std::string::npos);
  text.replace(at, 8, "1e999");
  save_text(dir() / "capture.json", text);
  const auto line = 1 + std::count(text.begin(), text.begin() + static_cast<std::ptrdiff_t>(at), '\n');
  const auto column = at - text.rfind('\n', at);
  EXPECT_ERROR_HAS(error(), "capture.json: cameras[1].cy: expected a finite number, got 1e999",
                   "line " + std::to_string(line) + ", column " + std::to_string(column) + ", byte offset " + std::to_string(at));
}

TEST_F(MalformedCapture, HugeExponentInArray) {
  edit([](json& j) { j["cameras"][0]["camera_to_world"][3] = 4242.125; });
  std::string text = manifest_.dump();
  const auto at = text.find("4242.125");
  ASSERT_NE(at, std::string::npos);
  text.replace(at, 8, "-1e999");
  save_text(dir() / "capture.json", text);
  EXPECT_ERROR_HAS(error(), "capture.json: cameras[0].camera_to_world[3]: expected a finite number, got -1e999");
}

TEST_F(MalformedCapture, DepthFileNameOutsideDirectory) {
  for (const char* name : {"../top.depth.png", "/etc/passwd", "sub/top.depth.png", "", ".."}) {
    SCOPED_TRACE(name);
    json j = manifest_;
    j["cameras"][0]["depth"] = name;
    save_manifest(dir(), j);
    EXPECT_ERROR_HAS(error(), "capture.json: cameras[0].depth: expected a plain file name");
  }
  edit([](json& j) { j["cameras"][1]["intensity"] = "../x.png"; });
  EXPECT_ERROR_HAS(error(), "capture.json: cameras[1].intensity: expected a plain file name");
}

TEST_F(MalformedCapture, MissingDepthPng) {
  fs::remove(dir() / "side.depth.png");
  EXPECT_ERROR_HAS(error(), png("side.depth.png") + ": file not found", "cameras[1].depth");
}

TEST_F(MalformedCapture, MissingColorPng) {
  fs::remove(dir() / "top.color.png");
  EXPECT_ERROR_HAS(error(), png("top.color.png") + ": file not found", "cameras[0].color");
}

TEST_F(MalformedCapture, MissingIntensityPng) {
  fs::remove(dir() / "side.intensity.png");
  EXPECT_ERROR_HAS(error(), png("side.intensity.png") + ": file not found", "cameras[1].intensity");
}

TEST_F(MalformedCapture, DepthPngIs8Bit3Channel) {
  ASSERT_TRUE(cv::imwrite(png("top.depth.png"), cv::Mat(48, 64, CV_8UC3, cv::Scalar(1, 2, 3))));
  EXPECT_ERROR_HAS(error(), png("top.depth.png") + ": expected a 16-bit single-channel PNG, got 8-bit 3-channel",
                   "cameras[0].depth");
}

TEST_F(MalformedCapture, DepthPngIs8BitGrey) {
  ASSERT_TRUE(cv::imwrite(png("side.depth.png"), cv::Mat(30, 40, CV_8UC1, cv::Scalar(9))));
  EXPECT_ERROR_HAS(error(), png("side.depth.png") + ": expected a 16-bit single-channel PNG, got 8-bit single-channel");
}

TEST_F(MalformedCapture, IntensityPngIs16BitColour) {
  ASSERT_TRUE(cv::imwrite(png("side.intensity.png"), cv::Mat(30, 40, CV_16UC3, cv::Scalar(1, 2, 3))));
  EXPECT_ERROR_HAS(error(), png("side.intensity.png") + ": expected a 16-bit single-channel PNG, got 16-bit 3-channel",
                   "cameras[1].intensity");
}

TEST_F(MalformedCapture, ColorPngIsGrey) {
  ASSERT_TRUE(cv::imwrite(png("top.color.png"), cv::Mat(48, 64, CV_8UC1, cv::Scalar(9))));
  EXPECT_ERROR_HAS(error(), png("top.color.png") + ": expected an 8-bit 3-channel PNG, got 8-bit single-channel",
                   "cameras[0].color");
}

TEST_F(MalformedCapture, ColorPngHasAlpha) {
  ASSERT_TRUE(cv::imwrite(png("top.color.png"), cv::Mat(48, 64, CV_8UC4, cv::Scalar(1, 2, 3, 4))));
  EXPECT_ERROR_HAS(error(), png("top.color.png") + ": expected an 8-bit 3-channel PNG, got 8-bit 4-channel");
}

TEST_F(MalformedCapture, ColorPngIs16Bit) {
  ASSERT_TRUE(cv::imwrite(png("top.color.png"), cv::Mat(48, 64, CV_16UC3, cv::Scalar(1, 2, 3))));
  EXPECT_ERROR_HAS(error(), png("top.color.png") + ": expected an 8-bit 3-channel PNG, got 16-bit 3-channel");
}

TEST_F(MalformedCapture, DepthFileIsNotAPng) {
  save_text(dir() / "top.depth.png", "this is not an image, just some text that is long enough");
  EXPECT_ERROR_HAS(error(), png("top.depth.png") + ": not a PNG file", "cameras[0].depth");
}

TEST_F(MalformedCapture, DepthFileIsAnotherFormat) {
  // A valid 16-bit image, but TIFF: the format says PNG.
  ASSERT_TRUE(cv::imwrite((dir() / "t.tiff").string(), cv::Mat(48, 64, CV_16UC1, cv::Scalar(5))));
  fs::rename(dir() / "t.tiff", dir() / "top.depth.png");
  EXPECT_ERROR_HAS(error(), png("top.depth.png") + ": not a PNG file");
}

TEST_F(MalformedCapture, TruncatedPng) {
  std::ifstream in(dir() / "top.depth.png", std::ios::binary);
  const std::string bytes((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  in.close();
  save_text(dir() / "top.depth.png", bytes.substr(0, 60));
  EXPECT_ERROR_HAS(error(), png("top.depth.png") + ": cannot decode PNG", "cameras[0].depth");
}

TEST_F(MalformedCapture, ImageSizeDisagreesWithManifest) {
  ASSERT_TRUE(cv::imwrite(png("top.depth.png"), cv::Mat(24, 32, CV_16UC1, cv::Scalar(1000))));
  EXPECT_ERROR_HAS(error(), png("top.depth.png") + ": image is 32x24 but capture.json cameras[0].width/height say 64x48");
}

TEST_F(MalformedCapture, ColorSizeDisagreesWithManifest) {
  ASSERT_TRUE(cv::imwrite(png("top.color.png"), cv::Mat(48, 65, CV_8UC3, cv::Scalar(1, 2, 3))));
  EXPECT_ERROR_HAS(error(), png("top.color.png") + ": image is 65x48", "cameras[0].width/height");
}

TEST_F(MalformedCapture, ManifestSizeDisagreesWithImages) {
  edit([](json& j) { j["cameras"][1]["width"] = 41; });
  EXPECT_ERROR_HAS(error(), png("side.depth.png") + ": image is 40x30 but capture.json cameras[1].width/height say 41x30");
}

TEST_F(MalformedCapture, NonRigidPose) {
  edit([](json& j) {
    for (int i : {0, 5, 10}) j["cameras"][0]["camera_to_world"][i] = j["cameras"][0]["camera_to_world"][i].get<double>() * 2.0;
  });
  EXPECT_ERROR_HAS(error(), "capture.json: cameras[0].camera_to_world: expected a rigid transform");
}

TEST_F(MalformedCapture, PoseWithBadLastRow) {
  edit([](json& j) { j["cameras"][1]["camera_to_world"][12] = 0.5; });
  EXPECT_ERROR_HAS(error(), "capture.json: cameras[1].camera_to_world: expected a rigid transform");
}

TEST_F(MalformedCapture, PoseIsAReflection) {
  edit([](json& j) { j["cameras"][0]["camera_to_world"] = json::array({-1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 2, 0, 0, 0, 1}); });
  EXPECT_ERROR_HAS(error(), "capture.json: cameras[0].camera_to_world: expected a rigid transform");
}

TEST_F(MalformedCapture, PoseWrongLength) {
  edit([](json& j) { j["cameras"][0]["camera_to_world"].erase(15); });
  EXPECT_ERROR_HAS(error(), "capture.json: cameras[0].camera_to_world: expected 16 numbers", "got an array of 15");
  edit([](json& j) { j["cameras"][0]["camera_to_world"] = "identity"; });
  EXPECT_ERROR_HAS(error(), "capture.json: cameras[0].camera_to_world: expected 16 numbers", "got \"identity\"");
}

TEST_F(MalformedCapture, PoseElementNotANumber) {
  edit([](json& j) { j["cameras"][1]["camera_to_world"][5] = "nan"; });
  EXPECT_ERROR_HAS(error(), "capture.json: cameras[1].camera_to_world[5]: expected a finite number, got \"nan\"");
  edit([](json& j) { j["cameras"][1]["camera_to_world"][5] = nullptr; });
  EXPECT_ERROR_HAS(error(), "capture.json: cameras[1].camera_to_world[5]: expected a finite number, got null");
}

TEST_F(MalformedCapture, GroundPlaneNotUnit) {
  edit([](json& j) { j["ground_plane"] = json::array({0.0, 0.0, 2.0, 0.0}); });
  EXPECT_ERROR_HAS(error(), "capture.json: ground_plane: expected a unit normal", "got length 2");
  edit([](json& j) { j["ground_plane"] = json::array({0.0, 0.0, 1.002, 0.0}); });
  EXPECT_ERROR_HAS(error(), "capture.json: ground_plane: expected a unit normal");
}

TEST_F(MalformedCapture, GroundPlaneWithinUnitTolerance) {
  edit([](json& j) { j["ground_plane"] = json::array({0.0, 0.0, 1.0005, -0.01}); });
  const auto r = read_capture(dir());
  ASSERT_TRUE(r.has_value()) << r.error().message;
}

TEST_F(MalformedCapture, GroundPlanePointsDown) {
  edit([](json& j) { j["ground_plane"] = json::array({0.0, 0.0, -1.0, 0.0}); });
  EXPECT_ERROR_HAS(error(), "capture.json: ground_plane: expected the normal to point up");
  edit([](json& j) { j["ground_plane"] = json::array({1.0, 0.0, 0.0, 0.0}); });
  EXPECT_ERROR_HAS(error(), "capture.json: ground_plane: expected the normal to point up");
}

TEST_F(MalformedCapture, GroundPlaneMistyped) {
  edit([](json& j) { j["ground_plane"] = json::array({0.0, 0.0, 1.0}); });
  EXPECT_ERROR_HAS(error(), "capture.json: ground_plane: expected [a, b, c, d]", "got an array of 3");
  edit([](json& j) { j["ground_plane"] = json::array({0.0, 0.0, "NaN", 0.0}); });
  EXPECT_ERROR_HAS(error(), "capture.json: ground_plane[2]: expected a finite number, got \"NaN\"");
  edit([](json& j) { j["ground_plane"] = nullptr; });
  EXPECT_ERROR_HAS(error(), "capture.json: ground_plane: expected", "got null");
}

TEST_F(MalformedCapture, TruthNegative) {
  for (const char* key : {"volume_m3", "length_mm", "width_mm", "height_mm"}) {
    SCOPED_TRACE(key);
    json j = manifest_;
    j["truth"][key] = -1.0;
    save_manifest(dir(), j);
    EXPECT_ERROR_HAS(error(), "capture.json: truth." + std::string(key) + ": expected a non-negative number, got -1.0");
  }
}

TEST_F(MalformedCapture, TruthLengthLessThanWidth) {
  edit([](json& j) {
    j["truth"]["length_mm"] = 700.0;
    j["truth"]["width_mm"] = 800.0;
  });
  EXPECT_ERROR_HAS(error(), "capture.json: truth.length_mm: expected length_mm >= width_mm", "700", "800");
}

TEST_F(MalformedCapture, TruthMissingOrMistyped) {
  edit([](json& j) { j["truth"].erase("height_mm"); });
  EXPECT_ERROR_HAS(error(), "capture.json: truth.height_mm: missing");
  edit([](json& j) { j["truth"] = 3; });
  EXPECT_ERROR_HAS(error(), "capture.json: truth: expected a truth object, got 3");
}

TEST_F(MalformedCapture, TruthBoxInvalid) {
  edit([](json& j) { j["truth"]["boxes"][1]["size"][2] = -0.6; });
  EXPECT_ERROR_HAS(error(), "capture.json: truth.boxes[1].size[2]: expected a positive number, got -0.6");
  edit([](json& j) {
    j["truth"]["boxes"][1]["size"][2] = 0.6;
    j["truth"]["boxes"][0].erase("yaw_deg");
  });
  EXPECT_ERROR_HAS(error(), "capture.json: truth.boxes[0].yaw_deg: missing");
  edit([](json& j) {
    j["truth"]["boxes"][0]["yaw_deg"] = 0;
    j["truth"]["boxes"][0]["center"] = json::array({1, 2});
  });
  EXPECT_ERROR_HAS(error(), "capture.json: truth.boxes[0].center: expected [x, y, z]", "got an array of 2");
  edit([](json& j) { j["truth"]["boxes"] = "none"; });
  EXPECT_ERROR_HAS(error(), "capture.json: truth.boxes: expected an array of boxes");
}

// ------------------------------------------------------------------------------------------
// png::Image directly, against OpenCV's codec (which hands colour back as BGR(A))

std::uint16_t sample16(const png::Image& img, std::size_t i) {
  std::uint16_t v = 0;
  std::memcpy(&v, img.data.data() + i * 2, 2);
  return v;
}

TEST(PngCodec, ReadsSixteenBitColourAsRgbWithNativeSamples) {
  TempDir tmp;
  // OpenCV writes BGR: this pixel is r = 0xA0B0, g = 0x0304, b = 0x0102 in the file.
  cv::Mat bgr(1, 2, CV_16UC3, cv::Scalar(0x0102, 0x0304, 0xA0B0));
  bgr.at<cv::Vec3w>(0, 1) = cv::Vec3w(7, 0xFFFF, 0);
  ASSERT_TRUE(cv::imwrite((tmp.path() / "c.png").string(), bgr));
  const auto img = png::read(tmp.path() / "c.png");
  ASSERT_TRUE(img.has_value()) << img.error().message;
  EXPECT_EQ(img->width, 2);
  EXPECT_EQ(img->height, 1);
  EXPECT_EQ(img->channels, 3);
  EXPECT_EQ(img->depth, 16);
  ASSERT_EQ(img->data.size(), 12u);
  const std::vector<std::uint16_t> got{sample16(*img, 0), sample16(*img, 1), sample16(*img, 2),
                                       sample16(*img, 3), sample16(*img, 4), sample16(*img, 5)};
  EXPECT_EQ(got, (std::vector<std::uint16_t>{0xA0B0, 0x0304, 0x0102, 0, 0xFFFF, 7}));
}

TEST(PngCodec, EncodedRgbaDecodesInOpenCvAsTheSamePixels) {
  png::Image img{3, 2, 4, 8, {}, {}};
  for (int i = 0; i < 6; ++i)
    img.data.insert(img.data.end(), {static_cast<std::uint8_t>(10 + i), static_cast<std::uint8_t>(100 + i),
                                     static_cast<std::uint8_t>(200 + i), static_cast<std::uint8_t>(i * 40)});
  std::vector<unsigned char> buf;
  ASSERT_TRUE(png::encode(img, buf).has_value());
  const cv::Mat m = cv::imdecode(buf, cv::IMREAD_UNCHANGED);
  ASSERT_EQ(m.type(), CV_8UC4);
  for (int i = 0; i < 6; ++i) {
    const cv::Vec4b p = m.at<cv::Vec4b>(i / 3, i % 3);
    EXPECT_EQ(p, cv::Vec4b(static_cast<std::uint8_t>(200 + i), static_cast<std::uint8_t>(100 + i),
                           static_cast<std::uint8_t>(10 + i), static_cast<std::uint8_t>(i * 40)))
        << i;
  }
}

TEST(PngCodec, EncodeRejectsDataThatDoesNotMatchTheSize) {
  png::Image img{3, 2, 1, 16, std::vector<std::uint8_t>(11), {}};
  std::vector<unsigned char> buf;
  const auto r = png::encode(img, buf);
  ASSERT_FALSE(r.has_value());
  EXPECT_NE(r.error().message.find("needs 12 bytes, got 11"), std::string::npos) << r.error().message;
  img.depth = 12;
  img.data.resize(12);
  const auto bad_depth = png::encode(img, buf);
  ASSERT_FALSE(bad_depth.has_value());
  EXPECT_NE(bad_depth.error().message.find("expected an 8- or 16-bit image"), std::string::npos);
}

}  // namespace
}  // namespace palvol
