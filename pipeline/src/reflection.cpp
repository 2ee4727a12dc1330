// Step 4 of the pipeline: the filter of reflections (paper §3.3, Algorithm 1) on the ToF camera,
// whose specular highlight on the pallet the intensity filter keeps.
#include "steps.hpp"

#include <algorithm>

namespace palvol {

namespace {

// §3.3, Algorithm 1. Works on the ToF image: the pallet's (low-intensity) pixels are closed by
// dilation+erosion so the reflection's hole fills (step 2); kept pixels inside the closed
// pallet region (step 3) that are near the image centre and at the pallet's height (step 4) are
// the reflection. The pallet's pixels are the candidates near the deck (step 3 kept only those):
// a dark carton on the goods is no pallet, and its height would raise the pallet's.
void reflection_filter(const PipelineConfig& cfg, CameraWork& cw, Pipeline::Workspace& ws, Cloud& cl, CameraStats& st) {
  const int w = cw.width, h = cw.height;
  const std::size_t n = static_cast<std::size_t>(w) * h;
  // Step 1: the low-intensity points as an image.
  std::uint8_t* low = ws.refl_low.data();
  std::fill(low, low + n, std::uint8_t{0});
  double pallet_sum = 0;
  int pallet_n = 0;
  for (std::size_t i = cw.begin; i < cw.end; ++i) {
    if (!(cl.flags[i] & kPalletCandidate)) continue;
    low[cl.pix[i]] = 1;
    pallet_sum += cl.z[i];
    ++pallet_n;
  }
  if (pallet_n == 0) return;  // no dark pallet in view: nothing can reflect
  const float pallet_z = static_cast<float>(pallet_sum / pallet_n);
  imgproc::close({low, w, h, w}, {ws.refl_closed.data(), w, h, w}, cfg.reflection_closing_px, {ws.refl_scratch.data(), w, h, w});
  const float cx = 0.5f * static_cast<float>(w - 1), cy = 0.5f * static_cast<float>(h - 1);
  const float r2 = cfg.reflection_centre_fraction * cfg.reflection_centre_fraction * (cx * cx + cy * cy);
  for (std::size_t i = cw.begin; i < cw.end; ++i) {
    if (cl.flags[i] & (kPalletCandidate | kRemoved)) continue;
    const std::uint32_t p = cl.pix[i];
    if (!ws.refl_closed[p]) continue;
    const float du = static_cast<float>(p % static_cast<std::uint32_t>(w)) - cx;
    const float dv = static_cast<float>(p / static_cast<std::uint32_t>(w)) - cy;
    if (du * du + dv * dv > r2 || cl.z[i] > pallet_z + cfg.reflection_height_m) continue;
    cl.flags[i] |= kRemoved;
    cw.labels[p] = PixelLabel::Reflection;
    ++st.reflection;
  }
}

}  // namespace

void remove_reflections(const PipelineConfig& cfg, const ArchGeometry& g, Pipeline::Workspace& ws, Measurement& out) {
  Cloud& cl = ws.cloud;
  for (int ci = 0; ci < g.camera_count; ++ci) {
    const CameraModel& m = g.cameras[static_cast<std::size_t>(ci)];
    if (m.technology != Technology::TimeOfFlight) continue;
    CameraWork& cw = ws.cams[static_cast<std::size_t>(ci)];
    if (cfg.reflection_filter && m.has_intensity) reflection_filter(cfg, cw, ws, cl, out.cameras[static_cast<std::size_t>(ci)]);
    // Algorithm 1 has used the dark pixels: now they go, as on the other cameras in step 3.
    for (std::size_t i = cw.begin; i < cw.end; ++i) cl.flags[i] = pallet_filter(cl.flags[i], 0, kPalletCandidate);
  }
}

}  // namespace palvol
