#include "sim_source.hpp"



#include <algorithm>

namespace palvol::daemon {

Result<SimFrameSource> SimFrameSource::create(const CameraSettings& camera, const CalibrationSettings& calibration) {
  sim::ArchConfig arch = sim::paper_arch();
  if (!camera.arch_file.empty()) {
    PALVOL_TRY(a, sim::load_arch(camera.arch_file));
    arch = std::move(a);
  }
  if (!camera.sensor_effects) arch.effects = sim::SensorEffects::none();
  std::vector<std::string> names = camera.scenes;
  if (names.empty()) {
    for (const auto& e : std::filesystem::directory_iterator(camera.scenes_dir))
      if (e.path().extension() == ".json") names.push_back(e.path().filename().string());
    std::sort(names.begin(), names.end());
  }
  if (names.empty()) return fail(camera.scenes_dir.string() + ": no scene files (*.json) to pass under the simulated arch");
  std::vector<sim::Scene> scenes;
  std::vector<std::string> files;
  for (const auto& n : names) {
    PALVOL_TRY(s, sim::load_scene(camera.scenes_dir / n));
    scenes.push_back(std::move(s));
    files.push_back((camera.scenes_dir / n).string());
  }
  return SimFrameSource(std::move(arch), std::move(scenes), std::move(files), calibration.file.string(), camera.seed);
}

SimFrameSource::SimFrameSource(sim::ArchConfig arch, std::vector<sim::Scene> scenes, std::vector<std::string> files,
                               std::string calibration_file, std::uint64_t seed)
    : renderer_(std::move(arch)),
      scenes_(std::move(scenes)),
      files_(std::move(files)),
      calibration_(std::move(calibration_file)),
      seed_(seed) {}

ArchGeometry SimFrameSource::geometry() const {
  ArchGeometry g;
  g.camera_count = static_cast<int>(renderer_.arch().cameras.size());
  for (std::size_t i = 0; i < renderer_.arch().cameras.size(); ++i) g.cameras[i] = renderer_.arch().cameras[i].model;
  return g;
}

FaultCode SimFrameSource::check() {
  // The simulated arch's calibration is its arch file: a new or changed one only changes the
  // identity recorded from now on.
  const CalibrationWatch::State s = calibration_.poll();
  if (s == CalibrationWatch::State::Missing) return FaultCode::CalibrationMissing;
  if (s == CalibrationWatch::State::Changed) calibration_.accept();
  return FaultCode::None;
}

FaultCode SimFrameSource::capture(std::span<FrameView> frames, std::int64_t /*trigger_ns*/) {
  last_ = next_;
  next_ = (next_ + 1) % scenes_.size();
  renderer_.render(scenes_[last_], seed_++, capture_);
  if (capture_.cameras.size() != frames.size()) return FaultCode::CaptureIncomplete;
  for (std::size_t i = 0; i < frames.size(); ++i) frames[i] = capture_.cameras[i].view();
  return FaultCode::None;
}

}  // namespace palvol::daemon
