// The goods apart from what stands around them, and the deck from whatever sees it
// (docs/pipeline.md, "The pallet" and "The goods"): crafted scenes, each one thing that fooled an
// earlier pipeline, rendered with the sensor effects on and measured against the scene's truth.
#include "palvol/hal/arch.hpp"
#include "palvol/hal/capture.hpp"
#include "palvol/hal/sim/renderer.hpp"
#include "palvol/hal/sim/scene.hpp"
#include "palvol/pipeline/pipeline.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <numbers>
#include <string>
#include <vector>

namespace palvol {
namespace {

struct Outcome {
  Measurement m;
  Truth truth;
  double deck_true = 0;
  PipelineConfig cfg;
  // The fused height map (metres above the floor, NaN = not load) and where its cells lie.
  std::vector<float> heights;
  int nx = 0, ny = 0;
  Eigen::Vector2f origin = Eigen::Vector2f::Zero();
  // The height map's cell at floor point (x, y); NaN off the grid.
  [[nodiscard]] float height_at(double x, double y) const {
    const int ix = static_cast<int>(std::floor((x - origin.x()) / cfg.heightmap_cell_m)),
              iy = static_cast<int>(std::floor((y - origin.y()) / cfg.heightmap_cell_m));
    if (ix < 0 || iy < 0 || ix >= nx || iy >= ny) return std::numeric_limits<float>::quiet_NaN();
    return heights[static_cast<std::size_t>(iy) * static_cast<std::size_t>(nx) + static_cast<std::size_t>(ix)];
  }
};

// The scene `body` (the JSON members after "format" and "name") on `arch`, measured.
Outcome measure_scene(const std::string& body, const Arch& arch, std::uint64_t seed = 7) {
  const std::string json = R"({"format": "palvol-scene/1", "name": "crafted", )" + body + "}";
  auto scene = sim::parse_scene(json, "crafted");
  EXPECT_TRUE(scene) << (scene ? "" : scene.error().message);
  if (!scene) return {};
  const Capture c = sim::simulate(arch, *scene, seed);
  auto g = arch.geometry();
  EXPECT_TRUE(g);
  Outcome r;
  r.cfg.working_volume = arch.working_volume;
  r.cfg.edge_lost_pixels = arch.effects.edge_dropout ? 1.0f : 0.0f;
  auto p = Pipeline::create(*g, r.cfg);
  EXPECT_TRUE(p);
  std::vector<FrameView> frames;
  for (const auto& cam : c.cameras) frames.push_back(cam.view());
  p->measure(frames, kAllMethods, r.m);
  const ImageView<const float> map = p->height_map();
  r.nx = map.width, r.ny = map.height, r.origin = p->grid_origin();
  for (int y = 0; y < map.height; ++y)
    for (int x = 0; x < map.width; ++x) r.heights.push_back(map.at(x, y));
  r.truth = scene->truth;
  r.deck_true = scene->deck_height_m;
  return r;
}

// The paper's arch with only its camera looking down.
Arch top_only_arch() {
  Arch a = paper_arch();
  std::erase_if(a.cameras, [](const ArchCamera& c) { return c.model.camera_to_world.linear()(2, 2) > -0.9; });
  return a;
}

// The paper's arch without its camera looking down.
Arch sides_only_arch() {
  Arch a = paper_arch();
  std::erase_if(a.cameras, [](const ArchCamera& c) { return c.model.camera_to_world.linear()(2, 2) < -0.9; });
  return a;
}

// The paper's side cameras as wide time-of-flight cameras (320 x 240 pixels, 70° x 55°), as the
// random arches draw them: a 2 cm bin of a side holds a handful of points.
Arch low_resolution_sides_arch() {
  Arch a = sides_only_arch();
  for (ArchCamera& c : a.cameras) {
    c.model.technology = Technology::TimeOfFlight;
    c.model.intrinsics = intrinsics_from_fov(320, 240, 70.0, 55.0);
    c.model.has_color = false;
    c.model.has_intensity = true;
    c.min_range_m = 0.1, c.max_range_m = 5.0;
  }
  return a;
}

// The paper's arch with its camera looking down raised to `height_m` (the random arches reach
// 3.5 m).
Arch paper_arch_top_at(double height_m) {
  Arch a = paper_arch();
  for (ArchCamera& c : a.cameras)
    if (c.model.camera_to_world.linear()(2, 2) < -0.9) c.model.camera_to_world.translation().z() = height_m;
  return a;
}

// The height map's L and W within `lw_mm` of the truth, and H within `h_mm`.
void expect_dimensions(const MethodResult& h, const Truth& truth, double lw_mm, double h_mm) {
  EXPECT_NEAR(h.dims.length_m * 1e3, truth.length_mm, lw_mm);
  EXPECT_NEAR(h.dims.width_m * 1e3, truth.width_mm, lw_mm);
  EXPECT_NEAR(h.dims.height_m * 1e3, truth.height_mm, h_mm);
}

std::string reasons(const Measurement& m) {
  char buf[256];
  return quality_text(m.reasons, buf);
}

// The deck measured within `tol_m` of `deck_m`, with how it was found when it is not.
void expect_deck(const Outcome& r, double deck_m, double tol_m) {
  EXPECT_NEAR(r.m.deck_height_m, deck_m, tol_m) << reasons(r.m) << " deck from " << deck_source_name(r.m.deck_source);
}

// A stack of boxes on an EUR pallet at the origin: 1.1 x 0.7 x 0.8 m in two columns with their
// faces 5 cm inside the pallet's ends.
constexpr const char* kLoad = R"("boxes": [{"at": [-0.275, 0, 0], "size": [0.55, 0.7, 0.8]},
                                          {"at": [0.275, 0, 0], "size": [0.55, 0.7, 0.8]}])";

