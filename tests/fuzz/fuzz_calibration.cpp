// The calibration file (docs/calibration.md) from its text: parse_calibration is what
// read_calibration calls. A refusal names the file; an accepted file has unique cameras, a
// reference among them, rigid poses and an upward unit floor normal, and writing it back
// (to_json) gives a file that reads to the same text again.
#include "fuzz_support.hpp"

#include "palvol/hal/calibration_file.hpp"

#include <cmath>
#include <set>
#include <string>

namespace {
constexpr const char* kSource = "fuzz-calibration.json";
}

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  using palvol::fuzz::check;
  const std::string text(palvol::fuzz::as_text(data, size));
  auto cal = palvol::calib::parse_calibration(text, kSource);
  if (!cal) {
    palvol::fuzz::check_refusal(cal.error().message, kSource);
    return 0;
  }
  check(!cal->cameras.empty(), "an accepted calibration has cameras");
  std::set<std::string> names;
  for (const auto& c : cal->cameras) {
    check(!c.name.empty() && names.insert(c.name).second, "camera names are unique and not empty");
    check(palvol::is_rigid(c.camera_to_world.matrix()), "a pose is rigid");
    check(c.keypoints >= 0 && c.residual_rms_mm >= 0, "counts and residuals are not negative");
  }
  check(names.count(cal->reference) == 1, "the reference camera is one of the cameras");
  const Eigen::Vector4d& g = cal->ground.coeffs;
  check(std::abs(g.head<3>().norm() - 1.0) <= 1e-3 && g[2] > 0, "the floor normal is a unit vector pointing up");

  // Round trip: what the writer makes of it reads back, to the same file.
  const std::string written = palvol::calib::to_json(*cal);
  auto again = palvol::calib::parse_calibration(written, "written");
  check(again.has_value(), "a written calibration reads back", again ? "" : again.error().message);
  check(palvol::calib::to_json(*again) == written, "a written calibration reads back to the same file");
  return 0;
}
