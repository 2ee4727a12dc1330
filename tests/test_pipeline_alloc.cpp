// Pipeline::measure() allocates nothing after the first measurement (pipeline.hpp promises it;
// docs/pipeline.md). Scenes of the paper's and the harder set, rendered by the simulated arch with
// all sensor effects, measured once each to warm up, then measured again, by every method alone
// and all together, with the allocation counter (tests/alloc_counter.hpp) open on every thread.
#include "palvol/pipeline/pipeline.hpp"

#include "alloc_counter.hpp"
#include "palvol/hal/arch.hpp"
#include "palvol/hal/sim/renderer.hpp"
#include "palvol/hal/sim/scene.hpp"

#include <gtest/gtest.h>

#include <cstdlib>
#include <filesystem>
#include <span>
#include <string>
#include <vector>

namespace palvol {
namespace {

using palvol::testing::AllocationCounter;

struct Rendered {
  std::string name;
  Capture capture;
  std::vector<FrameView> frames;
};

// One box; three columns of different heights (Fig. 17); an operator beside the load (a second
// cluster); a pallet lifted by a few centimetres only.
std::vector<Rendered> render_scenes(const Arch& arch) {
  std::vector<Rendered> out;
  for (const char* name : {"case01", "case14", "hard03-operator", "hard08-low-lift"}) {
    const auto path = std::filesystem::path(PALVOL_SOURCE_DIR) / "etc" / "scenes" / (std::string(name) + ".json");
    auto scene = sim::load_scene(path);
    if (!scene) {
      ADD_FAILURE() << scene.error().message;
      continue;
    }
    out.push_back({name, sim::simulate(arch, *scene, 1), {}});
  }
  // Views only once the captures have stopped moving.
  for (Rendered& r : out)
    for (const auto& c : r.capture.cameras) r.frames.push_back(c.view());
  return out;
}

TEST(PipelineAllocations, MeasurementsAfterTheFirstAllocateNothing) {
  // The counter sees an allocation (or this test could not fail).
  void* (*volatile do_malloc)(std::size_t) = std::malloc;
  {
    const AllocationCounter probe(AllocationCounter::Threads::All);
    std::free(do_malloc(64));
    ASSERT_EQ(probe.count(), 1);
  }

  const Arch arch = paper_arch();
  const std::vector<Rendered> scenes = render_scenes(arch);
  ASSERT_EQ(scenes.size(), 4u);
  auto geometry = scenes.front().capture.geometry();
  ASSERT_TRUE(geometry) << geometry.error().message;
  PipelineConfig cfg;
  cfg.working_volume = arch.working_volume;
  auto created = Pipeline::create(*geometry, cfg);
  ASSERT_TRUE(created) << created.error().message;
  Pipeline& pipeline = *created;

  Measurement m;
  for (const Rendered& r : scenes) {
    pipeline.measure(r.frames, kAllMethods, m);
    EXPECT_TRUE(m.result(VolumeMethod::HeightMap).computed) << r.name;
  }

  const MethodMask masks[] = {kAllMethods, method_bit(VolumeMethod::Voxel), method_bit(VolumeMethod::Planes),
                              method_bit(VolumeMethod::HeightMap)};
  int measured = 0;
  long allocations = 0;
  {
    const AllocationCounter count(AllocationCounter::Threads::All);
    for (int round = 0; round < 2; ++round)
      for (const Rendered& r : scenes)
        for (const MethodMask methods : masks) {
          pipeline.measure(r.frames, methods, m);
          measured += m.load_points > 0;
        }
    // A frame set that does not fit the arch is refused, without allocating either.
    pipeline.measure(std::span<const FrameView>(scenes.front().frames).first(1), kAllMethods, m);
    allocations = count.count();
  }
  EXPECT_TRUE(m.reasons & kFrameMismatch);
  EXPECT_EQ(measured, 2 * 4 * 4);
  EXPECT_EQ(allocations, 0) << "allocations in " << measured + 1 << " measurements after the warm-up";
}

}  // namespace
}  // namespace palvol
