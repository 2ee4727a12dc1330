// Accuracy on scenes and arches the pipeline was not tuned to: 40 random ones (docs/simulator.md),
// seeds 20000-20039, measured as `palvol bench accuracy --random 40 --seed 20000` does. The
// bounds hold today's level (docs/pipeline.md, "Accuracy on random scenes") with a margin, so
// that no change can quietly lose it; they are not yet the targets that table also gives.
#include "palvol/hal/capture.hpp"
#include "palvol/hal/sim/random_scene.hpp"
#include "palvol/hal/sim/renderer.hpp"
#include "palvol/pipeline/pipeline.hpp"

#include "measure_support.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <thread>
#include <utility>
#include <vector>

namespace palvol {
namespace {

struct Scored {
  bool truth_valid = true, valid = true;
  double volume_pct = 0, length_mm = 0, width_mm = 0, height_mm = 0;
};

// The scene rendered on its own arch and measured, as the bench does.
Measurement measure(const sim::RandomScene& rs) {
  Capture capture;
  sim::ArchRenderer(rs.arch).render(rs.scene, rs.seed, capture);
  auto g = rs.arch.geometry();
  EXPECT_TRUE(g);
  return palvol::testing::measure_capture(*g, rs.arch.working_volume, capture);
}

Scored score(std::uint64_t seed) {
  const sim::RandomScene rs = sim::draw_random_scene(seed);
  const Measurement m = measure(rs);
  const Truth& t = rs.scene.truth;
  const MethodResult& h = m.result(VolumeMethod::HeightMap);
  Scored s;
  s.truth_valid = t.expect_valid.value_or(true);
  s.valid = m.valid();
  s.volume_pct = std::abs(h.volume_m3 - t.volume_m3) / t.volume_m3 * 100.0;
  s.length_mm = std::abs(h.dims.length_m * 1e3 - t.length_mm);
  s.width_mm = std::abs(h.dims.width_m * 1e3 - t.width_mm);
  s.height_mm = std::abs(h.dims.height_m * 1e3 - t.height_mm);
  return s;
}

double median_of(std::vector<double> v) {
  std::nth_element(v.begin(), v.begin() + static_cast<std::ptrdiff_t>(v.size() / 2), v.end());
  return v[v.size() / 2];
}

TEST(RandomAccuracy, FortyScenesHoldTodaysLevel) {
  constexpr std::uint64_t kFirst = 20000;
  constexpr int kScenes = 40;
  std::vector<Scored> all(kScenes);
  // Two threads, as the bench: each scene its own arch, renderer and pipeline.
  auto work = [&](int from) {
    for (int i = from; i < kScenes; i += 2) all[static_cast<std::size_t>(i)] = score(kFirst + static_cast<std::uint64_t>(i));
  };
  std::thread other(work, 1);
  work(0);
  other.join();
  std::vector<double> volume, length, width, height;
  int false_invalid = 0, missed_invalid = 0;
  for (const Scored& s : all) {
    if (!s.truth_valid) {
      missed_invalid += s.valid;
      continue;
    }
    false_invalid += !s.valid;
    volume.push_back(s.volume_pct), length.push_back(s.length_mm), width.push_back(s.width_mm), height.push_back(s.height_mm);
  }
  ASSERT_GE(volume.size(), 30u) << "most random scenes are valid in truth";
  double mean = 0;
  for (double v : volume) mean += v;
  mean /= static_cast<double>(volume.size());
  const double median = median_of(volume);
  RecordProperty("mean_volume_abs_pct", std::to_string(mean));
  RecordProperty("median_volume_abs_pct", std::to_string(median));
  // 11.2 % (median 4.2 %) on x86-64; 10.5 % (3.1 %) on aarch64 when x86-64 measured 12.2 %: a few
  // scenes' decisions (which cluster, which deck) turn on the last bits of a float.
  EXPECT_LE(mean, 15.0);
  EXPECT_LE(median, 6.0);
  EXPECT_LE(median_of(length), 25.0);
  EXPECT_LE(median_of(width), 25.0);
  EXPECT_LE(median_of(height), 25.0);
  EXPECT_LE(false_invalid, 3);
  EXPECT_LE(missed_invalid, 6);
}

// Random scenes whose deck only a camera looking down sees, around goods on a wooden pallet a
// forklift or a truck holds up: below the deck that camera sees the forks and the stringers
// through the gaps of the top boards, a lower surface that runs along none or one of the
// outline's sides. The deck is the next one up, not an assumed pallet on the floor 10-14 cm
// lower. (Where the stringers run along all four sides, as at the ends of an EUR pallet whose
// outer top boards the goods cover, they are taken for it: 3.5 cm low on seed 164.)
TEST(RandomAccuracy, ALiftedWoodenPalletSeenOnlyFromAboveHasItsDeck) {
  // The stringers lie 22 mm under the deck: within 12 mm is the deck, not them (but on 164).
  const std::pair<std::uint64_t, double> cases[] = {{118u, 0.012}, {164u, 0.04}, {241u, 0.012}, {269u, 0.012}};
  for (const auto& [seed, tolerance] : cases) {
    const sim::RandomScene rs = sim::draw_random_scene(seed);
    ASSERT_EQ(rs.draw.arch_class, sim::ArchClass::TopOnly) << seed;
    ASSERT_NE(rs.draw.handling, sim::Handling::None) << seed;
    const Measurement m = measure(rs);
    EXPECT_EQ(m.deck_source, DeckSource::TopRim) << "seed " << seed;
    EXPECT_NEAR(m.deck_height_m, rs.scene.deck_height_m, tolerance) << "seed " << seed;
  }
}

// Random scenes of lifted pallets on four-camera arches whose side cameras find no bottom edge
// on the outline (the outline fit is off, or the outer board is hidden): the edges further in,
// the pallet's inner bottom boards, give its lift; the deck is not assumed on the floor. Edges
// on the floor further in (a truck's rollers) would not count without a goods' face above them.
TEST(RandomAccuracy, ALiftedPalletHasItsLiftFromItsInnerBoards) {
  for (const std::uint64_t seed : {84u, 31430u}) {
    const sim::RandomScene rs = sim::draw_random_scene(seed);
    ASSERT_EQ(rs.draw.arch_class, sim::ArchClass::Four) << seed;
    ASSERT_NE(rs.draw.handling, sim::Handling::None) << seed;
    const Measurement m = measure(rs);
    EXPECT_EQ(m.deck_source, DeckSource::SideFaces) << "seed " << seed;
    EXPECT_NEAR(m.deck_height_m, rs.scene.deck_height_m, 0.025) << "seed " << seed;
  }
}

}  // namespace
}  // namespace palvol
