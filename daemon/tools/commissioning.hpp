// Commissioning in the simulator: the scenes an installer would set up, the pose errors a real
// installation has, the keypoints a user would click (from the scene's geometry), and the whole
// chain simulate -> perturb -> calibrate used by `palvol calibrate demo`, the accuracy bench and
// the tests.
#pragma once

#include "palvol/calibration/calibration.hpp"
#include "palvol/hal/calibration_file.hpp"
#include "palvol/hal/capture.hpp"
#include "palvol/hal/arch.hpp"
#include "palvol/hal/sim/scene.hpp"

#include <cstdint>
#include <string>
#include <vector>

namespace palvol::cli {

// Two boxes of different heights, fixed in the arch (no truck, no pallet): their top faces carry
// the marks (stickers 5 cm in from each corner) the user clicks in every camera (§4).
[[nodiscard]] sim::Scene manual_scene();
// One reference box, 0.6 x 0.4 x 0.5 m, turned 35° so each side camera sees two of its faces.
[[nodiscard]] sim::Scene auto_scene();
[[nodiscard]] calib::Target auto_target();

// The poses of a capture as an installer would guess them: every camera but `reference` moved by
// `mm` and turned by `deg` in seeded random directions.
void perturb_poses(Capture& c, int reference, double mm, double deg, std::uint64_t seed);

// Each mark projected, with the poses the capture was rendered with, into every camera that sees
// it (depth at the pixel agrees with the mark's depth within 2 cm).
[[nodiscard]] std::vector<calib::Keypoint> simulated_keypoints(const sim::Scene& scene, const Capture& rendered);

[[nodiscard]] std::vector<calib::CameraView> views_of(const Capture& c);

struct SimulatedCalibration {
  calib::Calibration calibration;
  std::vector<Pose> truth;  // the poses the capture was rendered with
  double max_mm = 0, max_deg = 0;  // worst camera pose error against the truth
};
// Renders the method's scene ("manual" or "auto") under `arch`, perturbs the poses (3 cm, 2°) and
// calibrates. The reference camera keeps its true pose: it defines the world frame.
[[nodiscard]] Result<SimulatedCalibration> simulated_calibration(const Arch& arch, const std::string& method,
                                                                 std::uint64_t seed, const calib::ExtrinsicsOptions& opt = {});

}  // namespace palvol::cli