void expect_goods_alone(const Outcome& r, double tol_mm = 25.0) {
  const MethodResult& h = r.m.result(VolumeMethod::HeightMap);
  ASSERT_TRUE(h.computed) << reasons(r.m);
  EXPECT_TRUE(r.m.valid()) << reasons(r.m);
  EXPECT_NEAR(h.dims.length_m * 1e3, r.truth.length_mm, tol_mm);
  EXPECT_NEAR(h.dims.width_m * 1e3, r.truth.width_mm, tol_mm);
  EXPECT_NEAR(h.dims.height_m * 1e3, r.truth.height_mm, 15.0);
  EXPECT_NEAR(h.volume_m3, r.truth.volume_m3, 0.04 * r.truth.volume_m3);
}

// A truck handle of real proportions, an upright slab 8 cm x 50 cm x 1.1 m standing on the truck
// 1 cm off the goods' end face, which overhangs the pallet's end by 2 cm: the clustering joins
// it to the goods, and its inner centimetres lie within the overhang allowance. What of it rises
// above the goods there is cut, and the rest costs at most the allowance in L.
TEST(GoodsApart, AHandleTouchingTheEndFaceIsNotGoods) {
  const Outcome r = measure_scene(R"("pallet": {"type": "eur", "lift_m": 0.05},
      "boxes": [{"at": [-0.285, 0, 0], "size": [0.57, 0.7, 0.8]}, {"at": [0.31, 0, 0], "size": [0.62, 0.7, 0.8]}],
      "clutter": [{"center": [0.67, 0, 0.75], "size": [0.08, 0.5, 1.1], "material": "painted_metal"}])",
                                  paper_arch());
  EXPECT_EQ(r.m.pallet_type, 0) << "the EUR outline";
  // The handle's foot stands 1 cm off the goods' end (x = 0.62 m), inside the gate (the pallet's
  // end, 0.60 m, plus the 6 cm allowance): up to the gate it is as good as an overhanging face,
  // and L may be up to 4 cm long, never more.
  const MethodResult& h = r.m.result(VolumeMethod::HeightMap);
  EXPECT_GE(h.dims.length_m * 1e3, r.truth.length_mm - 10.0);
  EXPECT_LE(h.dims.length_m * 1e3, r.truth.length_mm + 40.0 + 5.0);
  EXPECT_NEAR(h.dims.width_m * 1e3, r.truth.width_mm, 25.0);
  EXPECT_NEAR(h.dims.height_m * 1e3, r.truth.height_mm, 15.0);
  EXPECT_NEAR(h.volume_m3, r.truth.volume_m3, 0.04 * r.truth.volume_m3);
  EXPECT_TRUE(r.m.valid()) << reasons(r.m);
}

