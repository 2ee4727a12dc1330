// `palvol measure --report OUTDIR`: pictures a person can check a measurement by (like the
// paper's Fig. 21): each camera's depth and segmentation, and the fused top view with the
// measured outline. OpenCV draws; this is a tool path, not the real-time one.
#include "palvol/report/measurement_report.hpp"

#include "palvol/report/png_mat.hpp"

#include <opencv2/imgproc.hpp>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <string>
#include <utility>
#include <vector>

namespace palvol::report {

namespace {

cv::Mat depth_colour(const CameraCapture& c) {
  const int w = c.model.intrinsics.width, h = c.model.intrinsics.height;
  cv::Mat d(h, w, CV_16UC1, const_cast<std::uint16_t*>(c.depth.data()));
  double lo = 0, hi = 0;
  cv::minMaxLoc(d, &lo, &hi, nullptr, nullptr, d > 0);
  cv::Mat scaled;
  d.convertTo(scaled, CV_8UC1, 255.0 / std::max(1.0, hi - lo), -lo * 255.0 / std::max(1.0, hi - lo));
  cv::Mat out;
  cv::applyColorMap(scaled, out, cv::COLORMAP_TURBO);
  out.setTo(cv::Scalar(0, 0, 0), d == 0);
  return out;
}

cv::Mat segmentation(ImageView<const PixelLabel> labels) {
  const int w = labels.width, h = labels.height;
  // BGR per label: no data, ground, outside, pallet, reflection, clutter, load.
  const cv::Vec3b colours[] = {{0, 0, 0}, {90, 90, 90}, {60, 40, 40}, {40, 40, 200}, {200, 0, 200}, {0, 200, 255}, {60, 200, 60}};
  cv::Mat out(h, w, CV_8UC3);
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x) out.at<cv::Vec3b>(y, x) = colours[static_cast<int>(labels.at(x, y))];
  return out;
}

void legend(cv::Mat& img, const std::vector<std::pair<std::string, cv::Scalar>>& items) {
  int y = 14;
  for (const auto& [text, colour] : items) {
    cv::rectangle(img, {4, y - 9}, {14, y + 1}, colour, cv::FILLED);
    cv::putText(img, text, {18, y}, cv::FONT_HERSHEY_SIMPLEX, 0.4, {255, 255, 255}, 1, cv::LINE_AA);
    y += 14;
  }
}

}  // namespace

