// The PNG codec (hal/capture/png.cpp) and the capture reader's image checks: the input is a PNG
// file. png::read must refuse it with a message or decode it to a packed image within 16384 x
// 16384 that encodes and decodes back to the same pixels. Then read_capture reads it as the depth
// image of a one-camera capture whose manifest states the size in the file's header: a refusal
// names the image, an accepted depth image has width x height pixels.
#include "fuzz_support.hpp"

#include "palvol/hal/capture.hpp"
#include "palvol/hal/png.hpp"

#include <string>
#include <vector>

namespace {

std::uint32_t big_endian_u32(const std::uint8_t* p) {
  return (std::uint32_t{p[0]} << 24) | (std::uint32_t{p[1]} << 16) | (std::uint32_t{p[2]} << 8) | std::uint32_t{p[3]};
}

std::string manifest(std::uint32_t w, std::uint32_t h) {
  const std::string ws = std::to_string(w), hs = std::to_string(h);
  return R"({"format": "palvol-capture/1", "timestamp_ns": 0, "cameras": [{"name": "top", "technology": "tof", "width": )" + ws +
         R"(, "height": )" + hs + R"(, "fx": 100, "fy": 100, "cx": 10, "cy": 10, "depth": "top.depth.png",)" +
         R"( "camera_to_world": [1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1]}]})";
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  using palvol::fuzz::check;
  namespace png = palvol::png;
  const auto& dir = palvol::fuzz::scratch_dir("png");
  const auto path = dir / "top.depth.png";
  palvol::fuzz::write_file(path, palvol::fuzz::as_text(data, size));

  auto image = png::read(path);
  if (!image) {
    check(!image.error().message.empty(), "a refusal has a message");
  } else {
    const png::Image& m = *image;
    check(m.width >= 1 && m.width <= 16384 && m.height >= 1 && m.height <= 16384, "the size is within 1 to 16384",
          std::to_string(m.width) + "x" + std::to_string(m.height));
    check(m.channels >= 1 && m.channels <= 4 && (m.depth == 8 || m.depth == 16), "1 to 4 channels of 8 or 16 bits");
    check(m.data.size() == m.row_bytes() * static_cast<std::size_t>(m.height), "the rows are packed");
    std::vector<unsigned char> encoded;
    check(png::encode(m, encoded).has_value(), "a decoded image encodes");
    const auto again_path = dir / "again.png";
    palvol::fuzz::write_file(again_path, palvol::fuzz::as_text(encoded.data(), encoded.size()));
    auto again = png::read(again_path);
    check(again.has_value(), "an encoded image decodes", again ? "" : again.error().message);
    check(again->width == m.width && again->height == m.height && again->channels == m.channels && again->depth == m.depth &&
              again->data == m.data,
          "an image encodes and decodes to the same pixels");
  }

  // As a capture's depth image, the manifest agreeing with the header's size (when it can).
  if (size < 24) return 0;
  const std::uint32_t w = big_endian_u32(data + 16), h = big_endian_u32(data + 20);
  if (w < 1 || w > 16384 || h < 1 || h > 16384) return 0;
  palvol::fuzz::write_file(dir / "capture.json", manifest(w, h));
  auto capture = palvol::read_capture(dir);
  if (!capture) {
    palvol::fuzz::check_refusal(capture.error().message, path.string());
    return 0;
  }
  check(image.has_value() && image->depth == 16 && image->channels == 1, "only a 16-bit grey PNG is a depth image");
  check(capture->cameras.size() == 1 && capture->cameras[0].depth.size() == std::size_t{w} * h,
        "the depth image has w x h pixels");
  return 0;
}