// An operator standing at the load's side with the torso against it: not goods, and the side he
// stands at is still measured (the camera on that side sees the goods above and beside him).
TEST(GoodsApart, AnOperatorLeaningOnTheSideIsNotGoods) {
  const Outcome r = measure_scene(R"("pallet": {"type": "eur", "lift_m": 0.05}, )" + std::string(kLoad) + R"(,
      "operator": {"position": [0.2, -0.58], "yaw_deg": 90})",
                                  paper_arch());
  expect_goods_alone(r);
}

// A forklift's mast, two uprights and a cross beam 0.2 m beyond the pallet's end, taller than
// the goods: outside the gate, so neither the load nor "out of view".
TEST(GoodsApart, AMastBeyondThePalletIsNotGoods) {
  const Outcome r = measure_scene(R"("pallet": {"type": "eur", "lift_m": 0.10}, )" + std::string(kLoad) + R"(,
      "clutter": [{"center": [0.85, 0.35, 1.1], "size": [0.1, 0.1, 2.2], "material": "painted_metal"},
                  {"center": [0.85, -0.35, 1.1], "size": [0.1, 0.1, 2.2], "material": "painted_metal"},
                  {"center": [0.85, 0, 1.9], "size": [0.1, 0.6, 0.1], "material": "painted_metal"}])",
                                  paper_arch());
  EXPECT_FALSE(r.m.reasons & kLoadOutOfView) << reasons(r.m);
  expect_goods_alone(r);
}

// Separate stacks with gaps between them, all on the pallet: every one is goods, not only the
// largest (the paper's rule).
TEST(GoodsApart, EveryStackOnThePalletIsGoods) {
  const Outcome r = measure_scene(R"("pallet": {"type": "eur", "lift_m": 0.05},
      "boxes": [{"at": [-0.4, -0.2, 0], "size": [0.35, 0.35, 0.9]},
                {"at": [0.05, -0.2, 0], "size": [0.4, 0.35, 0.5]},
                {"at": [0.4, 0.2, 0], "size": [0.35, 0.3, 0.3]}])",
                                  paper_arch());
  const MethodResult& h = r.m.result(VolumeMethod::HeightMap);
  EXPECT_NEAR(h.dims.length_m * 1e3, r.truth.length_mm, 25.0);
  EXPECT_NEAR(h.dims.width_m * 1e3, r.truth.width_mm, 25.0);
  EXPECT_GE(r.m.clusters, 3);
  EXPECT_NEAR(h.volume_m3, r.truth.volume_m3, 0.12 * r.truth.volume_m3) << "gaps narrower than a sample count as load";
}

// Four stacks with gaps between them, seen only from above: each side that only the top camera
// sees is placed at its edge, to about half a sample (~7 mm here) and a 5 mm cell each, not a
// whole sample inside it, and the gaps between the stacks stay gaps. The volume is checked on the
// footprint: against the boxes' own volume over the deck as measured (the deck's accuracy from
// above is another test's), within 4 % (2.5-3.3 % short on these seeds); taking only the pixels
// wholly on the goods, and each as a point, not its footprint, cost 4.8-5.7 %.
TEST(GoodsApart, TheTopCameraPlacesEachSideAtItsEdge) {
  struct B {
    double x, y, l, w, h;
  };
  const B boxes[] = {{-0.25, -0.17, 0.44, 0.29, 0.6},
                     {0.25, -0.17, 0.42, 0.3, 0.45},
                     {-0.25, 0.17, 0.44, 0.28, 0.5},
                     {0.25, 0.17, 0.4, 0.29, 0.3}};
  std::string json = R"("pallet": {"type": "eur", "lift_m": 0.0}, "boxes": [)";
  double area = 0;
  for (const B& b : boxes) {
    json += (area > 0 ? ", " : "") + std::string(R"({"at": [)") + std::to_string(b.x) + ", " + std::to_string(b.y) +
            R"(, 0], "size": [)" + std::to_string(b.l) + ", " + std::to_string(b.w) + ", " + std::to_string(b.h) + "]}";
    area += b.l * b.w;
  }
  json += "]";
  for (const std::uint64_t seed : {7u, 8u, 9u}) {
    SCOPED_TRACE("seed " + std::to_string(seed));
    const Outcome r = measure_scene(json, top_only_arch(), seed);
    const MethodResult& h = r.m.result(VolumeMethod::HeightMap);
    ASSERT_TRUE(h.computed) << reasons(r.m);
    EXPECT_NEAR(h.dims.length_m * 1e3, r.truth.length_mm, 20.0);
    EXPECT_NEAR(h.dims.width_m * 1e3, r.truth.width_mm, 20.0);
    const double over_measured_deck = r.truth.volume_m3 + area * (r.deck_true - r.m.deck_height_m);
    EXPECT_NEAR(h.volume_m3, over_measured_deck, 0.04 * over_measured_deck);
  }
}

