// The simulated arch: renders the frames a real arch would deliver for a scene, with each sensor's
// artefacts (docs/simulator.md). Deterministic for a given seed.
#pragma once

#include "palvol/hal/arch.hpp"
#include "palvol/hal/capture.hpp"
#include "palvol/hal/sim/scene.hpp"

#include <cstdint>
#include <vector>

namespace palvol::sim {

// Structured-light axial noise, Nguyen, Izadi & Lovell 2012 (metres; z in m, theta in rad).
[[nodiscard]] double nguyen_sigma_z(double z, double theta);

// ToF range noise of the simulated SR4000-class camera: 4 mm at the amplitude of a white target at
// 2 m (SR4000 datasheet repeatability), inversely proportional to the returned amplitude.
[[nodiscard]] double tof_sigma_range(double amplitude_counts);

// Amplitude counts returned by a diffuse surface of albedo rho at range r (m), incidence cos_theta.
[[nodiscard]] double tof_amplitude(double rho, double cos_theta, double range_m);

// A noise-free trace of one camera at 1/`step` of its resolution (no sensor model, no range
// limit): per sample (u, v), row-major, the depth along the optical axis in metres (+inf where the
// ray meets nothing) and what it meets: the index into scene.solids, -1 for the floor, -2 for
// nothing. The sample's world point is pose · ((u - cx)/fx, (v - cy)/fy, 1) · depth.
struct SolidTrace {
  int width = 0, height = 0;
  double fx = 0, fy = 0, cx = 0, cy = 0;
  std::vector<float> depth;
  std::vector<std::int16_t> solid;
};
void trace_camera(const CameraModel& camera, const Scene& scene, int step, SolidTrace& out);

// The volume under the goods' upper surface down to the deck (m³): the space they take as seen
// from above, which is what a dimensioner measures (the random scenes' truth, docs/simulator.md).
// For boxes standing on each other it is their volume; under a lying roll or a leaning box it
// also holds the space no camera above can see into. Traced straight down in 2 mm samples.
[[nodiscard]] double envelope_volume(const Scene& scene, double deck_m);

class ArchRenderer {
 public:
  explicit ArchRenderer(Arch arch);

  // Renders every camera into `out` (cameras, images, ground plane z = 0 and the scene's truth).
  // Buffers already in `out` are reused when their size matches.
  void render(const Scene& scene, std::uint64_t seed, Capture& out);

  [[nodiscard]] const Arch& arch() const { return arch_; }

 private:
  Arch arch_;
};

// One capture of `scene` as seen by `arch`.
[[nodiscard]] Capture simulate(const Arch& arch, const Scene& scene, std::uint64_t seed);

}  // namespace palvol::sim
