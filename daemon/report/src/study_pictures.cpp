// Pictures of `palvol study`: per-pixel maps like the paper's Fig. 5 and Fig. 10 (σ from black to
// white), each with a scale bar, and the curves of Figs. 4 and 6 as SVG. OpenCV draws; tool path.
#include "palvol/report/study_pictures.hpp"

#include "palvol/base/numeric.hpp"
#include "palvol/report/png_mat.hpp"

#include "opencv_boundary.hpp"

#include <opencv2/imgproc.hpp>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <map>
#include <span>
#include <string>
#include <vector>

namespace palvol::report {

using study::Interference;
using study::Precision;
using study::SweepPoint;

namespace {

const cv::Vec3b kNoData{96, 32, 0};  // dark blue (BGR): no data, so it is not read as "low σ"

// The q-quantile of the pixels with a value (1 when none has).
double percentile(std::vector<float> v, double q) {
  std::erase_if(v, [](float x) { return std::isnan(x); });
  if (v.empty()) return 1.0;
  return quantile_inplace(std::span<float>(v), q);
}

enum class Palette { Grey, Turbo, Diverging };

cv::Vec3b colour(Palette pal, double t) {  // t in [0, 1]
  t = std::clamp(t, 0.0, 1.0);
  const auto c = static_cast<std::uint8_t>(std::lround(t * 255.0));
  if (pal == Palette::Grey) return {c, c, c};
  if (pal == Palette::Diverging) {  // blue (less) - white - red (more)
    const double s = std::abs(2.0 * t - 1.0);
    const auto f = static_cast<std::uint8_t>(std::lround((1.0 - s) * 255.0));
    return t < 0.5 ? cv::Vec3b{255, f, f} : cv::Vec3b{f, f, 255};
  }
  cv::Mat one(1, 1, CV_8UC1, cv::Scalar(c)), out;
  cv::applyColorMap(one, out, cv::COLORMAP_TURBO);
  return out.at<cv::Vec3b>(0, 0);
}

// The map, enlarged to at least 480 px wide (nearest neighbour: pixels stay pixels), with a
// title on top and a scale bar underneath.
cv::Mat map_image(const std::vector<float>& values, int w, int h, double lo, double hi, Palette pal, const std::string& title,
                  const std::string& unit, const std::vector<std::uint8_t>* outline = nullptr) {
  const int s = std::max(1, (480 + w - 1) / w);
  cv::Mat img(h, w, CV_8UC3);
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x) {
      const float v = values[static_cast<std::size_t>(y) * w + x];
      img.at<cv::Vec3b>(y, x) = std::isnan(v) ? kNoData : colour(pal, (v - lo) / std::max(1e-9, hi - lo));
    }
  cv::Mat big;
  cv::resize(img, big, cv::Size(w * s, h * s), 0, 0, cv::INTER_NEAREST);
  if (outline) {  // affected blocks: their boundary in green
    cv::Mat mask(h, w, CV_8UC1);
    for (std::size_t i = 0; i < outline->size(); ++i) mask.data[i] = (*outline)[i] ? 255 : 0;
    cv::Mat mbig;
    cv::resize(mask, mbig, big.size(), 0, 0, cv::INTER_NEAREST);
    std::vector<std::vector<cv::Point>> contours;
    cv::findContours(mbig, contours, cv::RETR_EXTERNAL, cv::CHAIN_APPROX_SIMPLE);
    cv::drawContours(big, contours, -1, cv::Scalar(0, 200, 0), 2);
  }
  const int top = 26, bottom = 62;
  cv::Mat out(big.rows + top + bottom, big.cols, CV_8UC3, cv::Scalar(30, 30, 30));
  big.copyTo(out(cv::Rect(0, top, big.cols, big.rows)));
  cv::putText(out, title, {6, 18}, cv::FONT_HERSHEY_SIMPLEX, 0.5, {255, 255, 255}, 1, cv::LINE_AA);
  // Scale bar: the palette from lo to hi with three labelled ticks.
  const int x0 = 10, x1 = out.cols - 10, y0 = big.rows + top + 8;
  for (int x = x0; x <= x1; ++x) {
    const cv::Vec3b c = colour(pal, double(x - x0) / (x1 - x0));
    cv::line(out, {x, y0}, {x, y0 + 12}, cv::Scalar(c[0], c[1], c[2]));
  }
  cv::rectangle(out, {x0, y0}, {x1, y0 + 12}, {200, 200, 200}, 1);
  for (int k = 0; k <= 2; ++k) {
    const int x = x0 + (x1 - x0) * k / 2;
    char label[64];
    std::snprintf(label, sizeof label, "%s%.1f %s", k == 2 && pal != Palette::Turbo ? ">= " : "", lo + (hi - lo) * k / 2.0,
                  unit.c_str());
    int base = 0;
    const cv::Size ts = cv::getTextSize(label, cv::FONT_HERSHEY_SIMPLEX, 0.4, 1, &base);
    const int tx = std::clamp(x - ts.width / 2, 2, out.cols - ts.width - 2);
    cv::line(out, {x, y0 + 12}, {x, y0 + 16}, {200, 200, 200});
    cv::putText(out, label, {tx, y0 + 30}, cv::FONT_HERSHEY_SIMPLEX, 0.4, {255, 255, 255}, 1, cv::LINE_AA);
  }
  cv::rectangle(out, {x0, y0 + 36}, {x0 + 10, y0 + 44}, cv::Scalar(kNoData[0], kNoData[1], kNoData[2]), cv::FILLED);
  cv::putText(out, "no data", {x0 + 14, y0 + 44}, cv::FONT_HERSHEY_SIMPLEX, 0.35, {220, 220, 220}, 1, cv::LINE_AA);
  return out;
}

Result<> make_dir(const std::filesystem::path& dir) {
  std::error_code ec;
  std::filesystem::create_directories(dir, ec);
  if (ec) return fail(dir.string() + ": cannot create: " + ec.message());
  return {};
}

Result<> precision_maps(const std::filesystem::path& dir, const Precision& p) {
  PALVOL_CHECK(make_dir(dir));
  const double dlo = percentile(p.mean_mm, 0.01), dhi = percentile(p.mean_mm, 0.99);
  PALVOL_CHECK(write_png(dir / (p.camera + ".depth.png"),
                         map_image(p.mean_mm, p.width, p.height, dlo, std::max(dlo + 1, dhi), Palette::Turbo,
                                   p.camera + ": mean depth, " + std::to_string(p.frames) + " frames", "mm")));
  // σ from black to white as in Fig. 5, saturating at 3 × the median so that the contours come
  // out white without flattening the variability inside the objects.
  const double shi = std::max(0.5, 3.0 * percentile(p.sigma_mm, 0.5));
  PALVOL_CHECK(write_png(dir / (p.camera + ".sigma.png"), map_image(p.sigma_mm, p.width, p.height, 0.0, shi, Palette::Grey,
                                                                    p.camera + ": per-pixel std of depth (precision)", "mm")));
  if (p.has_target) {
    std::vector<float> err(p.mean_mm.size(), kNaN);
    for (std::size_t i = 0; i < err.size(); ++i)
      if (p.analysed[i]) err[i] = p.mean_mm[i] - p.expected_mm[i];
    const double e = std::max({1.0, std::abs(percentile(err, 0.02)), std::abs(percentile(err, 0.98))});
    PALVOL_CHECK(
        write_png(dir / (p.camera + ".error.png"), map_image(err, p.width, p.height, -e, e, Palette::Diverging,
                                                             p.camera + ": mean error against the target (accuracy)", "mm")));
  }
  return {};
}

Result<> interference_maps(const std::filesystem::path& dir, const Interference& r) {
  PALVOL_CHECK(make_dir(dir));
  const int w = r.alone.width, h = r.alone.height;
  const double shi = std::max({0.5, 3.0 * percentile(r.alone.sigma_mm, 0.5), 3.0 * percentile(r.together.sigma_mm, 0.5)});
  PALVOL_CHECK(write_png(dir / "sigma-alone.png", map_image(r.alone.sigma_mm, w, h, 0, shi, Palette::Grey,
                                                            r.alone.camera + " alone: std of depth", "mm")));
  PALVOL_CHECK(
      write_png(dir / "sigma-together.png", map_image(r.together.sigma_mm, w, h, 0, shi, Palette::Grey,
                                                      r.together.camera + " with the other emitter: std of depth", "mm")));
  const double e = std::max({0.5, std::abs(percentile(r.sigma_change_mm, 0.02)), std::abs(percentile(r.sigma_change_mm, 0.98))});
  return write_png(dir / "sigma-change.png",
                   map_image(r.sigma_change_mm, w, h, -e, e, Palette::Diverging,
                             "change of std (together - alone); green: affected blocks", "mm", &r.affected));
}

}  // namespace

