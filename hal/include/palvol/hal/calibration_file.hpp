// The files of an arch's commissioning (docs/calibration.md): the calibration file palvol
// calibrate writes and palvold applies (JSON, written atomically), the keypoints a user clicked
// ("ID CAMERA U V" lines) and the reference box (TOML). Every refusal names the file and the field
// or line.
#pragma once

#include "palvol/base/result.hpp"
#include "palvol/pipeline/calibration.hpp"

#include <filesystem>
#include <span>
#include <string>
#include <vector>

namespace palvol::calib {

inline constexpr const char* kCalibrationFormat = "palvol-calibration/1";
[[nodiscard]] std::string to_json(const Calibration& c);
[[nodiscard]] Result<Calibration> parse_calibration(const std::string& text, const std::string& source);
[[nodiscard]] Result<Calibration> read_calibration(const std::filesystem::path& path);
// Atomic (write_file_atomic): a power cut leaves the old file or the new one.
[[nodiscard]] Result<> write_calibration(const std::filesystem::path& path, const Calibration& c);

[[nodiscard]] Result<std::vector<Keypoint>> parse_keypoints(const std::string& text, const std::string& source);
[[nodiscard]] Result<std::vector<Keypoint>> read_keypoints(const std::filesystem::path& path);
// The same format back (the simulator's commissioning demo writes the marks it "clicked").
[[nodiscard]] std::string format_keypoints(std::span<const Keypoint> points);

[[nodiscard]] Result<Target> read_target(const std::filesystem::path& path);

}  // namespace palvol::calib
