// The fused cloud of `palvol calibrate check --report`: each camera's points in its colour, the
// topmost (top view) or frontmost (side view) point per pixel. OpenCV draws; tool path.
#include "palvol/report/fused_views.hpp"

#include "palvol/report/png_mat.hpp"

#include "opencv_boundary.hpp"

#include <opencv2/imgproc.hpp>

#include <string_view>
#include <system_error>

namespace palvol::report {

namespace {

Result<> write_stamped(const std::filesystem::path& file, const cv::Mat& view, std::string_view picture, std::string_view title,
                       const Stamp& stamp) {
  PALVOL_TRY(body, to_png_image(view));
  PALVOL_TRY(img, stamped(body, picture, title, stamp));
  return png::write(file, img);
}

Result<> fused_views(const std::filesystem::path& dir, std::span<const CameraCloud> clouds, const Stamp& stamp) {
  constexpr double kPx = 0.004, kX0 = -1.2, kY0 = -1.0, kW = 2.4, kH = 2.0;
  const int w = static_cast<int>(kW / kPx), h = static_cast<int>(kH / kPx);
  cv::Mat top(h, w, CV_8UC3, cv::Scalar(25, 25, 25)), side(h, w, CV_8UC3, cv::Scalar(25, 25, 25));
  cv::Mat top_z(h, w, CV_32F, cv::Scalar(-1e9f)), side_y(h, w, CV_32F, cv::Scalar(1e9f));
  const cv::Vec3b colours[] = {{60, 60, 230}, {230, 140, 40}, {60, 210, 60}, {200, 60, 200}, {40, 200, 230}};
  for (std::size_t c = 0; c < clouds.size(); ++c) {
    const cv::Vec3b col = colours[c % 5];
    for (const auto& p : clouds[c].points) {
      const Eigen::Vector3d q = clouds[c].camera_to_world * p.cast<double>();
      const int tx = static_cast<int>((q.x() - kX0) / kPx), ty = static_cast<int>((kY0 + kH - q.y()) / kPx);
      if (tx >= 0 && ty >= 0 && tx < w && ty < h && q.z() > top_z.at<float>(ty, tx)) {
        top_z.at<float>(ty, tx) = static_cast<float>(q.z());
        top.at<cv::Vec3b>(ty, tx) = col;
      }
      const int sz = static_cast<int>((kH - 0.1 - q.z()) / kPx);
      if (tx >= 0 && sz >= 0 && tx < w && sz < h && q.y() < side_y.at<float>(sz, tx)) {
        side_y.at<float>(sz, tx) = static_cast<float>(q.y());
        side.at<cv::Vec3b>(sz, tx) = col;
      }
    }
  }
  for (std::size_t c = 0; c < clouds.size(); ++c) {
    const int y = 16 + 16 * static_cast<int>(c);
    for (cv::Mat* m : {&top, &side}) {
      cv::rectangle(*m, {6, y - 10}, {16, y}, cv::Scalar(colours[c % 5]), cv::FILLED);
      cv::putText(*m, clouds[c].name, {22, y}, cv::FONT_HERSHEY_SIMPLEX, 0.45, {255, 255, 255}, 1, cv::LINE_AA);
    }
  }
  PALVOL_CHECK(write_stamped(dir / "fused-top.png", top, "fused-top", "all cameras from above (x right, y up)", stamp));
  return write_stamped(dir / "fused-side.png", side, "fused-side", "all cameras from the side (x right, z up)", stamp);
}

}  // namespace

Result<> write_fused_views(const std::filesystem::path& dir, std::span<const CameraCloud> clouds, const Stamp& stamp) {
  std::error_code ec;
  std::filesystem::create_directories(dir, ec);
  if (ec) return fail(dir.string() + ": " + ec.message());
  return drawn(dir, [&] { return fused_views(dir, clouds, stamp); });
}

}  // namespace palvol::report
