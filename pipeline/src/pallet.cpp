// Step 3 of the pipeline: pallet removal (paper §3.2). The colour and intensity filters flagged
// their candidates during deprojection; here the height filter cuts below the deck (its height
// measured on every pass, deck.cpp) and the structured-light cameras' candidates go, by the one
// rule (pallet_filter, steps.hpp). The ToF camera's go after Algorithm 1 (reflection.cpp).
#include "steps.hpp"

#include <algorithm>

namespace palvol {

namespace {

// A structured-light camera's points: below the deck cut, widened by three of Nguyen's σz at the
// point's depth (the pallet's noise must not become load), or a colour candidate near the deck
// (candidates_near_deck) -> removed. Branch-free over plain arrays, so it vectorises.
[[gnu::noinline]] void cut_deck_structured_light(const float* __restrict x, const float* __restrict y, const float* __restrict z,
                                                 std::uint8_t* __restrict flags, std::size_t n, const Eigen::Vector3f& origin,
                                                 const Eigen::Vector3f& axis, float cut, bool height_filter,
                                                 std::uint8_t drop_candidates) {
  const float ox = origin.x(), oy = origin.y(), oz = origin.z(), ax = axis.x(), ay = axis.y(), az = axis.z();
  const std::uint8_t filter = height_filter ? 1 : 0;
  for (std::size_t i = 0; i < n; ++i) {
    const float depth = (x[i] - ox) * ax + (y[i] - oy) * ay + (z[i] - oz) * az;
    const float widen = 3.0f * (0.0012f + 0.0019f * (depth - 0.4f) * (depth - 0.4f));
    flags[i] = pallet_filter(candidates_near_deck(flags[i], z[i], cut), filter & below_deck(z[i], cut, widen), drop_candidates);
  }
}

// A ToF camera's points: its noise follows its amplitude, which it reports per pixel, so the cut
// is widened by three of the point's σ (Cloud::sigma, from deproject()), with the height filter
// on. Its candidates stay for Algorithm 1, those near the deck (within twice that
// widening: the black pallet's deck is noisy; candidates_near_deck): a dark carton higher up is
// no pallet, for Algorithm 1 either.
void cut_deck_tof(const CameraWork& cw, Cloud& cl, float cut, bool height_filter) {
  const float* __restrict z = cl.z.data();
  const float* __restrict sigma = cl.sigma.data();
  std::uint8_t* __restrict flags = cl.flags.data();
  const std::uint8_t filter = height_filter ? 1 : 0;
  for (std::size_t i = cw.begin; i < cw.end; ++i) {
    const float widen = 3.0f * sigma[i];
    const std::uint8_t kept = noisy_above_deck(candidates_near_deck(flags[i], z[i], cut, 2.0f * widen), z[i], cut, 2.0f * widen);
    flags[i] = pallet_filter(kept, filter & below_deck(z[i], cut, widen), 0);
  }
}

}  // namespace

void remove_pallet(const PipelineConfig& cfg, const ArchGeometry& g, Pipeline::Workspace& ws, float cut) {
  Cloud& cl = ws.cloud;
  // Per camera over its own points, so what depends on the camera is decided once.
  for (int ci = 0; ci < g.camera_count; ++ci) {
    const CameraModel& m = g.cameras[static_cast<std::size_t>(ci)];
    const CameraWork& cw = ws.cams[static_cast<std::size_t>(ci)];
    const bool plain = !m.has_color && !m.has_intensity;  // §3.2: the camera with neither gets the height filter
    const bool height_filter = plain || cfg.deck_filter;  // ours: with deck_filter every camera does
    if (m.technology == Technology::TimeOfFlight) {
      cut_deck_tof(cw, cl, cut, height_filter);
    } else {
      cut_deck_structured_light(cl.x.data() + cw.begin, cl.y.data() + cw.begin, cl.z.data() + cw.begin,
                                cl.flags.data() + cw.begin, cw.end - cw.begin, cw.t, cw.R.col(2), cut, height_filter,
                                kPalletCandidate);
    }
  }
}

}  // namespace palvol
