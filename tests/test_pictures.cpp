// The pictures of a result (palvol/report/picture.hpp), written to real PNG files and read back:
// pixels through libpng (png::read), the tEXt chunks by a chunk walker of this file's own, the
// colours against OpenCV's COLORMAP_TURBO, positions hand-computed from the inputs.
#include "palvol/report/picture.hpp"

#include <gtest/gtest.h>

#include <opencv2/imgproc.hpp>
#include "test_support.hpp"

#include <cmath>
#include <cstdint>
#include <fstream>
#include <map>
#include <string>
#include <vector>

namespace palvol {
namespace {

using palvol::testing::TempDir;
using report::Layout;

// The tEXt chunks of a PNG file, walked from its bytes (length, type, data, CRC), not by libpng.
std::map<std::string, std::string> text_chunks(const std::filesystem::path& file) {
  std::ifstream in(file, std::ios::binary);
  const std::string bytes((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  std::map<std::string, std::string> out;
  EXPECT_EQ(bytes.substr(0, 8), std::string("\x89PNG\r\n\x1a\n", 8));
  for (std::size_t at = 8; at + 12 <= bytes.size();) {
    const auto b = [&](std::size_t i) { return static_cast<std::uint32_t>(static_cast<unsigned char>(bytes[at + i])); };
    const std::uint32_t length = b(0) << 24 | b(1) << 16 | b(2) << 8 | b(3);
    const std::string type = bytes.substr(at + 4, 4), data = bytes.substr(at + 8, length);
    if (type == "tEXt") out[data.substr(0, data.find('\0'))] = data.substr(data.find('\0') + 1);
    at += 12 + length;
  }
  return out;
}

Rgb8 pixel(const png::Image& img, int x, int y) {
  const std::uint8_t* p = img.data.data() + (static_cast<std::size_t>(y) * img.width + x) * 3;
  return {p[0], p[1], p[2]};
}

// OpenCV's own colour map at `level`, as RGB.
Rgb8 opencv_turbo(int level) {
  cv::Mat one(1, 1, CV_8UC1, cv::Scalar(level)), out;
  cv::applyColorMap(one, out, cv::COLORMAP_TURBO);
  const cv::Vec3b bgr = out.at<cv::Vec3b>(0, 0);
  return {bgr[2], bgr[1], bgr[0]};
}

::testing::AssertionResult same(Rgb8 a, Rgb8 b) {
  if (a.r == b.r && a.g == b.g && a.b == b.b) return ::testing::AssertionSuccess();
  return ::testing::AssertionFailure() << "(" << int(a.r) << "," << int(a.g) << "," << int(a.b) << ") vs (" << int(b.r) << ","
                                       << int(b.g) << "," << int(b.b) << ")";
}
bool white(Rgb8 c) { return c.r == 255 && c.g == 255 && c.b == 255; }

png::Image written_and_read(const png::Image& picture, const std::filesystem::path& file) {
  EXPECT_TRUE(png::write(file, picture).has_value());
  auto back = png::read(file);
  EXPECT_TRUE(back.has_value());
  return back ? *back : png::Image{};
}

TEST(Pictures, ColourMapIsOpenCvsTurbo) {
  for (int level = 0; level < 256; ++level) EXPECT_TRUE(same(report::colour_map(level), opencv_turbo(level))) << level;
}

TEST(Pictures, DepthPictureColoursBarAndStamp) {
  TempDir tmp;
  constexpr int w = 64, h = 48;
  std::vector<std::uint16_t> depth(w * h, 1000);  // 1.0 m on the left ...
  for (int y = 0; y < h; ++y)
    for (int x = w / 2; x < w; ++x) depth[y * w + x] = 2000;  // ... 2.0 m on the right
  depth[10 * w + 5] = 1400;
  depth[20 * w + 6] = 0;  // no data
  const report::Stamp stamp{42, "2026-12-18T15:34:39Z", 0x1a2b3c4du, {}};
  const auto file = tmp.path() / "top.depth-view.png";
  const png::Image img = written_and_read(report::depth_picture(depth, w, h, "top: depth", stamp), file);
  ASSERT_EQ(img.channels, 3);
  ASSERT_EQ(img.depth, 8);

  const auto text = text_chunks(file);
  EXPECT_EQ(text.at("palvol:picture"), "depth");
  EXPECT_EQ(text.at("palvol:sequence"), "42");
  EXPECT_EQ(text.at("palvol:time_utc"), "2026-12-18T15:34:39Z");
  EXPECT_EQ(text.at("palvol:calibration_id"), "1a2b3c4d");
  EXPECT_EQ(text.at("palvol:colour_min_m"), "1.000");  // 1000 and 2000 mm are whole decimetres already
  EXPECT_EQ(text.at("palvol:colour_max_m"), "2.000");
  EXPECT_EQ(text.count("palvol:source"), 0u);
  EXPECT_EQ(img.text.size(), text.size());  // libpng reads the same chunks

  const Layout l = report::picture_layout(w, 0);
  // Level = (depth - 1.0 m) / 1.0 m * 255: 1.0 m -> 0, 2.0 m -> 255, 1.4 m -> 102.
  EXPECT_TRUE(same(pixel(img, l.body_x + 1, l.body_y + 1), opencv_turbo(0)));
  EXPECT_TRUE(same(pixel(img, l.body_x + w - 1, l.body_y + h - 1), opencv_turbo(255)));
  EXPECT_TRUE(same(pixel(img, l.body_x + 5, l.body_y + 10), opencv_turbo(102)));
  EXPECT_TRUE(same(pixel(img, l.body_x + 6, l.body_y + 20), Rgb8{0, 0, 0}));
  // A range of 1 m: ticks every 0.2 m (0.1 m would make ten intervals), at rows 255 * k / 5,
  // each with the colour of its depth, a white tick mark left of the bar.
  for (int k = 0; k <= 5; ++k) {
    const int level = 51 * k;
    EXPECT_TRUE(same(pixel(img, l.bar_x + Layout::kBarWidth / 2, l.bar_y + level), opencv_turbo(level))) << k;
    EXPECT_TRUE(white(pixel(img, l.bar_x - 3, l.bar_y + level))) << k;
  }
  EXPECT_FALSE(white(pixel(img, l.bar_x - 3, l.bar_y + 25)));  // no tick between
}

TEST(Pictures, CaptureWithoutSequenceIsStampedWithItsName) {
  TempDir tmp;
  const std::vector<std::uint16_t> depth(8 * 6, 1500);
  const report::Stamp stamp{std::nullopt, "", std::nullopt, "bench-scene-3"};
  const auto file = tmp.path() / "left.depth-view.png";
  (void)written_and_read(report::depth_picture(depth, 8, 6, "left: depth", stamp), file);
  const auto text = text_chunks(file);
  EXPECT_EQ(text.at("palvol:source"), "bench-scene-3");
  EXPECT_EQ(text.count("palvol:sequence"), 0u);
  EXPECT_EQ(text.count("palvol:time_utc"), 0u);
  EXPECT_EQ(text.count("palvol:calibration_id"), 0u);
  EXPECT_EQ(text.at("palvol:colour_min_m"), "1.500");  // one depth: a scale of one decimetre
  EXPECT_EQ(text.at("palvol:colour_max_m"), "1.600");
}

TEST(Pictures, TopViewRectangleAndScaleWhereTheFootprintSaysTheyAre) {
  TempDir tmp;
  // 100 x 80 cells of 1 cm from (-0.5, -0.4) m; the load 0.3 m above a 0.1 m deck fills
  // x in [-0.25, 0.35], y in [-0.2, 0.2].
  constexpr int cw = 100, ch = 80;
  std::vector<float> heights(cw * ch, std::nanf(""));
  for (int y = 20; y < 60; ++y)
    for (int x = 25; x < 85; ++x) heights[y * cw + x] = 0.4f;
  report::TopView v;
  v.heights = {heights.data(), cw, ch, cw};
  v.cell_m = 0.01f;
  v.origin = {-0.5f, -0.4f};
  v.deck_height_m = 0.1f;
  v.outlines.push_back({{0.05f, 0.0f}, 0.0f, 0.6f, 0.4f, {255, 255, 255}, true});
  v.lines = {"heightmap: 0.0720 m3, 600 x 400 x 300 mm"};
  const auto file = tmp.path() / "top-view.png";
  const png::Image img = written_and_read(report::top_view_picture(v, "top view", report::Stamp{7, "", 0xdeadbeefu, {}}), file);
  const auto text = text_chunks(file);
  EXPECT_EQ(text.at("palvol:picture"), "top-view");
  EXPECT_EQ(text.at("palvol:sequence"), "7");
  EXPECT_EQ(text.at("palvol:calibration_id"), "deadbeef");
  EXPECT_EQ(text.at("palvol:colour_max_m"), "0.300");
  // 480 / 100 = 4 px per 1 cm cell: 2.5 mm per pixel.
  ASSERT_EQ(report::top_view_pixels_per_cell(cw, ch), 4);
  EXPECT_EQ(text.at("palvol:scale_m_per_px"), "0.0025");
  const Layout l = report::picture_layout(cw * 4, v.lines.size());
  EXPECT_EQ(text.at("palvol:grid_corner_px"), std::to_string(l.body_x) + "," + std::to_string(l.body_y));
  // The rectangle's edges, from the corner: x = (-0.25 + 0.5) / 0.0025 = 100 and (0.35 + 0.5) /
  // 0.0025 = 340, y = (-0.2 + 0.4) / 0.0025 = 80 and (0.2 + 0.4) / 0.0025 = 240; a two-pixel line
  // covers the pixel before the edge and the edge's.
  const int x0 = l.body_x + 100, x1 = l.body_x + 340, y0 = l.body_y + 80, y1 = l.body_y + 240, ym = l.body_y + 160,
            xm = l.body_x + 220;
  for (const int x : {x0 - 1, x0, x1 - 1, x1}) EXPECT_TRUE(white(pixel(img, x, ym))) << x;
  for (const int y : {y0 - 1, y0, y1 - 1, y1}) EXPECT_TRUE(white(pixel(img, xm, y))) << y;
  for (const int x : {x0 - 3, x0 + 2, x1 - 4, x1 + 2}) EXPECT_FALSE(white(pixel(img, x, ym))) << x;
  // Inside: the top of the load, 0.3 m above the deck, the colour bar's top (level 255).
  EXPECT_TRUE(same(pixel(img, xm, ym), opencv_turbo(255)));
  EXPECT_TRUE(same(pixel(img, l.body_x + 10, l.body_y + 10), Rgb8{0, 0, 0}));  // no load: no data
  // The scale bar: 0.2 m (0.5 m = 200 px is more than a third of the 400 px map) = 80 px, white,
  // from the map's left edge, under the map.
  int bar_rows = 0;
  for (int y = l.body_y + ch * 4; y < img.height; ++y) {
    int run = 0;
    while (l.body_x + run < img.width && white(pixel(img, l.body_x + run, y))) ++run;
    if (run == 80) ++bar_rows;
  }
  EXPECT_GE(bar_rows, 6);
}

TEST(Pictures, StampedKeepsTheBodyAndRefusesWhatIsNotRgb) {
  png::Image body{4, 3, 3, 8, std::vector<std::uint8_t>(4 * 3 * 3, 0), {}};
  for (std::size_t i = 0; i < body.data.size(); i += 3) body.data[i] = 200;  // red
  auto img = report::stamped(body, "segmentation", "left: segmentation", report::Stamp{3, "", 1u, {}});
  ASSERT_TRUE(img.has_value());
  const Layout l = report::picture_layout(4, 0);
  EXPECT_TRUE(same(pixel(*img, l.body_x, l.body_y), Rgb8{200, 0, 0}));
  EXPECT_TRUE(same(pixel(*img, l.body_x + 3, l.body_y + 2), Rgb8{200, 0, 0}));
  const png::Image grey16{4, 3, 1, 16, std::vector<std::uint8_t>(4 * 3 * 2), {}};
  auto refused = report::stamped(grey16, "segmentation", "x", {});
  ASSERT_FALSE(refused.has_value());
  EXPECT_NE(refused.error().message.find("expected an 8-bit RGB image"), std::string::npos) << refused.error().message;
}

TEST(Pictures, TextKeysLibpngCannotWriteAreRefused) {
  for (const char* key : {"", " leading", "trailing ", "double  space", "tab\there"}) {
    png::Image img{1, 1, 1, 8, {0}, {{key, "v"}}};
    std::vector<unsigned char> out;
    auto r = png::encode(img, out);
    ASSERT_FALSE(r.has_value()) << key;
    EXPECT_NE(r.error().message.find("tEXt key"), std::string::npos) << r.error().message;
  }
}

}  // namespace
}  // namespace palvol
