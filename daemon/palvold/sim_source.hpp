// The simulated arch as a frame source: renders the configured scenes in turn, one per pass, and
// checks the calibration file like a real arch would (docs/config.md, [camera] backend = "sim").
#pragma once

#include "calibration_watch.hpp"
#include "config.hpp"
#include "cycle.hpp"

#include "palvol/hal/sim/renderer.hpp"

#include <string>
#include <vector>

namespace palvol::daemon {

class SimFrameSource final : public FrameSource {
 public:
  // Loads the arch and every scene now, so a pass only renders.
  [[nodiscard]] static Result<SimFrameSource> create(const CameraSettings& camera, const CalibrationSettings& calibration);

  FaultCode check() override;
  FaultCode capture(std::span<FrameView> frames, std::int64_t /*trigger_ns*/) override;
  std::uint32_t calibration_id() const override { return calibration_.id(); }

  [[nodiscard]] ArchGeometry geometry() const;
  [[nodiscard]] const sim::ArchConfig& arch() const { return renderer_.arch(); }
  // The scene of the last capture (its truth is what the measurement should give).
  [[nodiscard]] const sim::Scene& last_scene() const { return scenes_[last_]; }
  [[nodiscard]] const std::string& last_scene_file() const { return files_[last_]; }
  [[nodiscard]] const Capture& last_capture() const { return capture_; }

 private:
  SimFrameSource(sim::ArchConfig arch, std::vector<sim::Scene> scenes, std::vector<std::string> files,
                 std::string calibration_file, std::uint64_t seed);
  sim::ArchRenderer renderer_;
  std::vector<sim::Scene> scenes_;
  std::vector<std::string> files_;
  CalibrationWatch calibration_;
  std::uint64_t seed_ = 1;
  std::size_t next_ = 0, last_ = 0;
  Capture capture_;  // reused: the renderer keeps its buffers when sizes match
};

}  // namespace palvol::daemon
