// Commissioning in the simulator: the scenes an installer would set up, the pose errors a real
// installation has, the keypoints a user would click (from the scene's geometry), and the whole
// chain simulate -> perturb -> calibrate used by `palvol calibrate demo`, the accuracy bench and
// the tests.
#pragma once

#include "palvol/calibration/calibration.hpp"
#include "palvol/hal/arch.hpp"
#include "palvol/hal/calibration_file.hpp"
#include "palvol/hal/capture.hpp"
#include "palvol/hal/sim/scene.hpp"

#include <cstdint>
#include <filesystem>
#include <string>
#include <vector>

namespace palvol::commissioning {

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

// The capture's cameras as the calibration sees them (the views borrow the capture's frames).
[[nodiscard]] std::vector<calib::CameraView> views_of(const Capture& c);

// What an installer brings to `palvol calibrate extrinsics` or `auto`: the method's scene
// ("manual" or "auto") rendered under an arch, the poses perturbed (30 mm, 2°) but for the
// reference camera's, which defines the world frame, and the marks as clicked.
struct SimulatedInputs {
  std::string method;
  std::uint64_t seed = 0;
  sim::Scene scene;
  Capture capture;                         // with the perturbed poses
  std::vector<Pose> truth;                 // the poses it was rendered with
  std::vector<calib::Keypoint> keypoints;  // from the true poses
  int reference = 0;
};
[[nodiscard]] Result<SimulatedInputs> simulated_inputs(const Arch& arch, const std::string& method, std::uint64_t seed);

// DIR/capture and DIR/keypoints.txt (manual) or DIR/target.toml (auto): the inputs, so the real
// commands can be run on them.
[[nodiscard]] Result<> write_inputs(const SimulatedInputs& in, const std::filesystem::path& dir);

struct SimulatedCalibration {
  calib::Calibration calibration;
  std::vector<Pose> truth;         // the poses the capture was rendered with
  double max_mm = 0, max_deg = 0;  // worst camera pose error against the truth
};
// Calibrates the inputs by their method and compares the poses with the truth.
[[nodiscard]] Result<SimulatedCalibration> calibrate(const SimulatedInputs& in, const calib::ExtrinsicsOptions& opt = {});
// simulated_inputs() and calibrate().
[[nodiscard]] Result<SimulatedCalibration> simulated_calibration(const Arch& arch, const std::string& method, std::uint64_t seed,
                                                                 const calib::ExtrinsicsOptions& opt = {});

}  // namespace palvol::commissioning