// A very dark carton on top of the goods (IR albedo 0.05, as black as the paper's pallet to the
// ToF camera) on a black plastic pallet, seen only from above. Its weak returns are no pallet
// 40 cm above the deck: they are goods, and the rest of the load is measured around them (the
// dark pixels near the deck are the pallet for Algorithm 1, not the carton's). Taken wherever
// they were, they removed the carton and, through the pallet's height Algorithm 1 took from
// them, the box under it: 0.3 % of the volume was left. Its top's depth noise (σ ~3 cm) raised
// H by 10 cm until the height map weighed each cell by its noise. What is still wrong: the box's
// rim around the carton is partly lost (−18 % of the volume here).
TEST(GoodsApart, ADarkCartonAboveTheDeckIsGoods) {
  const Outcome r = measure_scene(R"("pallet": {"type": "plastic", "lift_m": 0.0},
      "boxes": [{"at": [0, 0, 0], "size": [0.8, 0.6, 0.4]},
                {"at": [0, 0, 0.4], "size": [0.6, 0.5, 0.25], "material": "dark_cardboard"}])",
                                  top_only_arch());
  const MethodResult& h = r.m.result(VolumeMethod::HeightMap);
  ASSERT_TRUE(h.computed) << reasons(r.m);
  EXPECT_TRUE(r.m.valid()) << reasons(r.m);
  expect_dimensions(h, r.truth, 15.0, 15.0);  // H: the carton on top counts, not its noise
  EXPECT_GE(h.volume_m3, 0.75 * r.truth.volume_m3);
}

// A low dark carton beside a box on the black pallet, seen only from above: its top, 30 cm above
// the deck, is as noisy as the deck (σ ≈ 9 cm at 2 m), so that its pixels alone lay within the
// band near the deck that a dark pixel's noise widens (3 cm + 6 σ), and it went with the deck (L
// short by the carton). Judged by the lower quartile of its neighbourhood it stands 30 cm up; the
// deck's noisy pixels, beside the goods too, stay on the deck.
TEST(GoodsApart, ALowDarkCartonIsNotTheDeck) {
  const Outcome r = measure_scene(R"("pallet": {"type": "plastic", "lift_m": 0.0},
      "boxes": [{"at": [-0.25, 0, 0], "size": [0.5, 0.6, 0.5]},
                {"at": [0.25, 0, 0], "size": [0.5, 0.6, 0.3], "material": "dark_cardboard"}])",
                                  top_only_arch());
  const MethodResult& h = r.m.result(VolumeMethod::HeightMap);
  ASSERT_TRUE(h.computed) << reasons(r.m);
  EXPECT_TRUE(r.m.valid()) << reasons(r.m);
  expect_dimensions(h, r.truth, 25.0, 15.0);  // L: the carton counts
  // The carton's own noise still costs a few per cent: its top's cells are noisy, and the rim
  // pixels with deck in their neighbourhoods go with the deck.
  EXPECT_NEAR(h.volume_m3, r.truth.volume_m3, 0.08 * r.truth.volume_m3);
}

