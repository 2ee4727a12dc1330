// The load's placement on the pallet (pipeline/src/placement.cpp, docs/pipeline.md "Where the load
// stands on the pallet"): hand-computed geometry of a rectangle offset and turned on a pallet that
// is itself turned, then simulated scenes against the truth the scene's boxes give
// (docs/scene-format.md, "Truth").
#include "palvol/hal/arch.hpp"
#include "palvol/hal/sim/random_scene.hpp"
#include "palvol/hal/sim/renderer.hpp"
#include "palvol/hal/sim/scene.hpp"
#include "palvol/pipeline/pipeline.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <numbers>
#include <string>
#include <utility>
#include <vector>

namespace palvol {
namespace {

constexpr float kPi = std::numbers::pi_v<float>;
constexpr float kDeg = kPi / 180.0f;

// A rectangle footprint of l x w centred at `centre`, its length along `yaw`, painted into a grid
// of `cell` m from `origin`: every cell whose centre lies inside.
struct Grid {
  int nx = 400, ny = 400;
  float cell = 0.005f;
  Eigen::Vector2f origin{-1.0f, -1.0f};
  std::vector<std::uint8_t> cells = std::vector<std::uint8_t>(static_cast<std::size_t>(nx) * ny, 0);
  void paint(Eigen::Vector2f centre, float yaw, float l, float w) {
    const Eigen::Vector2f u(std::cos(yaw), std::sin(yaw)), v(-std::sin(yaw), std::cos(yaw));
    for (int y = 0; y < ny; ++y)
      for (int x = 0; x < nx; ++x) {
        const Eigen::Vector2f d =
            origin + Eigen::Vector2f(static_cast<float>(x) + 0.5f, static_cast<float>(y) + 0.5f) * cell - centre;
        if (std::abs(d.dot(u)) <= l / 2 && std::abs(d.dot(v)) <= w / 2) cells[static_cast<std::size_t>(y) * nx + x] = 1;
      }
  }
  [[nodiscard]] imgproc::ConstMask mask() const { return {cells.data(), nx, ny, nx}; }
};

// A pallet of 1.2 x 0.8 m at (0.1, -0.05), turned 10°; a load of 0.6 x 0.4 m placed on it at
// `offset` (the pallet's frame), turned `rot` against it.
struct Case {
  Eigen::Vector2f offset;
  float rot;
  std::array<float, 4> overhang;  // hand-computed below
};
const Eigen::Vector2f kPalletCentre(0.1f, -0.05f);
constexpr float kPalletYaw = 10 * kDeg;

Dimensions load_in_world(const Case& c) {
  const Eigen::Vector2f u(std::cos(kPalletYaw), std::sin(kPalletYaw)), v(-std::sin(kPalletYaw), std::cos(kPalletYaw));
  Dimensions d;
  d.center = kPalletCentre + c.offset.x() * u + c.offset.y() * v;
  d.yaw_rad = kPalletYaw + c.rot;
  d.length_m = 0.6f;
  d.width_m = 0.4f;
  return d;
}

// The load's half extents in the pallet's frame: 0.3 cos r + 0.2 sin r along x, 0.3 sin r + 0.2 cos r across.
// (0.35, 0.25) turned 20°: x reaches 0.35 + 0.3503 = 0.7003 (0.1003 beyond +0.6), y 0.25 + 0.2905 = 0.5405
// (0.1405 beyond +0.4); (-0.4, -0.3) turned -35°: x reaches -0.4 - 0.3605 = -0.7605 (0.1605 beyond -0.6),
// y -0.3 - 0.3359 = -0.6359 (0.2359 beyond -0.4).
const Case kCases[] = {
    {{0.35f, 0.25f}, 20 * kDeg, {0.1003f, 0, 0.1405f, 0}},
    {{-0.4f, -0.3f}, -35 * kDeg, {0, 0.1605f, 0, 0.2359f}},
    {{0.0f, 0.0f}, 0.0f, {0, 0, 0, 0}},
};

TEST(Placement, OffsetRotationAndOverhangOfATurnedRectangleOnATurnedPallet) {
  for (const Case& c : kCases) {
    SCOPED_TRACE(c.rot / kDeg);
    const Dimensions d = load_in_world(c);
    Grid g;
    g.paint(d.center, d.yaw_rad, d.length_m, d.width_m);
    const Measurement::Placement p = place_load(d, g.mask(), g.origin, g.cell, kPalletCentre, kPalletYaw, 1.2f, 0.8f);
    EXPECT_TRUE(p.known);
    EXPECT_NEAR(p.offset_m.x(), c.offset.x(), 1e-5f);
    EXPECT_NEAR(p.offset_m.y(), c.offset.y(), 1e-5f);
    EXPECT_NEAR(p.rotation_rad, c.rot, 1e-5f);
    // From the cells, whose centres inside the rectangle come short of it: by at most half a cell
    // along an edge, and at a corner turned against the grid by up to (1 + 1/√2) cells (the nearest
    // cell centre inside a right-angled wedge). Never beyond it.
    for (int k = 0; k < 4; ++k) {
      EXPECT_LE(p.overhang_m[static_cast<std::size_t>(k)], c.overhang[static_cast<std::size_t>(k)] + 1e-5f) << k;
      EXPECT_NEAR(p.overhang_m[static_cast<std::size_t>(k)], c.overhang[static_cast<std::size_t>(k)], 1.71f * g.cell) << k;
    }
    // From the rectangle's corners (no footprint): exact.
    const Measurement::Placement r = place_load(d, {}, g.origin, g.cell, kPalletCentre, kPalletYaw, 1.2f, 0.8f);
    for (int k = 0; k < 4; ++k)
      EXPECT_NEAR(r.overhang_m[static_cast<std::size_t>(k)], c.overhang[static_cast<std::size_t>(k)], 2e-4f) << k;
  }
}

// A rectangle's direction is a line's: turned half a turn it is the same load; the rotation is
// folded into (-90°, 90°].
TEST(Placement, RotationIsFoldedIntoPlusMinusAQuarterTurn) {
  Dimensions d = load_in_world(kCases[0]);
  const auto rotation = [&](float yaw) {
    d.yaw_rad = yaw;
    return place_load(d, {}, {}, 0.005f, kPalletCentre, kPalletYaw, 1.2f, 0.8f).rotation_rad;
  };
  EXPECT_NEAR(rotation(kPalletYaw + 20 * kDeg + kPi), 20 * kDeg, 1e-5f);
  EXPECT_NEAR(rotation(kPalletYaw + 20 * kDeg - kPi), 20 * kDeg, 1e-5f);
  EXPECT_NEAR(rotation(kPalletYaw - 95 * kDeg), 85 * kDeg, 1e-5f);
  EXPECT_NEAR(rotation(kPalletYaw + 95 * kDeg), -85 * kDeg, 1e-5f);
  EXPECT_NEAR(rotation(kPalletYaw - 90 * kDeg), 90 * kDeg, 1e-5f);
}

// ---------------------------------------------------------------------------------------------
// Simulated scenes: measured on the paper's arch with every sensor effect, against the truth.

struct Measured {
  Measurement m;
  Truth truth;
  Measurement::Placement on_true_pallet;  // the measured load placed on the scene's own pallet
};

Measured measure(const sim::Scene& scene, const Arch& arch, std::uint64_t seed) {
  const Capture c = sim::simulate(arch, scene, seed);
  auto g = arch.geometry();
  EXPECT_TRUE(g);
  PipelineConfig cfg;
  cfg.working_volume = arch.working_volume;
  cfg.edge_lost_pixels = arch.effects.edge_dropout ? 1.0f : 0.0f;
  auto p = Pipeline::create(*g, cfg);
  EXPECT_TRUE(p) << (p ? "" : p.error().message);
  std::vector<FrameView> frames;
  for (const auto& cam : c.cameras) frames.push_back(cam.view());
  Measured r;
  p->measure(frames, kAllMethods, r.m);
  r.truth = scene.truth;
  if (scene.pallet && r.m.result(VolumeMethod::HeightMap).computed)
    r.on_true_pallet =
        place_load(r.m.result(VolumeMethod::HeightMap).dims, p->footprint(), p->grid_origin(), cfg.heightmap_cell_m,
                   scene.pallet->center.cast<float>(), static_cast<float>(scene.pallet->yaw_rad),
                   static_cast<float>(scene.pallet->length_m), static_cast<float>(scene.pallet->width_m));
  return r;
}

sim::Scene scene_of(const std::string& json) {
  auto s = sim::parse_scene(json, "placement.json");
  EXPECT_TRUE(s) << (s ? "" : s.error().message);
  return s ? *s : sim::Scene{};
}

void expect_placement(const Measurement::Placement& p, const Truth& truth, float offset_mm, float rotation_deg,
                      float overhang_mm) {
  ASSERT_TRUE(truth.placement);
  const PlacementTruth& t = *truth.placement;
  ASSERT_TRUE(p.known);
  EXPECT_NEAR(1000.0f * p.offset_m.x(), t.offset_mm.x(), offset_mm);
  EXPECT_NEAR(1000.0f * p.offset_m.y(), t.offset_mm.y(), offset_mm);
  EXPECT_NEAR(p.rotation_rad / kDeg, t.rotation_deg, rotation_deg);
  for (std::size_t k = 0; k < 4; ++k) EXPECT_NEAR(1000.0f * p.overhang_m[k], t.overhang_mm[k], overhang_mm) << "side " << k;
}

// A box turned 12° and set off-centre on a wooden EUR pallet turned 5°, reaching 36.6 mm over its
// +y side (hand: 0.06 + 0.4 sin 12° + 0.3 cos 12° = 0.4366 m against 0.4 m); one long box turned
// -8° reaching 30.4 mm over -x (0.15 + 0.45 cos 8° + 0.25 sin 8° = 0.6304 m against 0.6 m).
TEST(Placement, SimulatedOffsetTurnedAndOverhangingLoadsAgainstTheirTruth) {
  const Arch arch = paper_arch();
  const sim::Scene a = scene_of(R"({"format": "palvol-scene/1", "name": "placed",
    "pallet": {"type": "eur", "center": [0.05, -0.03], "yaw_deg": 5, "lift_m": 0.05}, "truck": true,
    "boxes": [{"at": [0.1, 0.06, 0], "size": [0.8, 0.6, 0.5], "yaw_deg": 12}]})");
  ASSERT_TRUE(a.truth.placement);
  EXPECT_NEAR(a.truth.placement->overhang_mm[2], 36.6, 0.1);
  EXPECT_NEAR(a.truth.placement->rotation_deg, 12.0, 1e-6);
  const sim::Scene b = scene_of(R"({"format": "palvol-scene/1", "name": "overhang",
    "pallet": {"type": "plastic", "center": [0.0, 0.02], "yaw_deg": -4, "lift_m": 0.05}, "truck": true,
    "boxes": [{"at": [-0.15, -0.05, 0], "size": [0.9, 0.5, 0.4], "yaw_deg": -8}]})");
  ASSERT_TRUE(b.truth.placement);
  EXPECT_NEAR(b.truth.placement->overhang_mm[1], 30.4, 0.1);
  for (std::uint64_t seed : {1u, 2u}) {
    SCOPED_TRACE(seed);
    for (const sim::Scene* s : {&a, &b}) {
      SCOPED_TRACE(s->name);
      const Measured r = measure(*s, arch, seed);
      EXPECT_TRUE(r.m.valid());
      ASSERT_EQ(r.m.pallet_type, 0);  // the EUR outline
      // The measured load on the scene's own pallet: the height map's rectangle and footprint, whose
      // sides on a turned box are within 15 mm (13 mm at worst here; docs/pipeline.md, "What is not
      // reached yet").
      expect_placement(r.on_true_pallet, r.truth, 15.0f, 1.0f, 15.0f);
      // On the pallet the pipeline found: its outline fit's 2.5 cm cells and 1.25° steps
      // (docs/pipeline.md, "Where it stands") come in too (27 mm, 1.4° and 17 mm at worst here).
      expect_placement(r.m.placement, r.truth, 30.0f, 1.5f, 20.0f);
    }
  }
}

