// The reports draw with OpenCV; palvol::png (hal) knows no OpenCV types so that palvold does not
// map libopencv_core. This adapts the reports' cv::Mat images to png::Image.
#pragma once

#include "palvol/base/result.hpp"
#include "palvol/hal/png.hpp"

#include <opencv2/core.hpp>

#include <filesystem>

namespace palvol::report {

// A CV_8U or CV_16U Mat of 1 to 4 channels (OpenCV order: BGR / BGRA) as a png::Image (grey,
// grey+alpha, RGB, RGBA). Any other type is an error naming it.
[[nodiscard]] Result<png::Image> to_png_image(const cv::Mat& image);

// to_png_image() and png::write().
[[nodiscard]] Result<> write_png(const std::filesystem::path& path, const cv::Mat& image);

}  // namespace palvol::report