// A dark carton topping a tower, above where the side cameras see its top: only the ToF camera
// looking down sees that top, with a depth noise of several centimetres (amplitude ~400), so that
// neighbouring pixels differ by more than the 3 cm that marks a mixed pixel. Taken as mixed, every
// one of them was dropped and the carton's top was lost with the tower's (10 % of the volume
// was left).
TEST(GoodsApart, ADarkCartonOnATowerIsSeenFromAbove) {
  const Outcome r = measure_scene(R"("pallet": {"type": "plastic", "lift_m": 0.0},
      "boxes": [{"at": [0, 0, 0], "size": [0.6, 0.5, 0.9]},
                {"at": [0, 0, 0.9], "size": [0.6, 0.5, 0.4], "material": "dark_cardboard"}])",
                                  paper_arch_top_at(3.3));
  const MethodResult& h = r.m.result(VolumeMethod::HeightMap);
  ASSERT_TRUE(h.computed) << reasons(r.m);
  EXPECT_TRUE(r.m.valid()) << reasons(r.m);
  // The noisy samples at its edges lie off the camera's axis, so their noise moves them sideways
  // too (by σ · tan θ, θ ≈ 9° here): L and W widen by up to a few centimetres.
  expect_dimensions(h, r.truth, 40.0, 15.0);  // H: the carton's top, not its noise
  // −1.9 % on x86-64, −3.3 % on aarch64: the noisy cells' decisions turn on the last bits of a float.
  EXPECT_NEAR(h.volume_m3, r.truth.volume_m3, 0.04 * r.truth.volume_m3);
}

// A tower on a wide box, off the top camera's axis, seen only from above: the tower hides a band
// of the box's top beyond it (its shadow: 0.6 m of drop, 0.3 m from the axis, 1.6 m under the
// camera, so about 11 cm). That band is the box's top running on under the shadow; taken as
// unseen cells inside the footprint, it took the mean of its neighbours, the tower's height
// spread into it (+5.5 % of the volume).
TEST(GoodsApart, WhatATowerShadowsIsTheSurfaceBeyondIt) {
  const Outcome r = measure_scene(R"("pallet": {"type": "eur", "lift_m": 0.0},
      "boxes": [{"at": [0, 0, 0], "size": [1.1, 0.7, 0.3]},
                {"at": [0.12, 0.04, 0.3], "size": [0.3, 0.25, 0.6]}])",
                                  top_only_arch());
  const MethodResult& h = r.m.result(VolumeMethod::HeightMap);
  ASSERT_TRUE(h.computed) << reasons(r.m);
  // Beyond the tower's far corner (0.27, 0.165), in its shadow: the box's top, 0.3 m above the deck.
  const double box_top = r.deck_true + 0.3;
  for (const double d : {0.02, 0.05, 0.08})
    EXPECT_NEAR(r.height_at(0.27 + d * 0.85, 0.165 + d * 0.5), box_top, 0.02) << d << " m beyond the corner";
  EXPECT_NEAR(h.dims.length_m * 1e3, r.truth.length_mm, 15.0);
  EXPECT_NEAR(h.dims.width_m * 1e3, r.truth.width_mm, 15.0);
  EXPECT_NEAR(h.volume_m3, r.truth.volume_m3, 0.04 * r.truth.volume_m3);
}

// A wooden EUR pallet seen only from above: the deck is measured on the rim the goods leave free
// (10 cm all round, which a 0.3 m load hides only partly), lift and all.
TEST(DeckFromAnyCamera, AWoodenPalletSeenOnlyFromAbove) {
  const Outcome r = measure_scene(R"("pallet": {"type": "eur", "lift_m": 0.08},
      "boxes": [{"at": [0, 0, 0], "size": [1.0, 0.6, 0.3]}])",
                                  top_only_arch());
  EXPECT_EQ(r.m.deck_source, DeckSource::TopRim) << reasons(r.m);
  EXPECT_FALSE(r.m.reasons & kDeckAssumed);
  EXPECT_NEAR(r.m.deck_height_m, r.deck_true, 0.01);
  const MethodResult& h = r.m.result(VolumeMethod::HeightMap);
  EXPECT_NEAR(h.dims.height_m * 1e3, r.truth.height_mm, 12.0);
  // The top camera alone (176 x 144 samples, ~1.3 cm apart at the deck) places the sides to
  // about half a sample: a few per cent of this load's footprint.
  EXPECT_NEAR(h.volume_m3, r.truth.volume_m3, 0.05 * r.truth.volume_m3);
}

// The same load covering the whole deck, seen only from above: no camera sees the deck, so its
// height is the type's nominal one, and the result says so without being refused.
TEST(DeckFromAnyCamera, AHiddenDeckIsAssumedAndSaysSo) {
  const Outcome r = measure_scene(R"("pallet": {"type": "eur", "lift_m": 0.0},
      "boxes": [{"at": [0, 0, 0], "size": [1.2, 0.8, 0.5]}])",
                                  top_only_arch());
  EXPECT_TRUE(r.m.reasons & kDeckAssumed) << reasons(r.m);
  EXPECT_TRUE(r.m.valid()) << "deck-assumed alone does not make the result invalid";
  EXPECT_NEAR(r.m.deck_height_m, r.cfg.pallet_types[0].height_m, 1e-6);
}

