// Step 3 of the pipeline: pallet removal (paper §3.2). The colour and intensity filters flagged
// their candidates during deprojection; here the height filter cuts below the deck (its height
// measured on every pass, deck.cpp) and the structured-light cameras' candidates go, by the one
// rule (pallet_filter, steps.hpp). The ToF camera's go after Algorithm 1 (reflection.cpp).
#include "steps.hpp"

#include <algorithm>
#include <array>
#include <cmath>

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
    const float widen = 3.0f * structured_light_sigma(depth);
    flags[i] = pallet_filter(candidates_near_deck(flags[i], z[i], cut), filter & below_deck(z[i], cut, widen), drop_candidates);
  }
}

// A noisy ToF point's height as the height filter judges it: the lower quartile of the points of
// its material in its 5 x 5 pixel neighbourhood (a depth noise within a factor of two of its own:
// the same amplitude), whose noise is about 1.4 σ / √n. A black pallet's deck (σ up to 10 cm) and
// a dark carton's top 20–30 cm above it are then told apart by where their surfaces are, not by
// each pixel's noise: taken alone, the carton's pixels fell within the band near the deck that
// their noise widens. Its material's: the deck between two bright boxes stays the deck's. The
// lower quartile, not the median: a deck pixel beside a dark carton stays the deck's while a
// quarter of its neighbours are. Points with σ under 2.5 cm (cardboard, wood, the floor) are
// judged alone.
constexpr float kJudgedAlone = 0.025f;
// Returns a height that the filter's tests (below_deck(), candidates_near_deck()) judge as they
// would the quartile, with `sigma` its noise: only on which side of their two thresholds the
// quartile falls matters, and that is a count (the quartile of n is below t when more than n/4
// samples are), not a selection. Only points in the band near the deck are judged so (their own
// height decides elsewhere, as the quartile's would but for a 6 σ outlier).
float neighbourhood_height(const CameraWork& cw, const Cloud& cl, const std::int32_t* point, std::size_t i, float cut,
                           float& sigma) {
  std::array<float, 25> z{};
  std::size_t n = 0;
  const int u0 = static_cast<int>(cl.pix[i] % static_cast<std::uint32_t>(cw.width));
  const int v0 = static_cast<int>(cl.pix[i] / static_cast<std::uint32_t>(cw.width));
  for (int v = std::max(0, v0 - 2); v <= std::min(cw.height - 1, v0 + 2); ++v)
    for (int u = std::max(0, u0 - 2); u <= std::min(cw.width - 1, u0 + 2); ++u) {
      const std::int32_t k =
          point[static_cast<std::size_t>(v) * static_cast<std::size_t>(cw.width) + static_cast<std::size_t>(u)];
      if (k < 0) continue;
      const float s = cl.sigma[static_cast<std::size_t>(k)];
      if (s >= 0.5f * cl.sigma[i] && s <= 2.0f * cl.sigma[i]) z[n++] = cl.z[static_cast<std::size_t>(k)];
    }
  sigma = 1.4f * cl.sigma[i] / std::sqrt(static_cast<float>(n));
  const float below = cut + 3.0f * sigma, near = near_deck_limit(cut, 6.0f * sigma);
  std::size_t under_below = 0, under_near = 0;
  for (std::size_t k = 0; k < n; ++k) under_below += z[k] < below, under_near += z[k] < near;
  const std::size_t rank = n / 4;  // the quartile's (quantile_inplace(), q = 0.25)
  // Heights well inside each interval, so that no rounding of the tests' own sums moves them.
  if (under_below > rank) return cut - 1.0f;
  return under_near > rank ? 0.5f * (below + near) : near + 1.0f;
}

// A ToF camera's points: its noise follows its amplitude, which it reports per pixel, so the cut
// is widened by three of the point's σ (Cloud::sigma, from deproject()), with the height filter
// on; a noisy point is judged by its neighbourhood (neighbourhood_height()). Its candidates stay
// for Algorithm 1, those near the deck (within twice that widening: the black pallet's deck is
// noisy; candidates_near_deck): a dark carton higher up is no pallet, for Algorithm 1 either.
void cut_deck_tof(const CameraWork& cw, Cloud& cl, std::int32_t* point, float cut, bool height_filter) {
  const std::size_t pixels = static_cast<std::size_t>(cw.width) * static_cast<std::size_t>(cw.height);
  std::fill_n(point, pixels, -1);
  for (std::size_t i = cw.begin; i < cw.end; ++i) point[cl.pix[i]] = static_cast<std::int32_t>(i);
  const std::uint8_t filter = height_filter ? 1 : 0;
  for (std::size_t i = cw.begin; i < cw.end; ++i) {
    float z = cl.z[i], sigma = cl.sigma[i];
    // Below the cut, or above the band near the deck, its own height decides as its
    // neighbourhood's would (but for a 6 σ outlier).
    const bool in_band = z >= cut && z < near_deck_limit(cut, 6.0f * sigma);
    if (sigma >= kJudgedAlone && in_band) z = neighbourhood_height(cw, cl, point, i, cut, sigma);
    const float widen = 3.0f * sigma;
    const std::uint8_t kept = noisy_above_deck(candidates_near_deck(cl.flags[i], z, cut, 2.0f * widen), z, cut, 2.0f * widen);
    cl.flags[i] = pallet_filter(kept, filter & below_deck(z, cut, widen), 0);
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
      cut_deck_tof(cw, cl, ws.tof_point.data(), cut, height_filter);
    } else {
      cut_deck_structured_light(cl.x.data() + cw.begin, cl.y.data() + cw.begin, cl.z.data() + cw.begin,
                                cl.flags.data() + cw.begin, cw.end - cw.begin, cw.t, cw.R.col(2), cut, height_filter,
                                kPalletCandidate);
    }
  }
}

}  // namespace palvol
