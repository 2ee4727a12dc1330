// PNG files for captures and reports, through libpng. OpenCV's imgcodecs is not used: its arm64
// package cannot be installed beside the host's (its GDAL dependency conflicts), so the aarch64
// cross build could not link it (docs/building.md); libpng installs beside the host's.
// No OpenCV type appears here either: palvol_capture is linked into palvold, and libopencv_core
// maps LAPACK, BLAS, TBB and X11 libraries that mlockall would keep resident (the daemon has a
// 64 MiB budget). The reports adapt their cv::Mat images (palvol/report/png_mat.hpp).
#pragma once

#include "palvol/base/result.hpp"

#include <cstddef>
#include <cstdint>
#include <filesystem>
#include <string>
#include <utility>
#include <vector>

namespace palvol::png {

// A decoded or to-be-encoded image. Channels are in PNG's order: grey, grey+alpha, RGB, RGBA
// (not OpenCV's BGR; capture pixels are Rgb8 already, and callers holding BGR convert).
struct Image {
  int width = 0, height = 0;
  int channels = 0;  // 1 to 4
  int depth = 8;     // bits per sample: 8 or 16
  // Row-major, channels interleaved, rows packed (no padding); 16-bit samples in native byte
  // order (PNG stores them big-endian; read/encode swap).
  std::vector<std::uint8_t> data;
  // tEXt chunks (key, value), Latin-1, keys of 1 to 79 printable characters: written before the
  // pixels, read from before and after them (chunks with other keys are skipped).
  std::vector<std::pair<std::string, std::string>> text;

  [[nodiscard]] std::size_t bytes_per_pixel() const {
    return static_cast<std::size_t>(channels) * static_cast<std::size_t>(depth / 8);
  }
  [[nodiscard]] std::size_t row_bytes() const { return static_cast<std::size_t>(width) * bytes_per_pixel(); }
  [[nodiscard]] bool empty() const { return width <= 0 || height <= 0 || data.empty(); }
};

// Decodes as stored: 8/16-bit grey -> 1 channel, grey+alpha -> 2, RGB -> 3, RGBA -> 4, at the
// file's depth; palette images expand to RGB(A), bit depths below 8 to 8. Refused before any
// pixel is allocated: a width or height above 16384, and a header declaring more rows than the
// file's bytes can inflate to (deflate expands at most 1032-fold).
[[nodiscard]] Result<Image> read(const std::filesystem::path& path);

// Encodes an 8- or 16-bit image of 1 to 4 channels, at most 16384 x 16384, whose data holds
// exactly height * row_bytes() bytes into `out` (replacing its contents).
[[nodiscard]] Result<> encode(const Image& image, std::vector<unsigned char>& out);

// encode() and a plain write (reports; captures go through write_file_atomic).
[[nodiscard]] Result<> write(const std::filesystem::path& path, const Image& image);

}  // namespace palvol::png
