// The arch file (docs/arch-format.md) from its text: parse_arch is load_arch without the file.
// A refusal names the file; an accepted arch has 1 to kMaxCameras uniquely named cameras with
// the documented image sizes, finite intrinsics, rigid poses and ordered ranges, inside a
// non-empty working volume, and its geometry() succeeds.
#include "fuzz_support.hpp"

#include "palvol/hal/arch.hpp"

#include <cmath>
#include <set>
#include <string>

namespace {
constexpr const char* kSource = "fuzz-arch.toml";
}

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  using palvol::fuzz::check;
  auto arch = palvol::parse_arch(palvol::fuzz::as_text(data, size), kSource);
  if (!arch) {
    palvol::fuzz::check_refusal(arch.error().message, kSource);
    return 0;
  }
  check(!arch->cameras.empty() && arch->cameras.size() <= static_cast<std::size_t>(palvol::kMaxCameras),
        "an accepted arch has 1 to kMaxCameras cameras");
  std::set<std::string> names;
  for (const auto& c : arch->cameras) {
    const auto& k = c.model.intrinsics;
    check(names.insert(c.model.name).second, "camera names are unique");
    check(k.width >= 8 && k.width <= 16384 && k.height >= 8 && k.height <= 16384, "image sizes are within 8 to 16384",
          std::to_string(k.width) + "x" + std::to_string(k.height));
    check(std::isfinite(k.fx) && k.fx > 0 && std::isfinite(k.fy) && k.fy > 0, "focal lengths are finite and positive");
    check(palvol::is_rigid(c.model.camera_to_world.matrix()), "a camera's pose is rigid");
    check(c.min_range_m > 0 && c.min_range_m < c.max_range_m, "a camera's range is ordered");
    check(c.baseline_m >= 0 && c.baseline_m <= 1, "the baseline is within 0 to 1 m");
  }
  check((arch->working_volume.min.array() < arch->working_volume.max.array()).all(), "the working volume is not empty");
  check(arch->geometry().has_value(), "an accepted arch has a geometry");
  return 0;
}