// Goods on a slip sheet (no pallet): the side cameras see one face down to the floor, no blocks,
// so the deck is the floor, not 144 mm above it.
TEST(DeckFromAnyCamera, ASlipSheetHasItsDeckOnTheFloor) {
  const Outcome r = measure_scene(R"("pallet": {"type": "none", "lift_m": 0.0},
      "boxes": [{"at": [0, 0, 0], "size": [1.1, 0.75, 0.6]}])",
                                  paper_arch());
  EXPECT_LT(r.m.deck_height_m, 0.02) << reasons(r.m) << " deck from " << deck_source_name(r.m.deck_source);
  ASSERT_GE(r.m.pallet_type, 0);
  EXPECT_LT(r.cfg.pallet_types[static_cast<std::size_t>(r.m.pallet_type)].height_m, kSlipSheetMaxHeight);
  const MethodResult& h = r.m.result(VolumeMethod::HeightMap);
  EXPECT_NEAR(h.dims.height_m * 1e3, r.truth.height_mm, 15.0);
  EXPECT_NEAR(h.volume_m3, r.truth.volume_m3, 0.04 * r.truth.volume_m3);
}

// A pallet on the floor with the same load: its blocks and openings say pallet, not sheet.
TEST(DeckFromAnyCamera, APalletOnTheFloorIsNotASlipSheet) {
  const Outcome r = measure_scene(R"("pallet": {"type": "eur", "lift_m": 0.0},
      "boxes": [{"at": [0, 0, 0], "size": [1.1, 0.75, 0.6]}])",
                                  paper_arch());
  EXPECT_NEAR(r.m.deck_height_m, r.deck_true, 0.01) << reasons(r.m);
  EXPECT_EQ(r.m.deck_source, DeckSource::SideFaces);
}

// Goods on a slip sheet seen only from the sides, in two stacks whose faces stand 7 cm apart in
// depth: each bin of a side is judged against the face above it, so the deeper stack's bottom is
// no opening between blocks.
TEST(DeckFromAnyCamera, StacksOnASlipSheetSeenFromTheSidesStandOnTheFloor) {
  const Outcome r = measure_scene(R"("pallet": {"type": "none", "lift_m": 0.0},
      "boxes": [{"at": [-0.3, 0, 0], "size": [0.58, 0.76, 0.7]},
                {"at": [0.3, 0.0, 0], "size": [0.58, 0.62, 0.9]}])",
                                  low_resolution_sides_arch());
  EXPECT_LT(r.m.deck_height_m, 0.02) << reasons(r.m) << " deck from " << deck_source_name(r.m.deck_source);
  EXPECT_NEAR(r.m.result(VolumeMethod::HeightMap).dims.height_m * 1e3, r.truth.height_mm, 15.0);
}

// One box on a slip sheet under the same cameras: the old test's 15 mm band of the top board
// held one or two points per bin, too few to see a face in.
TEST(DeckFromAnyCamera, ASlipSheetUnderLowResolutionCamerasHasItsDeckOnTheFloor) {
  const Outcome r = measure_scene(R"("pallet": {"type": "none", "lift_m": 0.0},
      "boxes": [{"at": [0, 0, 0], "size": [1.1, 0.75, 0.6]}])",
                                  low_resolution_sides_arch());
  expect_deck(r, 0.0, 0.02);
}

// The same box on an EUR pallet resting on the floor: blocks, not a sheet.
TEST(DeckFromAnyCamera, APalletUnderLowResolutionCamerasIsNotASlipSheet) {
  const Outcome r = measure_scene(R"("pallet": {"type": "eur", "lift_m": 0.0},
      "boxes": [{"at": [0, 0, 0], "size": [1.1, 0.75, 0.6]}])",
                                  low_resolution_sides_arch());
  expect_deck(r, r.deck_true, 0.012);
}