Result<> write_precision_maps(const std::filesystem::path& dir, const Precision& p) {
  return drawn(dir, [&] { return precision_maps(dir, p); });
}

Result<> write_interference_maps(const std::filesystem::path& dir, const Interference& r) {
  return drawn(dir, [&] { return interference_maps(dir, r); });
}

Result<> write_sweep_svg(const std::filesystem::path& file, const std::vector<SweepPoint>& points) {
  // Two panels: σ (log scale, Fig. 4) and mean error (Fig. 6) against distance.
  const double W = 460, H = 320, L = 60, T = 30, PW = 360, PH = 240;
  const double xmin = 0.6, xmax = 4.2;
  double emax = 1.0, smax = 10.0, smin = 1.0;
  for (const auto& p : points)
    if (p.seen) {
      emax = std::max(emax, std::abs(p.mean_error_mm));
      smax = std::max(smax, p.sigma_mm);
      smin = std::min(smin, p.sigma_mm);
    }
  const double lsmin = std::floor(std::log10(smin)), lsmax = std::ceil(std::log10(smax));
  emax = std::ceil(emax * 1.2);
  auto px = [&](double x, int panel) { return panel * W + L + (x - xmin) / (xmax - xmin) * PW; };
  auto py_s = [&](double s) { return T + PH - (std::log10(s) - lsmin) / (lsmax - lsmin) * PH; };
  auto py_e = [&](double e) { return T + PH / 2 - e / emax * PH / 2; };
  const std::map<sim::MaterialId, const char*> col = {{sim::MaterialId::Cardboard, "#b07030"},
                                                      {sim::MaterialId::WhitePlastic, "#3080c0"},
                                                      {sim::MaterialId::BlackPlastic, "#202020"},
                                                      {sim::MaterialId::Paper, "#30a040"}};
  std::ofstream f(file);
  if (!f) return fail(file.string() + ": cannot write");
  f << "<svg xmlns='http://www.w3.org/2000/svg' width='" << 2 * W << "' height='" << H + 60
    << "' font-family='sans-serif' font-size='11'>\n<rect width='100%' height='100%' fill='white'/>\n";
  for (int panel = 0; panel < 2; ++panel) {
    f << "<rect x='" << panel * W + L << "' y='" << T << "' width='" << PW << "' height='" << PH
      << "' fill='none' stroke='#888'/>\n";
    f << "<text x='" << panel * W + L << "' y='" << T - 10 << "' font-size='13'>"
      << (panel == 0 ? "precision: mean per-pixel std of depth (mm, log) — Fig. 4" : "accuracy: mean error (mm) — Fig. 6")
      << "</text>\n";
    for (double x = 1; x <= 4; x += 0.5)
      f << "<line x1='" << px(x, panel) << "' x2='" << px(x, panel) << "' y1='" << T + PH << "' y2='" << T + PH + 4
        << "' stroke='#888'/><text x='" << px(x, panel) - 8 << "' y='" << T + PH + 16 << "'>" << x << "</text>\n";
    f << "<text x='" << panel * W + L + PW / 2 - 40 << "' y='" << T + PH + 32 << "'>distance (m)</text>\n";
  }
  for (double l = lsmin; l <= lsmax; l += 1)
    for (int m : {1, 2, 5}) {
      const double s = m * std::pow(10.0, l);
      if (s < std::pow(10.0, lsmin) || s > std::pow(10.0, lsmax)) continue;
      f << "<line x1='" << L << "' x2='" << L + PW << "' y1='" << py_s(s) << "' y2='" << py_s(s) << "' stroke='#eee'/><text x='"
        << L - 36 << "' y='" << py_s(s) + 4 << "'>" << s << "</text>\n";
    }
  for (int k = -2; k <= 2; ++k) {
    const double e = emax * k / 2;
    f << "<line x1='" << W + L << "' x2='" << W + L + PW << "' y1='" << py_e(e) << "' y2='" << py_e(e)
      << "' stroke='#eee'/><text x='" << W + L - 36 << "' y='" << py_e(e) + 4 << "'>" << e << "</text>\n";
  }
  int legend = 0;
  for (const Technology tech : {Technology::StructuredLight, Technology::TimeOfFlight})
    for (const auto& [mat, c] : col) {
      std::string ps, pe;
      for (const auto& p : points)
        if (p.technology == tech && p.material == mat && p.seen) {
          ps += std::to_string(px(p.distance_m, 0)) + "," + std::to_string(py_s(std::max(p.sigma_mm, 1e-3))) + " ";
          pe += std::to_string(px(p.distance_m, 1)) + "," + std::to_string(py_e(p.mean_error_mm)) + " ";
        }
      if (ps.empty()) continue;
      const char* dash = tech == Technology::TimeOfFlight ? " stroke-dasharray='6,3'" : "";
      for (const auto& pts : {ps, pe})
        f << "<polyline points='" << pts << "' fill='none' stroke='" << c << "' stroke-width='2'" << dash << "/>\n";
      const double lx = 10 + 230.0 * (legend % 4), ly = H + 20 + 18.0 * (legend / 4);
      f << "<line x1='" << lx << "' x2='" << lx + 24 << "' y1='" << ly << "' y2='" << ly << "' stroke='" << c
        << "' stroke-width='2'" << dash << "/><text x='" << lx + 30 << "' y='" << ly + 4 << "'>"
        << (tech == Technology::StructuredLight ? "structured light, " : "ToF, ") << sim::material(mat).name << "</text>\n";
      ++legend;
    }
  f << "</svg>\n";
  if (!f) return fail(file.string() + ": cannot write");
  return {};
}

}  // namespace palvol::report