// The errors of a placement against the truth: the offset's (mm, its length), the rotation's (°)
// and the worst side's overhang (mm).
struct Errors {
  double offset = 0, rotation = 0, overhang = 0;
};
Errors errors(const Measurement::Placement& p, const PlacementTruth& t) {
  Errors e;
  e.offset = (1000.0 * p.offset_m.cast<double>() - t.offset_mm).norm();
  e.rotation = std::abs(std::remainder(p.rotation_rad / kDeg - t.rotation_deg, 180.0));
  for (std::size_t k = 0; k < 4; ++k) e.overhang = std::max(e.overhang, std::abs(1000.0 * p.overhang_m[k] - t.overhang_mm[k]));
  return e;
}

double median(std::vector<double> v) {
  std::nth_element(v.begin(), v.begin() + static_cast<std::ptrdiff_t>(v.size() / 2), v.end());
  return v[v.size() / 2];
}

// Random scenes (docs/simulator.md): every arch class, pallet kind and kind of goods. Where the
// result is valid and the pallet found is the drawn one's size, the placement against the truth,
// as medians over the scenes: today's level (seeds 20000-20015: 11 scenes; on the scene's own
// pallet 11.9 mm, 0.53°, 7.3 mm; on the pallet found 48 mm, 2.1°, 5.4 mm), not a target.
TEST(Placement, RandomScenesHoldTodaysLevel) {
  std::vector<double> offset[2], rotation[2], overhang[2];  // [0]: on the scene's pallet, [1]: on the one found
  for (std::uint64_t seed = 20000; seed < 20016; ++seed) {
    const sim::RandomScene rs = sim::draw_random_scene(seed);
    Capture c;
    sim::ArchRenderer(rs.arch).render(rs.scene, rs.seed, c);
    auto g = rs.arch.geometry();
    ASSERT_TRUE(g);
    PipelineConfig cfg;
    cfg.working_volume = rs.arch.working_volume;
    auto p = Pipeline::create(*g, cfg);
    ASSERT_TRUE(p);
    std::vector<FrameView> frames;
    for (const auto& cam : c.cameras) frames.push_back(cam.view());
    Measurement m;
    p->measure(frames, kAllMethods, m);
    ASSERT_TRUE(rs.scene.pallet && rs.scene.truth.placement);
    const PalletType* t = m.pallet_type >= 0 ? &cfg.pallet_types[static_cast<std::size_t>(m.pallet_type)] : nullptr;
    EXPECT_EQ(m.placement.known, t && t->height_m >= kSlipSheetMaxHeight && m.result(m.best).computed);
    if (!m.placement.known || !m.valid() || !rs.scene.truth.expect_valid.value_or(true) ||
        std::abs(t->length_m - rs.draw.pallet_length_m) > 1e-3 || std::abs(t->width_m - rs.draw.pallet_width_m) > 1e-3)
      continue;
    const sim::PalletOutline& po = *rs.scene.pallet;
    const Errors own =
        errors(place_load(m.result(m.best).dims, p->footprint(), p->grid_origin(), cfg.heightmap_cell_m, po.center.cast<float>(),
                          static_cast<float>(po.yaw_rad), static_cast<float>(po.length_m), static_cast<float>(po.width_m)),
               *rs.scene.truth.placement);
    const Errors found = errors(m.placement, *rs.scene.truth.placement);
    for (const auto& [k, e] : {std::pair{0, own}, std::pair{1, found}}) {
      offset[k].push_back(e.offset);
      rotation[k].push_back(e.rotation);
      overhang[k].push_back(e.overhang);
    }
  }
  ASSERT_GE(offset[0].size(), 9u);
  EXPECT_LE(median(offset[0]), 20.0);
  EXPECT_LE(median(rotation[0]), 1.0);
  EXPECT_LE(median(overhang[0]), 15.0);
  EXPECT_LE(median(offset[1]), 70.0);
  EXPECT_LE(median(rotation[1]), 3.0);
  EXPECT_LE(median(overhang[1]), 30.0);
}

// Goods on the floor with no pallet under them: the outline found is a slip sheet's (the goods' own;
// no camera sees a 2 mm sheet), and the placement is unknown.
TEST(Placement, UnknownWithoutAPallet) {
  const sim::Scene s = scene_of(R"({"format": "palvol-scene/1", "name": "floor",
    "pallet": {"type": "none", "lift_m": 0}, "boxes": [{"at": [0, 0, 0], "size": [0.5, 0.4, 0.4]}]})");
  EXPECT_FALSE(s.truth.placement);
  const Measured r = measure(s, paper_arch(), 1);
  ASSERT_TRUE(r.m.pallet_type < 0 ||
              PipelineConfig{}.pallet_types[static_cast<std::size_t>(r.m.pallet_type)].height_m < kSlipSheetMaxHeight);
  EXPECT_FALSE(r.m.placement.known);
  EXPECT_EQ(r.m.placement.overhang_m, (std::array<float, 4>{}));
}

}  // namespace
}  // namespace palvol
