#include "palvol/report/png_mat.hpp"

#include <cstdint>
#include <cstring>
#include <string>
#include <utility>

namespace palvol::report {

namespace {

// Swaps the first and third sample of every pixel: BGR(A) <-> RGB(A).
template <typename Sample>
void swap_red_blue(std::uint8_t* row, int width, int channels) {
  auto* px = reinterpret_cast<Sample*>(row);
  for (int x = 0; x < width; ++x, px += channels) std::swap(px[0], px[2]);
}

}  // namespace

Result<png::Image> to_png_image(const cv::Mat& image) {
  const int depth = image.depth();
  if (image.empty() || (depth != CV_8U && depth != CV_16U) || image.channels() < 1 || image.channels() > 4 || image.dims != 2)
    return fail("PNG report image: expected an 8- or 16-bit image of 1 to 4 channels, got OpenCV type " +
                cv::typeToString(image.type()) + (image.empty() ? " (empty)" : ""));
  png::Image out{image.cols, image.rows, image.channels(), depth == CV_16U ? 16 : 8, {}, {}};
  const std::size_t row_bytes = out.row_bytes();
  out.data.resize(row_bytes * static_cast<std::size_t>(out.height));
  for (int y = 0; y < image.rows; ++y) {
    std::uint8_t* dst = out.data.data() + row_bytes * static_cast<std::size_t>(y);
    std::memcpy(dst, image.ptr(y), row_bytes);  // a Mat row may be padded; Image rows are packed
    if (out.channels >= 3) {
      if (out.depth == 16)
        swap_red_blue<std::uint16_t>(dst, out.width, out.channels);
      else
        swap_red_blue<std::uint8_t>(dst, out.width, out.channels);
    }
  }
  return out;
}

Result<> write_png(const std::filesystem::path& path, const cv::Mat& image) {
  auto converted = to_png_image(image);
  if (!converted) return fail(path.string() + ": " + converted.error().message);
  return png::write(path, *converted);
}

}  // namespace palvol::report