Result<> write_measurement_report(const std::filesystem::path& dir, const Capture& capture, const Pipeline& pipeline,
                                  const Measurement& m) {
  std::error_code ec;
  std::filesystem::create_directories(dir, ec);
  if (ec) return fail(dir.string() + ": cannot create: " + ec.message());
  try {
    for (std::size_t i = 0; i < capture.cameras.size(); ++i) {
      const auto& c = capture.cameras[i];
      if (!write_png(dir / (c.model.name + ".depth.png"), depth_colour(c)))
        return fail((dir / (c.model.name + ".depth.png")).string() + ": cannot write");
      cv::Mat seg = segmentation(pipeline.labels(static_cast<int>(i)));
      if (seg.cols >= 320)
        legend(seg, {{"ground", {90, 90, 90}},
                     {"outside working volume", {60, 40, 40}},
                     {"pallet", {40, 40, 200}},
                     {"reflection", {200, 0, 200}},
                     {"other cluster", {0, 200, 255}},
                     {"load", {60, 200, 60}}});
      if (!write_png(dir / (c.model.name + ".segmentation.png"), seg))
        return fail((dir / (c.model.name + ".segmentation.png")).string() + ": cannot write");
    }
    // Top view: the fused height map (metres above the deck, colour) with the measured rectangle
    // (white) and, when the capture has it, the true boxes (thin grey).
    const ImageView<const float> hm = pipeline.height_map();
    const float cell = pipeline.config().heightmap_cell_m;
    const Eigen::Vector2f origin = pipeline.grid_origin();
    constexpr int kScale = 2;
    cv::Mat top(hm.height * kScale, hm.width * kScale, CV_8UC3, cv::Scalar(30, 30, 30));
    float hmax = m.deck_height_m + 0.01f;
    for (int y = 0; y < hm.height; ++y)
      for (int x = 0; x < hm.width; ++x)
        if (hm.at(x, y) == hm.at(x, y)) hmax = std::max(hmax, hm.at(x, y));
    cv::Mat grey(hm.height, hm.width, CV_8UC1, cv::Scalar(0));
    cv::Mat valid(hm.height, hm.width, CV_8UC1, cv::Scalar(0));
    for (int y = 0; y < hm.height; ++y)
      for (int x = 0; x < hm.width; ++x) {
        const float v = hm.at(x, y);
        if (!(v == v)) continue;
        grey.at<std::uint8_t>(y, x) =
            static_cast<std::uint8_t>(std::clamp((v - m.deck_height_m) / (hmax - m.deck_height_m), 0.0f, 1.0f) * 255.0f);
        valid.at<std::uint8_t>(y, x) = 255;
      }
    cv::Mat coloured;
    cv::applyColorMap(grey, coloured, cv::COLORMAP_VIRIDIS);
    coloured.setTo(cv::Scalar(30, 30, 30), valid == 0);
    cv::resize(coloured, top, top.size(), 0, 0, cv::INTER_NEAREST);
    auto to_px = [&](float x, float y) {
      return cv::Point2f((x - origin.x()) / cell * kScale, (y - origin.y()) / cell * kScale);
    };
    if (capture.truth) {
      for (const auto& b : capture.truth->boxes) {
        const double a = b.yaw_deg * M_PI / 180.0;
        const Eigen::Vector2d ax(std::cos(a), std::sin(a)), ay(-std::sin(a), std::cos(a));
        std::vector<cv::Point> poly;
        for (int k = 0; k < 4; ++k) {
          const double sx = (k == 0 || k == 3) ? -0.5 : 0.5, sy = k < 2 ? -0.5 : 0.5;
          const Eigen::Vector2d p = b.center.head<2>() + ax * sx * b.size.x() + ay * sy * b.size.y();
          poly.push_back(to_px(static_cast<float>(p.x()), static_cast<float>(p.y())));
        }
        cv::polylines(top, poly, true, {160, 160, 160}, 1, cv::LINE_AA);
      }
    }
    const MethodResult& r = m.result(m.best);
    if (r.computed) {
      const Eigen::Vector2f ax(std::cos(r.dims.yaw_rad), std::sin(r.dims.yaw_rad)), ay(-ax.y(), ax.x());
      std::vector<cv::Point> poly;
      for (int k = 0; k < 4; ++k) {
        const float sx = (k == 0 || k == 3) ? -0.5f : 0.5f, sy = k < 2 ? -0.5f : 0.5f;
        const Eigen::Vector2f p = r.dims.center + ax * sx * r.dims.length_m + ay * sy * r.dims.width_m;
        poly.push_back(to_px(p.x(), p.y()));
      }
      cv::polylines(top, poly, true, {255, 255, 255}, 2, cv::LINE_AA);
      char text[160];
      std::snprintf(text, sizeof text, "%s: %.4f m3, %.0f x %.0f x %.0f mm", method_name(m.best), r.volume_m3,
                    r.dims.length_m * 1e3, r.dims.width_m * 1e3, r.dims.height_m * 1e3);
      cv::putText(top, text, {8, 20}, cv::FONT_HERSHEY_SIMPLEX, 0.55, {255, 255, 255}, 1, cv::LINE_AA);
      if (capture.truth) {
        std::snprintf(text, sizeof text, "truth: %.4f m3, %.0f x %.0f x %.0f mm", capture.truth->volume_m3,
                      capture.truth->length_mm, capture.truth->width_mm, capture.truth->height_mm);
        cv::putText(top, text, {8, 42}, cv::FONT_HERSHEY_SIMPLEX, 0.55, {200, 200, 200}, 1, cv::LINE_AA);
      }
    }
    if (!write_png(dir / "top-view.png", top)) return fail((dir / "top-view.png").string() + ": cannot write");
  } catch (const cv::Exception& e) {
    return fail(dir.string() + ": report: " + e.what());
  }
  return {};
}

}  // namespace palvol::report
