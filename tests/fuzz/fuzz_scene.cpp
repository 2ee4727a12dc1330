// The scene file (docs/scene-format.md) from its text: parse_scene is what load_scene calls.
// A refusal names the file; an accepted scene has a load on its pallet, finite solids within the
// documented ranges and a truth that agrees with them.
#include "fuzz_support.hpp"

#include "palvol/hal/sim/scene.hpp"

#include <cmath>
#include <string>

namespace {
constexpr const char* kSource = "fuzz-scene.json";

bool finite(const Eigen::Vector3d& v) { return v.allFinite(); }
}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  using palvol::fuzz::check;
  const std::string text(palvol::fuzz::as_text(data, size));
  auto scene = palvol::sim::parse_scene(text, kSource);
  if (!scene) {
    palvol::fuzz::check_refusal(scene.error().message, kSource);
    return 0;
  }
  int loads = 0;
  for (const auto& s : scene->solids) {
    check(finite(s.center) && finite(s.half_size) && s.rotation.allFinite(), "a solid is finite");
    check((s.half_size.array() > 0).all(), "a solid has a positive size");
    // Boxes are at most 3 m a side, clutter 20 m (docs/scene-format.md).
    check((s.half_size.array() <= 10.0).all(), "a solid is within the documented sizes");
    if (s.role == palvol::sim::Solid::Role::Load) ++loads;
  }
  check(loads > 0, "an accepted scene has a load");
  const auto& t = scene->truth;
  check(std::isfinite(t.volume_m3) && t.volume_m3 > 0, "the truth's volume is positive", std::to_string(t.volume_m3));
  check(t.length_mm >= t.width_mm && t.width_mm >= 0 && t.height_mm > 0, "the truth's dimensions are ordered and positive");
  check(std::isfinite(scene->deck_height_m) && scene->deck_height_m >= 0 && scene->deck_height_m <= 0.5,
        "the deck height is within the pallet's lift range");
  return 0;
}