// Goods overhanging an EUR pallet by 3 cm on every side, seen only from the sides: the faces
// above stand nearer than the blocks, and the openings between the blocks still say pallet.
TEST(DeckFromAnyCamera, GoodsOverhangingAPalletDoNotMakeItASlipSheet) {
  const Outcome r = measure_scene(R"("pallet": {"type": "eur", "lift_m": 0.0},
      "boxes": [{"at": [0, 0, 0], "size": [1.26, 0.86, 0.7]}])",
                                  low_resolution_sides_arch());
  expect_deck(r, r.deck_true, 0.012);
}

// A pallet a truck lifts 2.5 cm, whose bottom edge reads as resting on the floor: seen from above
// through an opening, its bottom board's top stands 47 mm up, below the band that looks for
// blocks, so the openings stay open and it is not taken for goods on a slip sheet (144 mm low).
TEST(DeckFromAnyCamera, APalletLiftedALittleIsNotASlipSheet) {
  const Outcome r = measure_scene(R"("pallet": {"type": "eur", "lift_m": 0.025},
      "boxes": [{"at": [0, 0, 0], "size": [1.1, 0.75, 0.6]}])",
                                  low_resolution_sides_arch());
  expect_deck(r, r.deck_true, 0.03);
}

// Seen only from the sides, the goods on an EUR pallet (near its whole deck, taller than the
// side cameras) show two long faces and the floor before them, not their inside: that an outline
// would leave unseen is no sign it is too large. The pallet's bottom boards run its whole length
// on both sides, so it is found lengthwise and whole, and the goods are not cut to a half
// pallet's outline.
TEST(DeckFromAnyCamera, APalletSeenOnlyFromTheSidesIsFoundWhole) {
  const Outcome r = measure_scene(R"("pallet": {"type": "eur", "lift_m": 0.03},
      "boxes": [{"at": [-0.295, 0, 0], "size": [0.59, 0.78, 1.45]},
                {"at": [0.295, 0, 0], "size": [0.59, 0.78, 1.45]}])",
                                  sides_only_arch());
  ASSERT_EQ(r.m.pallet_type, 0) << reasons(r.m);
  EXPECT_LT(std::abs(std::remainder(r.m.pallet_yaw_rad, std::numbers::pi)), 0.05);
  const MethodResult& h = r.m.result(VolumeMethod::HeightMap);
  EXPECT_NEAR(h.dims.length_m * 1e3, r.truth.length_mm, 25.0) << reasons(r.m);
  EXPECT_NEAR(h.dims.width_m * 1e3, r.truth.width_mm, 25.0);
}

// Under cameras that only look down, goods that reach the edge of the image go on where nothing
// sees them: flagged, not measured short. A load that stays inside the image is not.
TEST(OutOfView, GoodsLeavingTheTopCamerasImageAreFlagged) {
  const Outcome tall = measure_scene(R"("pallet": {"type": "eur", "lift_m": 0.05},
      "boxes": [{"at": [0, 0, 0], "size": [1.2, 0.8, 1.3]}])",
                                     top_only_arch());
  EXPECT_TRUE(tall.m.reasons & kLoadOutOfView) << reasons(tall.m);
  const Outcome low = measure_scene(R"("pallet": {"type": "eur", "lift_m": 0.05},
      "boxes": [{"at": [0, 0, 0], "size": [1.0, 0.6, 0.3]}])",
                                    top_only_arch());
  EXPECT_TRUE(low.m.valid()) << reasons(low.m);
}

// Goods whose pallet returns no depth (here none is rendered at all: the boxes' bottoms are 0.2 m
// above the floor): the side cameras' lowest edge is the goods' bottom, with one face above it and
// no blocks, so it is the deck itself, not a pallet's underside 0.2 m up.
TEST(DeckFromAnyCamera, AnUnseenPalletLeavesTheGoodsBottomAsTheDeck) {
  const Outcome r = measure_scene(R"("pallet": {"type": "none", "lift_m": 0.0},
      "boxes": [{"at": [0, 0, 0.2], "size": [1.1, 0.75, 0.6]}])",
                                  paper_arch());
  EXPECT_EQ(r.m.deck_source, DeckSource::SideFaces) << reasons(r.m);
  EXPECT_NEAR(r.m.deck_height_m, 0.2, 0.012) << reasons(r.m);
  EXPECT_NEAR(r.m.result(VolumeMethod::HeightMap).dims.height_m, 0.6, 0.015);
}

}  // namespace
}  // namespace palvol
