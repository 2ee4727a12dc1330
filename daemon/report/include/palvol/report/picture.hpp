// The pictures a person reads a result by, drawn without OpenCV so that palvold's evidence and
// `palvol measure --report` share them (palvold maps no OpenCV; hal/include/palvol/hal/png.hpp):
// each camera's depth in false colour with a colour bar in metres, the top view's height map with
// a colour bar, a scale bar and the measured L x W rectangle labelled in mm. Every picture starts
// with a header (title, result lines, stamp) and carries the stamp as PNG tEXt chunks too.
#pragma once

#include "palvol/base/result.hpp"
#include "palvol/hal/capture.hpp"
#include "palvol/hal/png.hpp"
#include "palvol/pipeline/pipeline.hpp"
#include "palvol/pipeline/types.hpp"

#include <Eigen/Core>

#include <cstdint>
#include <filesystem>
#include <optional>
#include <span>
#include <string>
#include <string_view>
#include <vector>

namespace palvol::report {

// What a picture was made from. The tEXt keys below hold the same values for tools.
struct Stamp {
  std::optional<std::uint32_t> sequence;        // the result's number (palvold's evidence)
  std::string time_utc;                         // ISO 8601 UTC, e.g. 2026-12-18T15:34:39Z; empty: unknown
  std::optional<std::uint32_t> calibration_id;  // CRC-32 of the calibration file in force
  std::string source;                           // where the frames were read from (a capture directory); may be empty
};

inline constexpr const char* kKeyPicture = "palvol:picture";    // depth, segmentation, top-view
inline constexpr const char* kKeySequence = "palvol:sequence";  // decimal
inline constexpr const char* kKeyTimeUtc = "palvol:time_utc";
inline constexpr const char* kKeyCalibrationId = "palvol:calibration_id";  // 8 hex digits
inline constexpr const char* kKeySource = "palvol:source";
// The colour scale: colour_map(0) at colour_min_m, colour_map(255) at colour_max_m, linear.
inline constexpr const char* kKeyColourMin = "palvol:colour_min_m";
inline constexpr const char* kKeyColourMax = "palvol:colour_max_m";
// The top view: metres per pixel, and the pixel "x,y" of the grid's corner (world x and y min).
inline constexpr const char* kKeyScale = "palvol:scale_m_per_px";
inline constexpr const char* kKeyGridCorner = "palvol:grid_corner_px";

// The pictures' file names, in `palvol measure --report`'s directory and beside the raw frames
// in palvold's evidence.
[[nodiscard]] inline std::string depth_picture_name(const std::string& camera) { return camera + ".depth-view.png"; }
inline constexpr const char* kTopViewPicture = "top-view.png";

// The colour of level 0..255 (near/low to far/high): OpenCV's COLORMAP_TURBO.
[[nodiscard]] Rgb8 colour_map(int level);

// Where the parts of a picture are, in pixels (tests and tools find them by it).
struct Layout {
  int body_x = 0, body_y = 0;  // the depth image's or height map's top-left corner
  int bar_x = 0, bar_y = 0;    // the colour bar: row bar_y + k shows colour_map(k)
  static constexpr int kBarWidth = 20, kBarHeight = 256;
};

// `lines` (result lines) under the title; the header's height follows from their number.
[[nodiscard]] Layout picture_layout(int body_width, std::size_t lines);

// A depth image (mm, 0 = no data; `depth.size()` == width * height) in false colour, the colour
// bar's ends at the depths rounded out to 0.1 m, ticks labelled in metres.
[[nodiscard]] png::Image depth_picture(std::span<const std::uint16_t> depth, int width, int height, std::string_view title,
                                       const Stamp& stamp);

// A rectangle on the floor (world x, y): the measured footprint or a true box.
struct Outline {
  Eigen::Vector2f center = Eigen::Vector2f::Zero();
  float yaw_rad = 0.0f;
  float length_m = 0.0f, width_m = 0.0f;
  Rgb8 colour{255, 255, 255};
  bool labelled = false;  // "L 1200 x W 800 mm" above it
};

struct TopView {
  ImageView<const float> heights;  // metres above the floor, NaN = no load; row y is world y
  float cell_m = 0.005f;
  Eigen::Vector2f origin = Eigen::Vector2f::Zero();  // world x, y of cell (0, 0)'s corner
  float deck_height_m = 0.0f;                        // colour 0 at the deck
  std::vector<Outline> outlines;
  std::vector<std::string> lines;  // the result, under the title
};

// Pixels per height-map cell: the map at least about 480 px on its longer side.
[[nodiscard]] int top_view_pixels_per_cell(int cells_wide, int cells_high);

// The height map in false colour (height above the deck), a colour bar in metres, a scale bar
// and the outlines.
[[nodiscard]] png::Image top_view_picture(const TopView& view, std::string_view title, const Stamp& stamp);

// `body` under a header with the title and the stamp, and the stamp's tEXt chunks. Fails unless
// `body` is 8-bit RGB.
[[nodiscard]] Result<png::Image> stamped(const png::Image& body, std::string_view picture, std::string_view title,
                                         const Stamp& stamp);

// depth_picture() of every camera of `capture` and top_view_picture() of the last measurement of
// `pipeline` (the measured rectangle in white, a capture's true boxes in grey) into `dir`.
[[nodiscard]] Result<> write_result_pictures(const std::filesystem::path& dir, const Capture& capture, const Pipeline& pipeline,
                                             const Measurement& m, const Stamp& stamp);

}  // namespace palvol::report
