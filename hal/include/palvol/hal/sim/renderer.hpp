// The simulated arch: renders the frames a real arch would deliver for a scene, with each sensor's
// artefacts (docs/simulator.md). Deterministic for a given seed.
#pragma once

#include "palvol/hal/capture.hpp"
#include "palvol/hal/arch.hpp"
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
