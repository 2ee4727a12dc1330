// The capture reader (docs/capture-format.md): the input is capture.json, in a directory that
// also holds the PNGs of the fuzz_png seed corpus (a small simulated capture's images), so a
// manifest can name real images. Checked: a refusal names the capture; read_capture_manifest
// accepts whatever read_capture does; an accepted capture has 1 to 64 uniquely named cameras,
// each image width x height pixels within 16384 x 16384, and write_capture writes it back to a
// capture that reads to the same cameras, pixels and truth.
#include "fuzz_support.hpp"

#include "palvol/hal/capture.hpp"

#include <algorithm>
#include <set>
#include <string>

namespace {

const std::filesystem::path& capture_dir() {
  static const std::filesystem::path dir = [] {
    const auto d = palvol::fuzz::scratch_dir("capture") / "in";
    std::filesystem::create_directories(d);
    const auto images = std::filesystem::path(PALVOL_SOURCE_DIR) / "tests" / "fuzz" / "corpus" / "fuzz_png";
    for (const auto& e : std::filesystem::directory_iterator(images))
      if (e.path().extension() == ".png") std::filesystem::copy_file(e.path(), d / e.path().filename());
    return d;
  }();
  return dir;
}

bool same_model(const palvol::CameraModel& a, const palvol::CameraModel& b) {
  return a.name == b.name && a.technology == b.technology && a.intrinsics.width == b.intrinsics.width &&
         a.intrinsics.height == b.intrinsics.height && a.intrinsics.fx == b.intrinsics.fx && a.intrinsics.fy == b.intrinsics.fy &&
         a.intrinsics.cx == b.intrinsics.cx && a.intrinsics.cy == b.intrinsics.cy &&
         a.camera_to_world.matrix() == b.camera_to_world.matrix() && a.has_color == b.has_color &&
         a.has_intensity == b.has_intensity;
}

bool same_colour(const std::vector<palvol::Rgb8>& a, const std::vector<palvol::Rgb8>& b) {
  return a.size() == b.size() && std::equal(a.begin(), a.end(), b.begin(), [](const palvol::Rgb8& x, const palvol::Rgb8& y) {
           return x.r == y.r && x.g == y.g && x.b == y.b;
         });
}

bool same_truth(const std::optional<palvol::Truth>& a, const std::optional<palvol::Truth>& b) {
  if (a.has_value() != b.has_value()) return false;
  if (!a) return true;
  return a->volume_m3 == b->volume_m3 && a->length_mm == b->length_mm && a->width_mm == b->width_mm &&
         a->height_mm == b->height_mm && a->boxes.size() == b->boxes.size() && a->expect_valid == b->expect_valid &&
         a->expect_reasons == b->expect_reasons && a->arch_class == b->arch_class && a->scene == b->scene &&
         a->description == b->description;
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  using palvol::fuzz::check;
  const auto& dir = capture_dir();
  palvol::fuzz::write_file(dir / "capture.json", palvol::fuzz::as_text(data, size));
  auto capture = palvol::read_capture(dir);
  auto manifest = palvol::read_capture_manifest(dir);
  if (!capture) {
    palvol::fuzz::check_refusal(capture.error().message, dir.string());
    if (!manifest) palvol::fuzz::check_refusal(manifest.error().message, dir.string());
    return 0;
  }
  check(manifest.has_value(), "a manifest read_capture accepts is accepted alone", manifest ? "" : manifest.error().message);
  check(!capture->cameras.empty() && capture->cameras.size() <= 64, "1 to 64 cameras");
  std::set<std::string> names;
  for (const auto& cam : capture->cameras) {
    const auto& k = cam.model.intrinsics;
    check(names.insert(cam.model.name).second, "camera names are unique");
    check(k.width >= 1 && k.width <= 16384 && k.height >= 1 && k.height <= 16384, "image sizes are within 1 to 16384");
    const std::size_t pixels = static_cast<std::size_t>(k.width) * static_cast<std::size_t>(k.height);
    check(cam.depth.size() == pixels, "the depth image has width x height pixels");
    check(cam.color.size() == (cam.model.has_color ? pixels : 0), "a colour image exactly when has_color");
    check(cam.intensity.size() == (cam.model.has_intensity ? pixels : 0), "an intensity image exactly when has_intensity");
  }

  // What the reader accepts the writer writes, and it reads back the same.
  const auto out = palvol::fuzz::scratch_dir("capture") / "out";
  std::filesystem::remove_all(out);
  auto written = palvol::write_capture(*capture, out);
  check(written.has_value(), "an accepted capture can be written", written ? "" : written.error().message);
  auto back = palvol::read_capture(out);
  check(back.has_value(), "a written capture reads back", back ? "" : back.error().message);
  check(back->timestamp_ns == capture->timestamp_ns && back->cameras.size() == capture->cameras.size() &&
            same_truth(back->truth, capture->truth) && back->ground_plane.has_value() == capture->ground_plane.has_value(),
        "a written capture reads back to the same capture");
  for (std::size_t i = 0; i < back->cameras.size(); ++i) {
    const auto &a = capture->cameras[i], &b = back->cameras[i];
    check(same_model(a.model, b.model) && a.depth == b.depth && same_colour(a.color, b.color) && a.intensity == b.intensity &&
              a.timestamp_ns == b.timestamp_ns,
          "a written camera reads back the same", a.model.name);
  }
  return 0;
}
