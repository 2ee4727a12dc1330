// The pictures a person reads a result by (picture.hpp): a header with the title, the result and
// the stamp; false colour with a colour bar; the top view's scale bar and outlines. Plain loops
// over an RGB buffer, no OpenCV: palvold draws its evidence with this.
#include "palvol/report/picture.hpp"

#include "picture_tables.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>

namespace palvol::report {

namespace {

constexpr int kScale = 2;                                 // font pixels per glyph pixel
constexpr int kAdvance = (kGlyphWidth + 1) * kScale;      // 12 px per character
constexpr int kLineHeight = (kGlyphHeight + 2) * kScale;  // 20 px per line
constexpr int kMargin = 8;
constexpr int kLabelWidth = 7 * kAdvance;  // "10.00 m"
constexpr int kRightWidth = 16 + Layout::kBarWidth + 8 + kLabelWidth + kMargin;
constexpr Rgb8 kBackground{30, 30, 30}, kWhite{255, 255, 255}, kBlack{0, 0, 0};
constexpr Rgb8 kNoData = kBlack;

void fill(png::Image& img, int x0, int y0, int x1, int y1, Rgb8 c) {  // [x0, x1) x [y0, y1), clipped
  x0 = std::max(x0, 0), y0 = std::max(y0, 0), x1 = std::min(x1, img.width), y1 = std::min(y1, img.height);
  for (int y = y0; y < y1; ++y)
    for (int x = x0; x < x1; ++x) {
      std::uint8_t* p = img.data.data() + (static_cast<std::size_t>(y) * img.width + x) * 3;
      p[0] = c.r, p[1] = c.g, p[2] = c.b;
    }
}

int text_width(std::string_view s) { return static_cast<int>(s.size()) * kAdvance; }

// `s` with its top-left corner at (x, y); characters outside ' '..'~' as '?'.
void text(png::Image& img, int x, int y, std::string_view s, Rgb8 c) {
  for (const char ch : s) {
    const int i = ch >= ' ' && ch <= '~' ? ch - ' ' : '?' - ' ';
    for (int r = 0; r < kGlyphHeight; ++r)
      for (int k = 0; k < kGlyphWidth; ++k)
        if (kGlyphs[static_cast<std::size_t>(i)][static_cast<std::size_t>(r)] & (0x10 >> k))
          fill(img, x + k * kScale, y + r * kScale, x + (k + 1) * kScale, y + (r + 1) * kScale, c);
    x += kAdvance;
  }
}

void shadowed_text(png::Image& img, int x, int y, std::string_view s, Rgb8 c) {
  text(img, x + 1, y + 1, s, kBlack);
  text(img, x, y, s, c);
}

// A line two pixels wide: a 2 x 2 block around each point, a quarter pixel apart.
void line(png::Image& img, Eigen::Vector2f a, Eigen::Vector2f b, Rgb8 c) {
  const int steps = std::max(1, static_cast<int>(std::ceil((b - a).cwiseAbs().maxCoeff() * 4)));
  for (int i = 0; i <= steps; ++i) {
    const Eigen::Vector2f q = a + (b - a) * (static_cast<float>(i) / static_cast<float>(steps));
    const int x = static_cast<int>(std::floor(q.x() - 0.5f)), y = static_cast<int>(std::floor(q.y() - 0.5f));
    fill(img, x, y, x + 2, y + 2, c);
  }
}

png::Image blank(int w, int h) {
  png::Image img{w, h, 3, 8, {}, {}};
  img.data.resize(static_cast<std::size_t>(w) * static_cast<std::size_t>(h) * 3);
  fill(img, 0, 0, w, h, kBackground);
  return img;
}

std::string hex32(std::uint32_t v) {
  char b[16];
  std::snprintf(b, sizeof b, "%08x", v);
  return b;
}

std::string metres(double m, const char* format = "%.2f m") {
  char b[32];
  std::snprintf(b, sizeof b, format, m);
  return b;
}

// The stamp as two header lines.
std::vector<std::string> stamp_lines(const Stamp& s) {
  std::string first = s.sequence ? "sequence " + std::to_string(*s.sequence) : std::string("no sequence (not a palvold result)");
  first += "   calibration " + (s.calibration_id ? hex32(*s.calibration_id) : std::string("unknown"));
  std::string second = s.time_utc.empty() ? std::string("time unknown") : s.time_utc;
  if (!s.source.empty()) second += "   " + s.source;
  return {first, second};
}

int header_height(std::size_t lines) { return kMargin / 2 + static_cast<int>(lines + 3) * kLineHeight; }

// A canvas for a body of `body_w` x `body_h` with the header drawn and the stamp's chunks set;
// `right` and `bottom` pixels beside and under the body for bars.
png::Image canvas(int body_w, int body_h, int right, int bottom, std::string_view picture, std::string_view title,
                  std::span<const std::string> lines, const Stamp& stamp) {
  const std::vector<std::string> stamp_text = stamp_lines(stamp);
  int w = kMargin + body_w + right;
  w = std::max(w, kMargin * 2 + text_width(title));
  for (const auto& l : lines) w = std::max(w, kMargin * 2 + text_width(l));
  for (const auto& l : stamp_text) w = std::max(w, kMargin * 2 + text_width(l));
  const int top = header_height(lines.size());
  png::Image img = blank(w, top + body_h + bottom + kMargin);
  int y = kMargin / 2;
  text(img, kMargin, y, title, kWhite);
  for (const auto& l : lines) text(img, kMargin, y += kLineHeight, l, kWhite);
  for (const auto& l : stamp_text) text(img, kMargin, y += kLineHeight, l, {200, 200, 200});
  img.text.emplace_back(kKeyPicture, std::string(picture));
  if (stamp.sequence) img.text.emplace_back(kKeySequence, std::to_string(*stamp.sequence));
  if (!stamp.time_utc.empty()) img.text.emplace_back(kKeyTimeUtc, stamp.time_utc);
  if (stamp.calibration_id) img.text.emplace_back(kKeyCalibrationId, hex32(*stamp.calibration_id));
  if (!stamp.source.empty()) img.text.emplace_back(kKeySource, stamp.source);
  return img;
}

// The colour scale from lo_mm to hi_mm (whole decimetres, hi > lo).
struct Scale {
  int lo_mm = 0, hi_mm = 100;
  [[nodiscard]] int level(double mm) const {
    return static_cast<int>(std::clamp(std::lround((mm - lo_mm) / (hi_mm - lo_mm) * 255.0), 0L, 255L));
  }
};

Scale rounded_out(int min_mm, int max_mm) {
  Scale s{(min_mm / 100) * 100, ((max_mm + 99) / 100) * 100};
  if (s.hi_mm <= s.lo_mm) s.hi_mm = s.lo_mm + 100;
  return s;
}

// The colour bar at `l` (colour_map(k) on row bar_y + k), ticks (left of it) every 0.1, 0.2,
// 0.25, 0.5, 1, 2 or 5 m (at most six intervals) labelled in metres (right of it), a caption
// above and "no data" below.
void colour_bar(png::Image& img, const Layout& l, const Scale& s, std::string_view caption) {
  text(img, l.bar_x, l.bar_y - kLineHeight, caption, kWhite);
  for (int k = 0; k < Layout::kBarHeight; ++k)
    fill(img, l.bar_x, l.bar_y + k, l.bar_x + Layout::kBarWidth, l.bar_y + k + 1, colour_map(k));
  int step = 5000;
  for (const int candidate : {100, 200, 250, 500, 1000, 2000, 5000})
    if ((s.hi_mm - s.lo_mm) / candidate <= 6) {
      step = candidate;
      break;
    }
  for (int v = (s.lo_mm + step - 1) / step * step; v <= s.hi_mm; v += step) {
    const int y = l.bar_y + s.level(v);
    fill(img, l.bar_x - 6, y, l.bar_x, y + 1, kWhite);  // left of the bar: on the right it reads as a minus
    text(img, l.bar_x + Layout::kBarWidth + 8, y - kGlyphHeight * kScale / 2 + 2, metres(v / 1000.0), kWhite);
  }
  const int y = l.bar_y + Layout::kBarHeight + 8;
  fill(img, l.bar_x, y, l.bar_x + Layout::kBarWidth, y + 14, kNoData);
  fill(img, l.bar_x - 1, y - 1, l.bar_x + Layout::kBarWidth + 1, y, {120, 120, 120});
  text(img, l.bar_x + Layout::kBarWidth + 8, y, "no data", kWhite);
  img.text.emplace_back(kKeyColourMin, metres(s.lo_mm / 1000.0, "%.3f"));
  img.text.emplace_back(kKeyColourMax, metres(s.hi_mm / 1000.0, "%.3f"));
}

// Rows the colour bar needs under the header: caption, bar, "no data".
constexpr int kBarBlockHeight = kLineHeight + 6 + Layout::kBarHeight + 8 + kLineHeight;

}  // namespace

Rgb8 colour_map(int level) { return kTurbo[static_cast<std::size_t>(std::clamp(level, 0, 255))]; }

Layout picture_layout(int body_width, std::size_t lines) {
  Layout l;
  l.body_x = kMargin;
  l.body_y = header_height(lines);
  l.bar_x = l.body_x + body_width + 16;
  l.bar_y = l.body_y + kLineHeight + 6;
  return l;
}

png::Image depth_picture(std::span<const std::uint16_t> depth, int width, int height, std::string_view title,
                         const Stamp& stamp) {
  int lo = 65535, hi = 0;
  for (const std::uint16_t d : depth)
    if (d > 0) lo = std::min<int>(lo, d), hi = std::max<int>(hi, d);
  const Scale s = hi > 0 ? rounded_out(lo, hi) : Scale{};
  const Layout l = picture_layout(width, 0);
  png::Image img = canvas(width, std::max(height, kBarBlockHeight), kRightWidth, 0, "depth", title, {}, stamp);
  for (int y = 0; y < height; ++y)
    for (int x = 0; x < width; ++x) {
      const std::uint16_t d = depth[static_cast<std::size_t>(y) * width + x];
      fill(img, l.body_x + x, l.body_y + y, l.body_x + x + 1, l.body_y + y + 1, d ? colour_map(s.level(d)) : kNoData);
    }
  colour_bar(img, l, s, "depth");
  return img;
}

int top_view_pixels_per_cell(int cells_wide, int cells_high) { return std::max(1, 480 / std::max({1, cells_wide, cells_high})); }

png::Image top_view_picture(const TopView& v, std::string_view title, const Stamp& stamp) {
  const ImageView<const float>& hm = v.heights;
  const int ppc = top_view_pixels_per_cell(hm.width, hm.height);
  const int map_w = hm.width * ppc, map_h = hm.height * ppc;
  int top_mm = 0;
  for (int y = 0; y < hm.height; ++y)
    for (int x = 0; x < hm.width; ++x)
      if (!std::isnan(hm.at(x, y)))
        top_mm = std::max(top_mm, static_cast<int>(std::lround((hm.at(x, y) - v.deck_height_m) * 1e3f)));
  const Scale s = rounded_out(0, top_mm);
  const Layout l = picture_layout(map_w, v.lines.size());
  constexpr int kScaleBarBand = 2 * kLineHeight;
  png::Image img = canvas(map_w, std::max(map_h, kBarBlockHeight), kRightWidth, kScaleBarBand, "top-view", title, v.lines, stamp);
  for (int y = 0; y < hm.height; ++y)
    for (int x = 0; x < hm.width; ++x) {
      const float h = hm.at(x, y);
      const Rgb8 c = std::isnan(h) ? kNoData : colour_map(s.level((h - v.deck_height_m) * 1e3));
      fill(img, l.body_x + x * ppc, l.body_y + y * ppc, l.body_x + (x + 1) * ppc, l.body_y + (y + 1) * ppc, c);
    }
  colour_bar(img, l, s, "height");
  // The scale bar: the longest of 0.1, 0.2, 0.5, 1 and 2 m within a third of the map's width.
  const double m_per_px = static_cast<double>(v.cell_m) / ppc;
  double bar_m = 0.1;
  for (const double candidate : {0.2, 0.5, 1.0, 2.0})
    if (candidate / m_per_px <= map_w / 3.0) bar_m = candidate;
  const int bar_px = static_cast<int>(std::lround(bar_m / m_per_px));
  const int sy = l.body_y + std::max(map_h, kBarBlockHeight) + kLineHeight / 2;
  fill(img, l.body_x, sy, l.body_x + bar_px, sy + 6, kWhite);
  fill(img, l.body_x, sy - 4, l.body_x + 2, sy + 10, kWhite);
  fill(img, l.body_x + bar_px - 2, sy - 4, l.body_x + bar_px, sy + 10, kWhite);
  text(img, l.body_x + bar_px + 8, sy - 4, metres(bar_m, bar_m < 1 ? "%.1f m" : "%.0f m"), kWhite);
  char value[64];
  std::snprintf(value, sizeof value, "%.6g", m_per_px);
  img.text.emplace_back(kKeyScale, value);
  std::snprintf(value, sizeof value, "%d,%d", l.body_x, l.body_y);
  img.text.emplace_back(kKeyGridCorner, value);
  const Eigen::Vector2f corner_px(static_cast<float>(l.body_x), static_cast<float>(l.body_y));
  auto to_px = [&](const Eigen::Vector2f& p) -> Eigen::Vector2f {
    return corner_px + (p - v.origin) / v.cell_m * static_cast<float>(ppc);
  };
  for (const Outline& o : v.outlines) {
    const Eigen::Vector2f ax(std::cos(o.yaw_rad), std::sin(o.yaw_rad)), ay(-ax.y(), ax.x());
    Eigen::Vector2f corner[4];
    for (int k = 0; k < 4; ++k) {
      const float sx = (k == 0 || k == 3) ? -0.5f : 0.5f, sy_ = k < 2 ? -0.5f : 0.5f;
      corner[k] = to_px(o.center + ax * sx * o.length_m + ay * sy_ * o.width_m);
    }
    for (int k = 0; k < 4; ++k) line(img, corner[k], corner[(k + 1) % 4], o.colour);
    if (!o.labelled) continue;
    char label[64];
    std::snprintf(label, sizeof label, "L %ld x W %ld mm", std::lround(o.length_m * 1e3f), std::lround(o.width_m * 1e3f));
    float top = corner[0].y();
    for (const auto& c : corner) top = std::min(top, c.y());
    const Eigen::Vector2f c = to_px(o.center);
    const int tx = std::clamp(static_cast<int>(c.x()) - text_width(label) / 2, l.body_x,
                              std::max(l.body_x, l.body_x + map_w - text_width(label)));
    const int ty =
        std::clamp(static_cast<int>(top) - 6 - kGlyphHeight * kScale, l.body_y, l.body_y + std::max(0, map_h - kLineHeight));
    shadowed_text(img, tx, ty, label, o.colour);
  }
  return img;
}

Result<png::Image> stamped(const png::Image& body, std::string_view picture, std::string_view title, const Stamp& stamp) {
  if (body.channels != 3 || body.depth != 8 || body.data.size() != body.row_bytes() * static_cast<std::size_t>(body.height))
    return fail(std::string(picture) + " picture: expected an 8-bit RGB image, got " + std::to_string(body.depth) + "-bit with " +
                std::to_string(body.channels) + " channels");
  png::Image img = canvas(body.width, body.height, kMargin, 0, picture, title, {}, stamp);
  const int top = header_height(0);
  for (int y = 0; y < body.height; ++y)
    std::copy_n(body.data.data() + static_cast<std::size_t>(y) * body.row_bytes(), body.row_bytes(),
                img.data.data() + (static_cast<std::size_t>(top + y) * img.width + kMargin) * 3);
  return img;
}

}  // namespace palvol::report
