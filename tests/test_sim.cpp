// Unit tests for the simulated arch (hal/sim): scene truth and validation, the arch file, and the
// sensor models' documented contracts. Expected values come from geometry worked out by hand in
// the comments (box corners, ray/plane intersections, shadow edges), not from the simulator.
#include "palvol/hal/arch.hpp"
#include "palvol/hal/sim/renderer.hpp"
#include "palvol/hal/sim/scene.hpp"

#include <gtest/gtest.h>

#include "test_support.hpp"

#include <unistd.h>
#include <algorithm>
#include <atomic>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <numbers>
#include <random>
#include <string>
#include <vector>

namespace palvol::sim {
namespace {

namespace fs = std::filesystem;
using palvol::testing::TempFile;
constexpr double kPi = std::numbers::pi;
double deg(double d) { return d * kPi / 180.0; }

::testing::AssertionResult contains(const std::string& haystack, const std::string& needle) {
  if (haystack.find(needle) != std::string::npos) return ::testing::AssertionSuccess();
  return ::testing::AssertionFailure() << "\"" << haystack << "\" does not contain \"" << needle << "\"";
}

// A scene document: `pallet` and `boxes` are JSON fragments; `extra` adds top-level fields.
std::string scene_json(const std::string& pallet, const std::string& boxes, const std::string& extra = "") {
  return R"({"format": "palvol-scene/1", "name": "unit", "pallet": )" + pallet + R"(, "boxes": [)" + boxes + "]" +
         (extra.empty() ? "" : ", " + extra) + "}";
}
const std::string kPlasticPallet = R"({"type": "plastic", "center": [0, 0], "lift_m": 0.05})";

Scene parse_ok(const std::string& json) {
  auto s = parse_scene(json, "inline");
  EXPECT_TRUE(s.has_value()) << (s ? "" : s.error().message);
  if (!s) return Scene{};
  return *s;
}

std::string parse_error(const std::string& json) {
  auto s = parse_scene(json, "inline");
  EXPECT_FALSE(s.has_value()) << "the scene was accepted";
  return s ? std::string() : s.error().message;
}

// ---------------------------------------------------------------------------------------------
// Scene truth

TEST(SceneTruth, TwoStackedBoxesOneRotatedSumVolumesAndSpanTheBottomBox) {
  // Box A 0.8 x 0.6 x 0.3 on the deck; box B 0.3 x 0.2 x 0.2 on top of A, yawed 30°. B's footprint
  // reaches at most its half-diagonal sqrt(0.15² + 0.1²) = 0.18 m from the centre, inside A's
  // 0.4 x 0.3 half-extents, so the load's footprint is A's: L = 800, W = 600; H = 0.3 + 0.2.
  // V = 0.8·0.6·0.3 + 0.3·0.2·0.2 = 0.144 + 0.012 = 0.156 m³. Deck = lift 0.05 + pallet 0.144.
  const Scene s = parse_ok(scene_json(kPlasticPallet, R"({"at": [0, 0, 0], "size": [0.8, 0.6, 0.3]},
      {"at": [0, 0, 0.3], "size": [0.3, 0.2, 0.2], "yaw_deg": 30})"));
  EXPECT_NEAR(s.deck_height_m, 0.194, 1e-12);
  EXPECT_NEAR(s.truth.volume_m3, 0.156, 1e-12);
  EXPECT_NEAR(s.truth.length_mm, 800.0, 1e-6);
  EXPECT_NEAR(s.truth.width_mm, 600.0, 1e-6);
  EXPECT_NEAR(s.truth.height_mm, 500.0, 1e-6);
  ASSERT_EQ(s.truth.boxes.size(), 2u);
  EXPECT_NEAR(s.truth.boxes[1].yaw_deg, 30.0, 1e-9);
  EXPECT_NEAR((s.truth.boxes[1].size - Eigen::Vector3d(0.3, 0.2, 0.2)).norm(), 0.0, 1e-12);
  // B's centre: deck 0.194 + A's 0.3 + half of B's 0.2.
  EXPECT_NEAR((s.truth.boxes[1].center - Eigen::Vector3d(0, 0, 0.594)).norm(), 0.0, 1e-12);
  EXPECT_NEAR((s.truth.boxes[0].center - Eigen::Vector3d(0, 0, 0.344)).norm(), 0.0, 1e-12);
}

TEST(SceneTruth, SingleBoxYawed30DegHasItsOwnSidesAsLengthAndWidth) {
  const Scene s = parse_ok(scene_json(kPlasticPallet, R"({"at": [0.05, -0.02, 0], "size": [0.6, 0.4, 0.35], "yaw_deg": 30})"));
  EXPECT_NEAR(s.truth.volume_m3, 0.6 * 0.4 * 0.35, 1e-12);
  EXPECT_NEAR(s.truth.length_mm, 600.0, 0.01);  // the brute-force angle search is refined to 0.0005°
  EXPECT_NEAR(s.truth.width_mm, 400.0, 0.01);
  EXPECT_NEAR(s.truth.height_mm, 350.0, 1e-6);
  ASSERT_EQ(s.truth.boxes.size(), 1u);
  EXPECT_NEAR(s.truth.boxes[0].yaw_deg, 30.0, 1e-9);
  EXPECT_NEAR((s.truth.boxes[0].center - Eigen::Vector3d(0.05, -0.02, 0.194 + 0.175)).norm(), 0.0, 1e-12);
}

TEST(SceneTruth, TiltedBoxHeightAndFootprintFollowFromItsRotatedCorners) {
  // A 0.4 (x) x 0.3 (y) x 0.2 (z) box leaned 20° about its own x axis: the y-z cross-section's
  // vertical extent is 0.3·sin20° + 0.2·cos20° and its horizontal extent 0.3·cos20° + 0.2·sin20°;
  // x stays 0.4. "at" is the lowest point, on the deck.
  const double t = deg(20);
  const double h = 0.3 * std::sin(t) + 0.2 * std::cos(t);   // 0.29054
  const double wy = 0.3 * std::cos(t) + 0.2 * std::sin(t);  // 0.35030
  const Scene s = parse_ok(scene_json(kPlasticPallet, R"({"at": [0, 0, 0], "size": [0.4, 0.3, 0.2], "tilt_deg": 20})"));
  EXPECT_NEAR(s.truth.volume_m3, 0.4 * 0.3 * 0.2, 1e-12);
  EXPECT_NEAR(s.truth.height_mm, h * 1000.0, 1e-6);
  EXPECT_NEAR(s.truth.length_mm, 400.0, 0.01);
  EXPECT_NEAR(s.truth.width_mm, wy * 1000.0, 0.01);
  ASSERT_EQ(s.truth.boxes.size(), 1u);
  EXPECT_NEAR(s.truth.boxes[0].center.z(), 0.194 + h / 2.0, 1e-12);
}

TEST(SceneTruth, BoxPositionsAreInThePalletFrame) {
  // Pallet centred at (0.1, -0.05), yawed 20°, lifted 0.08 m: a box at (0.3, 0, 0) of the pallet
  // frame sits at centre + R(20°)·(0.3, 0), on the deck 0.08 + 0.144 up, yawed with the pallet.
  const Scene s = parse_ok(scene_json(R"({"type": "eur", "center": [0.1, -0.05], "yaw_deg": 20, "lift_m": 0.08})",
                                      R"({"at": [0.3, 0, 0], "size": [0.2, 0.2, 0.2]})"));
  EXPECT_NEAR(s.deck_height_m, 0.224, 1e-12);
  ASSERT_EQ(s.truth.boxes.size(), 1u);
  const Eigen::Vector3d c = s.truth.boxes[0].center;
  EXPECT_NEAR(c.x(), 0.1 + 0.3 * std::cos(deg(20)), 1e-12);
  EXPECT_NEAR(c.y(), -0.05 + 0.3 * std::sin(deg(20)), 1e-12);
  EXPECT_NEAR(c.z(), 0.224 + 0.1, 1e-12);
  EXPECT_NEAR(s.truth.boxes[0].yaw_deg, 20.0, 1e-9);
  EXPECT_NEAR(s.truth.height_mm, 200.0, 1e-6);
}

TEST(SceneTruth, WithoutAPalletTheDeckIsTheLift) {
  const Scene s = parse_ok(scene_json(R"({"type": "none", "lift_m": 0.0})", R"({"at": [0, 0, 0], "size": [0.5, 0.5, 0.5]})"));
  EXPECT_NEAR(s.deck_height_m, 0.0, 1e-12);
  EXPECT_NEAR(s.truth.boxes[0].center.z(), 0.25, 1e-12);
  for (const Solid& solid : s.solids) EXPECT_NE(solid.role, Solid::Role::Pallet);
}

// ---------------------------------------------------------------------------------------------
// Scene validation: every error names the source and the field.

TEST(SceneValidation, OverlappingSkewedBoxesNameBothBoxes) {
  // B is yawed 30° and leaned 10°, so no edge of B is parallel to one of A's; B's centre is 0.2 m
  // from A's with both 0.4 m wide: they share a 0.2 m slab.
  const std::string e = parse_error(scene_json(kPlasticPallet, R"({"at": [0, 0, 0], "size": [0.4, 0.4, 0.4]},
      {"at": [0.2, 0, 0], "size": [0.4, 0.4, 0.4], "yaw_deg": 30, "tilt_deg": 10})"));
  EXPECT_TRUE(contains(e, "overlaps"));
  EXPECT_TRUE(contains(e, "boxes[0]"));
  EXPECT_TRUE(contains(e, "boxes[1]"));
}

TEST(SceneValidation, OverlappingUprightBoxesNameBothBoxes) {
  // Two upright 0.4 m cubes 0.2 m apart share the slab 0 <= x <= 0.2: plainly overlapping.
  auto s = parse_scene(scene_json(kPlasticPallet, R"({"at": [0, 0, 0], "size": [0.4, 0.4, 0.4]},
      {"at": [0.2, 0, 0], "size": [0.4, 0.4, 0.4]})"),
                       "inline");
  // (overlaps() once subtracted the slack on degenerate edge-pair axes too, so boxes with parallel
  // edges, i.e. every pair of upright boxes, never overlapped.)
  ASSERT_FALSE(s.has_value()) << "two upright cubes overlapping by 0.2 m were accepted";
  EXPECT_TRUE(contains(s.error().message, "overlaps"));
  EXPECT_TRUE(contains(s.error().message, "boxes[0]"));
  EXPECT_TRUE(contains(s.error().message, "boxes[1]"));
  // A box sunk into an upright clutter block is an overlap too.
  EXPECT_TRUE(contains(parse_error(scene_json(kPlasticPallet, R"({"at": [0, 0, 0], "size": [0.4, 0.4, 0.4]})",
                                              R"("clutter": [{"center": [0, 0, 0.4], "size": [0.1, 0.1, 0.1]}])")),
                       "inline: boxes[0]: overlaps clutter"));
}

TEST(SceneValidation, BoxesThatOnlyTouchAreAccepted) {
  // Side by side (faces at x = 0) and stacked (faces at z = 0.4): touching is not overlapping.
  const Scene s = parse_ok(scene_json(kPlasticPallet, R"({"at": [-0.2, 0, 0], "size": [0.4, 0.4, 0.4]},
      {"at": [0.2, 0, 0], "size": [0.4, 0.4, 0.4]}, {"at": [-0.2, 0, 0.4], "size": [0.4, 0.4, 0.2]})"));
  EXPECT_NEAR(s.truth.volume_m3, 2 * 0.064 + 0.032, 1e-12);
}

TEST(SceneValidation, UnknownMaterialNamesTheFieldAndListsTheKnownOnes) {
  const std::string e =
      parse_error(scene_json(kPlasticPallet, R"({"at": [0, 0, 0], "size": [0.4, 0.4, 0.4], "material": "granite"})"));
  EXPECT_TRUE(contains(e, "inline: boxes[0].material: unknown material \"granite\""));
  EXPECT_TRUE(contains(e, "cardboard"));
}

TEST(SceneValidation, UnknownFieldIsRejectedWithItsPath) {
  const std::string e =
      parse_error(scene_json(kPlasticPallet, R"({"at": [0, 0, 0], "size": [0.4, 0.4, 0.4], "colour": [1, 2, 3]})"));
  EXPECT_TRUE(contains(e, "inline: boxes[0].colour: unknown field"));
  const std::string top =
      parse_error(scene_json(kPlasticPallet, R"({"at": [0, 0, 0], "size": [0.4, 0.4, 0.4]})", R"("trucks": true)"));
  EXPECT_TRUE(contains(top, "inline: trucks: unknown field"));
  const std::string pal =
      parse_error(scene_json(R"({"type": "plastic", "lift": 0.05})", R"({"at": [0, 0, 0], "size": [0.4, 0.4, 0.4]})"));
  EXPECT_TRUE(contains(pal, "inline: pallet.lift: unknown field"));
}

TEST(SceneValidation, WrongFormatStringIsRejected) {
  std::string json = scene_json(kPlasticPallet, R"({"at": [0, 0, 0], "size": [0.4, 0.4, 0.4]})");
  json.replace(json.find("palvol-scene/1"), 14, "palvol-scene/2");
  const std::string e = parse_error(json);
  EXPECT_TRUE(contains(e, "inline: format: expected \"palvol-scene/1\", got \"palvol-scene/2\""));
}

TEST(SceneValidation, NegativeSizeIsRejectedWithTheRange) {
  const std::string e = parse_error(scene_json(kPlasticPallet, R"({"at": [0, 0, 0], "size": [0.4, -0.3, 0.2]})"));
  EXPECT_TRUE(contains(e, "inline: boxes[0].size: expected 3 numbers in [0.01, 3]"));
}

TEST(SceneValidation, OtherMalformedScenesNameTheirField) {
  EXPECT_TRUE(contains(parse_error(scene_json(kPlasticPallet, "")), "inline: boxes: the load needs at least one box"));
  EXPECT_TRUE(contains(parse_error(scene_json(kPlasticPallet, R"({"at": [0, 0, -0.1], "size": [0.4, 0.4, 0.4]})")),
                       "inline: boxes[0].at: the box's base must be on or above the deck"));
  EXPECT_TRUE(contains(parse_error(scene_json(kPlasticPallet, R"({"size": [0.4, 0.4, 0.4]})")), "inline: boxes[0].at: missing"));
  EXPECT_TRUE(contains(parse_error(scene_json(R"({"type": "crate"})", R"({"at": [0, 0, 0], "size": [0.4, 0.4, 0.4]})")),
                       "inline: pallet.type: expected \"eur\", \"plastic\" or \"none\""));
  EXPECT_TRUE(contains(parse_error("{\"format\": "), "inline: invalid JSON"));
}

TEST(SceneValidation, MutatedScenesAreErrorsNeverExceptions) {
  // Seeded random edits of a shipped scene (bytes flipped, dropped, doubled, digits put in): every
  // result is a scene or an error naming the source; parse_scene has no catch to fall back on.
  std::ifstream in(fs::path(PALVOL_SOURCE_DIR) / "etc" / "scenes" / "hard03-operator.json");
  const std::string valid((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  ASSERT_FALSE(valid.empty());
  std::mt19937_64 rng(3);
  int accepted = 0;
  for (int round = 0; round < 1000; ++round) {
    std::string text = valid;
    for (int edits = 1 + static_cast<int>(rng() % 3); edits > 0 && !text.empty(); --edits) {
      const std::size_t at = rng() % text.size();
      switch (rng() % 4) {
        case 0: text[at] = static_cast<char>(rng() % 256); break;
        case 1: text.erase(at, 1 + rng() % 4); break;
        case 2: text.insert(at, text.substr(at, 1 + rng() % 8)); break;
        default: text.insert(at, 1, "{}[]\",:0-e.9"[rng() % 13]); break;
      }
    }
    Result<Scene> r = fail("");
    ASSERT_NO_THROW(r = parse_scene(text, "inline")) << text;
    if (r)
      ++accepted;
    else
      EXPECT_TRUE(contains(r.error().message, "inline: ")) << r.error().message;
  }
  EXPECT_GT(accepted, 0);
}

// ---------------------------------------------------------------------------------------------
// The arch file

#ifndef PALVOL_SOURCE_DIR
#error "PALVOL_SOURCE_DIR must be defined by the build (tests/CMakeLists.txt)"
#endif

TEST(ArchFile, PaperTomlDescribesTheSameArchAsPaperArch) {
  const auto loaded = load_arch(fs::path(PALVOL_SOURCE_DIR) / "etc" / "arch" / "paper.toml");
  ASSERT_TRUE(loaded.has_value()) << loaded.error().message;
  const Arch code = paper_arch();
  EXPECT_EQ(loaded->name, code.name);
  ASSERT_EQ(loaded->cameras.size(), code.cameras.size());
  for (std::size_t i = 0; i < code.cameras.size(); ++i) {
    SCOPED_TRACE("camera " + code.cameras[i].model.name);
    const ArchCamera& a = loaded->cameras[i];
    const ArchCamera& b = code.cameras[i];
    EXPECT_EQ(a.model.name, b.model.name);
    EXPECT_EQ(a.model.technology, b.model.technology);
    EXPECT_EQ(a.model.has_color, b.model.has_color);
    EXPECT_EQ(a.model.has_intensity, b.model.has_intensity);
    EXPECT_EQ(a.model.intrinsics.width, b.model.intrinsics.width);
    EXPECT_EQ(a.model.intrinsics.height, b.model.intrinsics.height);
    EXPECT_NEAR(a.model.intrinsics.fx, b.model.intrinsics.fx, 1e-9);
    EXPECT_NEAR(a.model.intrinsics.fy, b.model.intrinsics.fy, 1e-9);
    EXPECT_NEAR(a.model.intrinsics.cx, b.model.intrinsics.cx, 1e-9);
    EXPECT_NEAR(a.model.intrinsics.cy, b.model.intrinsics.cy, 1e-9);
    EXPECT_LE((a.model.camera_to_world.matrix() - b.model.camera_to_world.matrix()).cwiseAbs().maxCoeff(), 1e-9);
    EXPECT_NEAR(a.min_range_m, b.min_range_m, 1e-12);
    EXPECT_NEAR(a.max_range_m, b.max_range_m, 1e-12);
    EXPECT_NEAR(a.baseline_m, b.baseline_m, 1e-12);
  }
  EXPECT_EQ(loaded->working_volume.min, code.working_volume.min);
  EXPECT_EQ(loaded->working_volume.max, code.working_volume.max);
  const SensorEffects& e = loaded->effects;
  const SensorEffects& f = code.effects;
  EXPECT_EQ(e.noise, f.noise);
  EXPECT_EQ(e.quantisation, f.quantisation);
  EXPECT_EQ(e.projector_shadow, f.projector_shadow);
  EXPECT_EQ(e.edge_dropout, f.edge_dropout);
  EXPECT_EQ(e.material_dropout, f.material_dropout);
  EXPECT_EQ(e.flying_pixels, f.flying_pixels);
  EXPECT_EQ(e.multipath, f.multipath);
  EXPECT_EQ(e.specular, f.specular);
  EXPECT_EQ(e.interference, f.interference);
  EXPECT_EQ(e.placement_jitter, f.placement_jitter);
}

TEST(ArchFile, PaperArchCamerasAreWhereThePaperPutsThem) {
  // Independent of both descriptions: Table 1 resolutions and fields of view (fx = (w/2)/tan(hfov/2)),
  // side cameras at y = ∓1.5 m, the SR4000's optical axis straight down (paper §2.4, Fig. 12).
  const Arch a = paper_arch();
  ASSERT_EQ(a.cameras.size(), 3u);
  const auto& top = a.cameras[2].model;
  EXPECT_EQ(top.technology, Technology::TimeOfFlight);
  EXPECT_EQ(top.intrinsics.width, 176);
  EXPECT_EQ(top.intrinsics.height, 144);
  EXPECT_NEAR(top.intrinsics.fx, 88.0 / std::tan(deg(43.6 / 2)), 1e-9);
  EXPECT_NEAR(top.intrinsics.cx, 87.5, 1e-12);
  EXPECT_NEAR((top.camera_to_world.linear().col(2) - Eigen::Vector3d(0, 0, -1)).norm(), 0.0, 1e-12);
  EXPECT_NEAR((top.camera_to_world.translation() - Eigen::Vector3d(0, 0, 2.5)).norm(), 0.0, 1e-12);
  const auto& left = a.cameras[0].model;
  EXPECT_EQ(left.intrinsics.width, 640);
  EXPECT_NEAR(left.intrinsics.fx, 320.0 / std::tan(deg(29.0)), 1e-9);
  EXPECT_NEAR(left.camera_to_world.translation().y(), -1.5, 1e-12);
  EXPECT_TRUE(left.has_color);
  EXPECT_FALSE(a.cameras[1].model.has_color);
  EXPECT_TRUE(is_rigid(left.camera_to_world.matrix()));
  // The left camera looks at (0, 0, 0.55): its optical axis passes through that point.
  const Eigen::Vector3d to = Eigen::Vector3d(0, 0, 0.55) - left.camera_to_world.translation();
  EXPECT_NEAR(to.normalized().dot(left.camera_to_world.linear().col(2)), 1.0, 1e-12);
}

// A minimal arch; `width_line` is line 9, so the tests know where the camera's keys are.
std::string arch_toml(const std::string& width_line) {
  return "name = \"unit\"\n"            // 1
         "[working_volume]\n"           // 2
         "min_m = [-1.0, -1.0, 0.0]\n"  // 3
         "max_m = [1.0, 1.0, 2.0]\n"    // 4
         "\n"                           // 5
         "[[camera]]\n"                 // 6
         "name = \"top\"\n"             // 7
         "technology = \"tof\"\n"       // 8
         + width_line +
         "\n"                                // 9
         "height = 144\n"                    // 10
         "fov_deg = [43.6, 34.6]\n"          // 11
         "position_m = [0.0, 0.0, 2.5]\n"    // 12
         "look_at_m = [0.0, 0.0, 0.0]\n"     // 13
         "image_down = [0.0, -1.0, 0.0]\n";  // 14
}

TEST(ArchFile, MinimalArchLoads) {
  const TempFile f(arch_toml("width = 176"));
  const auto a = load_arch(f.path());
  ASSERT_TRUE(a.has_value()) << a.error().message;
  ASSERT_EQ(a->cameras.size(), 1u);
  EXPECT_EQ(a->cameras[0].model.intrinsics.width, 176);
  EXPECT_NEAR(a->cameras[0].min_range_m, 0.1, 1e-12);  // the ToF default range
  EXPECT_TRUE(a->cameras[0].model.has_intensity);      // ToF cameras report amplitude by default
}

TEST(ArchFile, TypoedKeyNamesFileLineAndKey) {
  const TempFile f(arch_toml("widht = 176"));
  const auto a = load_arch(f.path());
  ASSERT_FALSE(a.has_value());
  EXPECT_TRUE(contains(a.error().message, f.path().string() + ":9: camera[0].widht: unknown field"));
}

TEST(ArchFile, WidthAsStringIsExpectedAnInteger) {
  const TempFile f(arch_toml("width = \"176\""));
  const auto a = load_arch(f.path());
  ASSERT_FALSE(a.has_value());
  EXPECT_TRUE(contains(a.error().message, f.path().string() + ":9: camera[0].width: expected an integer"));
  EXPECT_TRUE(contains(a.error().message, "got \"176\""));
}

TEST(ArchFile, CameraLookingStraightDownWithoutImageDownIsRejected) {
  std::string text = arch_toml("width = 176");
  text.erase(text.find("image_down"));  // default image_down (0, 0, -1) is parallel to the view
  const TempFile f(text);
  const auto a = load_arch(f.path());
  ASSERT_FALSE(a.has_value());
  EXPECT_TRUE(contains(a.error().message, "camera[0].image_down: must not be parallel"));
}

// ---------------------------------------------------------------------------------------------
// Sensor models

ArchCamera make_camera(Technology t, const Eigen::Vector3d& pos, const Eigen::Vector3d& target, const Eigen::Vector3d& down) {
  ArchCamera c;
  c.model.name = t == Technology::TimeOfFlight ? "tof" : "sl";
  c.model.technology = t;
  if (t == Technology::TimeOfFlight) {
    c.model.intrinsics = intrinsics_from_fov(176, 144, 43.6, 34.6);
    c.model.has_intensity = true;
    c.min_range_m = 0.1;
    c.max_range_m = 5.0;
  } else {
    c.model.intrinsics = intrinsics_from_fov(640, 480, 58.0, 45.0);
  }
  c.model.camera_to_world = look_at(pos, target, down);
  return c;
}

// The same camera's central w x h pixels: same focal length (so the same disparity step and pixel
// pitch), principal point at the crop's centre. Renders in a fraction of the time.
ArchCamera cropped(ArchCamera c, int w, int h) {
  c.model.intrinsics.width = w;
  c.model.intrinsics.height = h;
  c.model.intrinsics.cx = (w - 1) / 2.0;
  c.model.intrinsics.cy = (h - 1) / 2.0;
  return c;
}

Arch one_camera(const ArchCamera& c, SensorEffects fx) {
  Arch a;
  a.name = "one";
  a.cameras.push_back(c);
  a.effects = fx;
  return a;
}

// A wall facing a camera at the origin that looks along +x from 1 m up: the wall's face is the
// plane x = d, so every pixel's depth along the optical axis is d. The (required) load box stands
// at (1, 3), 72° off the optical axis: out of view (and culled by the renderer, unlike a box behind
// the camera).
Scene wall_scene(double d, const char* material) {
  return parse_ok(scene_json(R"({"type": "none", "center": [1.0, 2.0], "lift_m": 0})",
                             R"({"at": [0, 1.0, 0], "size": [0.1, 0.1, 0.1]})",
                             R"("clutter": [{"center": [)" + std::to_string(d + 0.05) +
                                 R"(, 0, 1.0], "size": [0.1, 4.0, 3.0], "material": ")" + material + "\"}]"));
}

struct PixelStats {
  std::vector<double> sum, sum2, sum_amp;
  std::vector<int> n;
  void add(std::size_t i, double v, double amp) { sum[i] += v, sum2[i] += v * v, sum_amp[i] += amp, ++n[i]; }
};

// Mean over the central `half`-pixel square of each pixel's sample standard deviation across
// seeds; `range` turns depth into range along the ray (ToF), `predict` maps a pixel's mean depth and
// mean amplitude to its predicted σ (m).
struct NoiseResult {
  double measured = 0, predicted = 0;
  int pixels = 0;
};

NoiseResult measure_noise(const Arch& arch, const Scene& scene, int seeds, int half, bool range,
                          double (*predict)(double depth_m, double amplitude)) {
  const Intrinsics& k = arch.cameras[0].model.intrinsics;
  const std::size_t n = static_cast<std::size_t>(k.width) * k.height;
  PixelStats st{std::vector<double>(n, 0.0), std::vector<double>(n, 0.0), std::vector<double>(n, 0.0), std::vector<int>(n, 0)};
  ArchRenderer r(arch);
  Capture cap;
  const int u0 = k.width / 2 - half, v0 = k.height / 2 - half;
  for (int s = 0; s < seeds; ++s) {
    r.render(scene, static_cast<std::uint64_t>(1000 + s), cap);
    const CameraCapture& c = cap.cameras[0];
    for (int v = v0; v < v0 + 2 * half; ++v)
      for (int u = u0; u < u0 + 2 * half; ++u) {
        const std::size_t i = static_cast<std::size_t>(v) * k.width + u;
        if (c.depth[i] == 0) continue;
        const double ray = range ? std::sqrt(std::pow((u - k.cx) / k.fx, 2) + std::pow((v - k.cy) / k.fy, 2) + 1.0) : 1.0;
        st.add(i, c.depth[i] * 0.001 * ray, c.intensity.empty() ? 0.0 : c.intensity[i]);
      }
  }
  NoiseResult out;
  for (int v = v0; v < v0 + 2 * half; ++v)
    for (int u = u0; u < u0 + 2 * half; ++u) {
      const std::size_t i = static_cast<std::size_t>(v) * k.width + u;
      if (st.n[i] < seeds) continue;  // a dropped sample would bias the σ of that pixel
      const double m = st.sum[i] / seeds;
      const double var = (st.sum2[i] - seeds * m * m) / (seeds - 1);
      out.measured += std::sqrt(std::max(var, 0.0));
      out.predicted += predict(m, st.sum_amp[i] / seeds);
      ++out.pixels;
    }
  if (out.pixels > 0) out.measured /= out.pixels, out.predicted /= out.pixels;
  return out;
}

SensorEffects only_noise(bool quantisation) {
  SensorEffects e = SensorEffects::none();
  e.noise = true;
  e.quantisation = quantisation;
  return e;
}

// The camera looks at the wall head on, so θ ≈ 0 (≤ 3° in the central 64 px) and every pixel's
// depth is the wall distance. Nguyen's σz is the sensor's total output σ, quantisation included
// (the renderer adds only the remainder), so the measured σ must match nguyen_sigma_z(z, 0).
// 20 seeds: each pixel's σ estimate has ~16 % spread (and E[s] = 0.987σ); the mean over ~4000
// pixels is far inside 15 %. Quantisation: the 1/8 px disparity step is z²/(8·fx·b) = 6.5 mm at
// 1.5 m and 18 mm at 2.5 m, ~2x the pre-quantisation σ, so Sheppard's q²/12 holds to ~2 %.
void expect_nguyen_sigma(double d) {
  // The Xtion's central 160 x 120 pixels (fx = 577.3 px as in the full image).
  const ArchCamera cam = cropped(make_camera(Technology::StructuredLight, {0, 0, 1.0}, {1, 0, 1.0}, {0, 0, -1}), 160, 120);
  const Arch arch = one_camera(cam, only_noise(true));
  const NoiseResult r =
      measure_noise(arch, wall_scene(d, "concrete"), 20, 32, false, [](double z, double) { return nguyen_sigma_z(z, 0.0); });
  ASSERT_GT(r.pixels, 3000);
  EXPECT_NEAR(r.predicted, 0.0012 + 0.0019 * (d - 0.4) * (d - 0.4), 2e-4);  // Nguyen 2012, by hand
  EXPECT_NEAR(r.measured / r.predicted, 1.0, 0.15)
      << "measured σ " << r.measured * 1000 << " mm, Nguyen σz(" << d << ", 0) " << r.predicted * 1000 << " mm";
  std::printf("[ measured ] SL wall at %.1f m: mean per-pixel σ %.3f mm, nguyen_sigma_z %.3f mm (ratio %.3f)\n", d,
              r.measured * 1000, r.predicted * 1000, r.measured / r.predicted);
}

TEST(SensorNoise, StructuredLightDepthSigmaMatchesNguyenAt1p5Metres) { expect_nguyen_sigma(1.5); }
TEST(SensorNoise, StructuredLightDepthSigmaMatchesNguyenAt2p5Metres) { expect_nguyen_sigma(2.5); }

TEST(SensorNoise, TimeOfFlightRangeSigmaFollowsTheReturnedAmplitude) {
  // Range = depth · |ray|. The returned amplitude (intensity image) of a wall 2 m away, head on, is
  // 32000·ρ/r² counts (tof_amplitude), so white plastic (ρ 0.8) gives ~6400 counts and σ = 4 mm ·
  // 8000/6400 = 5 mm; cardboard (ρ 0.55) ~4400 counts and 7.3 mm. Checked per pixel against
  // tof_sigma_range(mean amplitude), and the amplitude against the ρ/r² law near the centre.
  // The SR4000's central 88 x 72 pixels (fx = 220 px as in the full image).
  const ArchCamera cam = cropped(make_camera(Technology::TimeOfFlight, {0, 0, 1.0}, {1, 0, 1.0}, {0, 0, -1}), 88, 72);
  const Arch arch = one_camera(cam, only_noise(false));
  struct Case {
    const char* name;
    MaterialId id;
  };
  for (const Case& c : {Case{"white_plastic", MaterialId::WhitePlastic}, Case{"cardboard", MaterialId::Cardboard}}) {
    SCOPED_TRACE(c.name);
    const Scene scene = wall_scene(2.0, c.name);
    const NoiseResult r = measure_noise(arch, scene, 20, 24, true, [](double, double a) { return tof_sigma_range(a); });
    ASSERT_GT(r.pixels, 2000);
    EXPECT_NEAR(r.measured / r.predicted, 1.0, 0.15)
        << "measured σ " << r.measured * 1000 << " mm, tof_sigma_range " << r.predicted * 1000 << " mm";
    std::printf("[ measured ] ToF %s wall at 2 m: mean per-pixel range σ %.3f mm, tof_sigma_range %.3f mm (ratio %.3f)\n", c.name,
                r.measured * 1000, r.predicted * 1000, r.measured / r.predicted);
    // The amplitude near the centre (off-axis ≤ 3°, cos³ ≥ 0.996): 32000·ρ/2².
    const NoiseResult amp = measure_noise(arch, scene, 2, 4, true, [](double, double a) { return a; });
    const double expected = 32000.0 * material(c.id).ir_albedo / 4.0;
    EXPECT_NEAR(amp.predicted / expected, 1.0, 0.02) << "amplitude " << amp.predicted << " counts";
    EXPECT_NEAR(r.predicted, 0.004 * 8000.0 / expected, 0.004 * 8000.0 / expected * 0.03);
  }
}

// A top-down camera over a 0.3 x 0.3 x 0.5 m box standing on the floor at the origin.
const Eigen::Vector3d kDown(0, 0, -1);
Scene box_on_floor(const char* material = "cardboard", double side = 0.3, double height = 0.5, double yaw_deg = 0) {
  return parse_ok(scene_json(R"({"type": "none", "center": [0, 0], "lift_m": 0})",
                             R"({"at": [0, 0, 0], "size": [)" + std::to_string(side) + ", " + std::to_string(side) + ", " +
                                 std::to_string(height) + R"(], "yaw_deg": )" + std::to_string(yaw_deg) + R"(, "material": ")" +
                                 material + "\"}"));
}

int zeros(const CameraCapture& c) { return static_cast<int>(std::count(c.depth.begin(), c.depth.end(), std::uint16_t{0})); }

// World point of pixel (u, v) at depth d (m) for a camera looking straight down from (0, 0, H)
// with image_down = -y: x_cam = +x, y_cam = -y, so X = xn·d, Y = -yn·d, Z = H - d.
Eigen::Vector3d down_point(const Intrinsics& k, double H, int u, int v, double d) {
  return {(u - k.cx) / k.fx * d, -(v - k.cy) / k.fy * d, H - d};
}

TEST(SensorEffectsSwitch, NoiseFreeDepthIsTheExactGeometry) {
  // Straight down from 1.5 m: depth along the axis is 1.5 - z for any horizontal surface, so the
  // floor reads 1500 mm and the box top (0.5 m) 1000 mm in every pixel, for both technologies.
  const Scene scene = box_on_floor();
  for (Technology t : {Technology::StructuredLight, Technology::TimeOfFlight}) {
    const ArchCamera cam = make_camera(t, {0, 0, 1.5}, {0, 0, 0}, {0, -1, 0});
    const Capture cap = simulate(one_camera(cam, SensorEffects::none()), scene, 7);
    const CameraCapture& c = cap.cameras[0];
    const Intrinsics& k = cam.model.intrinsics;
    int floor = 0, top = 0;
    for (int v = 0; v < k.height; ++v)
      for (int u = 0; u < k.width; ++u) {
        const std::uint16_t d = c.depth[static_cast<std::size_t>(v) * k.width + u];
        // ToF: the pixel reports its primary sub-sample's range along the pixel-centre ray, which
        // is up to ~0.6 mm off at the image border; 1 mm is the output resolution.
        const int tol = t == Technology::TimeOfFlight ? 1 : 0;
        ASSERT_TRUE(std::abs(d - 1500) <= tol || std::abs(d - 1000) <= tol) << "pixel (" << u << ", " << v << ") depth " << d;
        const Eigen::Vector3d p = down_point(k, 1.5, u, v, d * 0.001);
        if (d < 1250) {
          ++top;
          EXPECT_LE(std::max(std::abs(p.x()), std::abs(p.y())),
                    0.15 + 0.003);  // ToF: a pixel is top when 2 of its 4 sub-samples are
        } else {
          ++floor;
          // A floor pixel must not be inside the box's top silhouette (|x|,|y| < 0.15·1.5/1.0 at the floor).
          EXPECT_GE(std::max(std::abs(p.x()), std::abs(p.y())), 0.225 - 0.003);
        }
      }
    // The box top covers (0.3 m / (1.0 m / fx))² pixels.
    const double side_px = 0.3 / (1.0 / k.fx);
    EXPECT_NEAR(top, side_px * side_px, 4 * side_px + 4);
    EXPECT_GT(floor, 0);
  }
}

TEST(SensorEffectsSwitch, ProjectorShadowRemovesTheFloorStripTheProjectorCannotSee) {
  // The projector sits 7.5 cm along the camera's +x (= world +x here). A floor point at x < 0 is
  // hidden from the projector by the box's top edge x = -0.15, z = 0.5 when the line from the
  // projector (0.075, 1.5) through that edge lands beyond it: x_floor > 0.075 - 0.225·1.5 = -0.2625;
  // the camera itself sees the floor from x_floor < -0.15·1.5 = -0.225. So the shadow is the strip
  // x ∈ [-0.2625, -0.225] (|y| ≤ 0.225), about 14 px wide; nothing at +x or ±y.
  const Scene scene = box_on_floor();
  const ArchCamera cam = make_camera(Technology::StructuredLight, {0, 0, 1.5}, {0, 0, 0}, {0, -1, 0});
  const Capture off = simulate(one_camera(cam, SensorEffects::none()), scene, 3);
  SensorEffects fx = SensorEffects::none();
  fx.projector_shadow = true;
  const Capture on = simulate(one_camera(cam, fx), scene, 3);
  EXPECT_EQ(zeros(off.cameras[0]), 0);
  const int shadow = zeros(on.cameras[0]);
  EXPECT_GT(shadow, 1000) << "strip ≈ 0.45 m x 0.0375 m at 2.6 mm/px";
  const Intrinsics& k = cam.model.intrinsics;
  int outside = 0;
  for (int v = 0; v < k.height; ++v)
    for (int u = 0; u < k.width; ++u) {
      const std::size_t i = static_cast<std::size_t>(v) * k.width + u;
      if (on.cameras[0].depth[i] != 0) {
        EXPECT_EQ(on.cameras[0].depth[i], off.cameras[0].depth[i]);  // lit pixels are unchanged
        continue;
      }
      const Eigen::Vector3d p = down_point(k, 1.5, u, v, off.cameras[0].depth[i] * 0.001);
      // 3 mm slack for the projector map's sampling (its 3x3 farthest-occluder tolerance).
      outside +=
          !(std::abs(p.z()) < 1e-3 && p.x() > -0.2625 - 0.003 && p.x() < -0.225 + 0.003 && std::abs(p.y()) < 0.225 + 0.003);
    }
  EXPECT_EQ(outside, 0) << "shadow pixels outside the hand-computed strip";
}

TEST(SensorEffectsSwitch, WithoutFlyingPixelsToFDepthIsEitherTheBoxTopOrTheFloor) {
  // Top-down ToF from 2.5 m over a 0.4 m box centred below it: no side face is visible, so every
  // true depth is 2000 mm (top) or 2500 mm (floor); mixed pixels at the silhouette read in between.
  // The box is yawed 10° so its edges cross the pixel grid at every sub-pixel phase (an edge that
  // happens to fall between two pixels' 2x2 sub-samples mixes nothing).
  const double yaw = deg(10);
  const Scene scene = box_on_floor("cardboard", 0.4, 0.5, 10);
  const ArchCamera cam = make_camera(Technology::TimeOfFlight, {0, 0, 2.5}, {0, 0, 0}, {0, -1, 0});
  const Intrinsics& k = cam.model.intrinsics;
  const Capture off = simulate(one_camera(cam, SensorEffects::none()), scene, 5);
  SensorEffects fx = SensorEffects::none();
  fx.flying_pixels = true;
  const Capture on = simulate(one_camera(cam, fx), scene, 5);
  auto between = [](std::uint16_t d) { return d > 2001 && d < 2499; };
  int off_between = 0, on_between = 0, on_away_from_edge = 0;
  for (int v = 0; v < k.height; ++v)
    for (int u = 0; u < k.width; ++u) {
      const std::size_t i = static_cast<std::size_t>(v) * k.width + u;
      off_between += between(off.cameras[0].depth[i]);
      if (!between(on.cameras[0].depth[i])) continue;
      ++on_between;
      // Where is that pixel really? Its true depth (off) gives the surface point; a mixed pixel
      // straddles the silhouette: in the box's frame, |x'| or |y'| = 0.2 on the top, or
      // 0.2·2.5/2.0 = 0.25 where the silhouette meets the floor.
      const Eigen::Vector3d p = down_point(k, 2.5, u, v, off.cameras[0].depth[i] * 0.001);
      const double xb = std::cos(yaw) * p.x() + std::sin(yaw) * p.y(), yb = -std::sin(yaw) * p.x() + std::cos(yaw) * p.y();
      const double r = std::max(std::abs(xb), std::abs(yb));
      const double edge = p.z() > 0.25 ? 0.2 : 0.25;
      on_away_from_edge += std::abs(r - edge) > 0.015;  // one pixel is ~9-11 mm
    }
  EXPECT_EQ(off_between, 0);
  EXPECT_GT(on_between, 40) << "the silhouette is ~4·0.4 m / 9 mm = 175 px long";
  EXPECT_EQ(on_away_from_edge, 0);
}

TEST(SensorEffectsSwitch, EdgeDropoutRemovesDepthOnlyAtDepthJumps) {
  // Rule: no depth where a 4-neighbour's true depth differs by more than 3 %. Top 1000 mm vs floor
  // 1500 mm is a 50 % jump at the box's silhouette; the flat floor and top never jump.
  const Scene scene = box_on_floor();
  const ArchCamera cam = make_camera(Technology::StructuredLight, {0, 0, 1.5}, {0, 0, 0}, {0, -1, 0});
  const Intrinsics& k = cam.model.intrinsics;
  const Capture off = simulate(one_camera(cam, SensorEffects::none()), scene, 3);
  SensorEffects fx = SensorEffects::none();
  fx.edge_dropout = true;
  const Capture on = simulate(one_camera(cam, fx), scene, 3);
  const auto& d0 = off.cameras[0].depth;
  int lost = 0, lost_not_at_edge = 0;
  for (int v = 0; v < k.height; ++v)
    for (int u = 0; u < k.width; ++u) {
      const std::size_t i = static_cast<std::size_t>(v) * k.width + u;
      if (on.cameras[0].depth[i] != 0) continue;
      ++lost;
      bool jump = false;
      const int du[4] = {1, -1, 0, 0}, dv[4] = {0, 0, 1, -1};
      for (int n = 0; n < 4; ++n) {
        const int x = u + du[n], y = v + dv[n];
        if (x < 0 || y < 0 || x >= k.width || y >= k.height) continue;
        jump = jump || std::abs(d0[static_cast<std::size_t>(y) * k.width + x] - d0[i]) > 100;
      }
      lost_not_at_edge += !jump;
    }
  // Both sides of the silhouette lose a pixel: ~2 · 4 · (0.3 m / 1.73 mm) ≈ 1400.
  EXPECT_GT(lost, 1000);
  EXPECT_EQ(lost_not_at_edge, 0);
}

TEST(SensorEffectsSwitch, MaterialDropoutLosesTheMaterialsFractionOfPixels) {
  // Black plastic's undecoded-pattern probability is 6 % per pixel, cardboard's 0.2 % (scene.cpp's
  // table; paper §2.1: the Xtion struggles with dark plastic). The box top (0.4 m at 1.0 m, ~53000
  // px) gives a binomial σ of ~0.1 %, so the observed fraction must be within 1 % of the rate.
  const ArchCamera cam = make_camera(Technology::StructuredLight, {0, 0, 1.5}, {0, 0, 0}, {0, -1, 0});
  SensorEffects fx = SensorEffects::none();
  fx.material_dropout = true;
  for (const auto& [name, id] :
       {std::pair{"black_plastic", MaterialId::BlackPlastic}, std::pair{"cardboard", MaterialId::Cardboard}}) {
    SCOPED_TRACE(name);
    const Scene scene = box_on_floor(name, 0.4, 0.5);
    const Capture on = simulate(one_camera(cam, fx), scene, 11);
    const Capture off = simulate(one_camera(cam, SensorEffects::none()), scene, 11);
    int top = 0, lost = 0;
    for (std::size_t i = 0; i < off.cameras[0].depth.size(); ++i) {
      if (off.cameras[0].depth[i] != 1000) continue;
      ++top;
      lost += on.cameras[0].depth[i] == 0;
    }
    ASSERT_GT(top, 40000);
    EXPECT_NEAR(static_cast<double>(lost) / top, material(id).sl_dropout, 0.01);
  }
}

TEST(SensorEffectsSwitch, QuantisationSnapsDepthToEighthPixelDisparity) {
  // Disparity = fx·b/z in 1/8 px steps: a wall at exactly 1.5 m reads fx·b / (round(8·fx·b/1.5)/8).
  const ArchCamera cam = make_camera(Technology::StructuredLight, {0, 0, 1.0}, {1, 0, 1.0}, {0, 0, -1});
  SensorEffects fx = SensorEffects::none();
  fx.quantisation = true;
  const Capture cap = simulate(one_camera(cam, fx), wall_scene(1.5, "concrete"), 1);
  const double fb = cam.model.intrinsics.fx * cam.baseline_m;
  const double z = fb / (std::round(fb / 1.5 * 8.0) / 8.0);
  const auto expected = static_cast<std::uint16_t>(std::lround(z * 1000.0));
  ASSERT_NE(expected, 1500) << "pick a distance that is not on a disparity step";
  const Intrinsics& k = cam.model.intrinsics;
  EXPECT_EQ(cap.cameras[0].depth[static_cast<std::size_t>(k.height / 2) * k.width + k.width / 2], expected);
  const auto n = std::count(cap.cameras[0].depth.begin(), cap.cameras[0].depth.end(), expected);
  EXPECT_GT(n, static_cast<long>(cap.cameras[0].depth.size() * 9 / 10));  // the wall fills the view
}

TEST(SensorEffectsSwitch, MultipathMakesTheFloorBesideAWallReadTooFar) {
  // Multipath adds up to 8 mm of range to upward-facing surfaces within a few pixels of a taller
  // face; it never shortens a range, and the floor far from the box is untouched.
  const Scene scene = box_on_floor("cardboard", 0.4, 0.5);
  const ArchCamera cam = make_camera(Technology::TimeOfFlight, {0, 0, 2.5}, {0, 0, 0}, {0, -1, 0});
  const Intrinsics& k = cam.model.intrinsics;
  const Capture off = simulate(one_camera(cam, SensorEffects::none()), scene, 5);
  SensorEffects fx = SensorEffects::none();
  fx.multipath = true;
  const Capture on = simulate(one_camera(cam, fx), scene, 5);
  int longer_near = 0, changed_far = 0, shorter = 0;
  for (int v = 0; v < k.height; ++v)
    for (int u = 0; u < k.width; ++u) {
      const std::size_t i = static_cast<std::size_t>(v) * k.width + u;
      const int d0 = off.cameras[0].depth[i], d1 = on.cameras[0].depth[i];
      shorter += d1 < d0;
      if (d0 != 2500) continue;
      const Eigen::Vector3d p = down_point(k, 2.5, u, v, 2.5);
      const double r = std::max(std::abs(p.x()), std::abs(p.y()));  // ≥ 0.25 (silhouette on the floor)
      if (r < 0.25 + 0.06)
        longer_near += d1 > d0 + 1;
      else if (r > 0.25 + 0.15)
        changed_far += d1 != d0;  // beyond the 4 px (≈ 4·11 mm) window
    }
  EXPECT_GT(longer_near, 50);
  EXPECT_EQ(changed_far, 0);
  EXPECT_EQ(shorter, 0);
}

TEST(SensorEffectsSwitch, SpecularHighlightBrightensGlossyPlasticStraightBelowTheToF) {
  // Paper §3.3: the glossy black pallet straight under the SR4000 returns a bright highlight.
  // Diffuse black plastic at 2 m returns 32000·0.04/4 = 320 counts; the mirror lobe adds
  // 1.2·32000/4 = 9600 at normal incidence, so the centre must be far above the intensity filter.
  const Scene scene = box_on_floor("black_plastic", 1.0, 0.5);
  const ArchCamera cam = make_camera(Technology::TimeOfFlight, {0, 0, 2.5}, {0, 0, 0}, {0, -1, 0});
  const Intrinsics& k = cam.model.intrinsics;
  const std::size_t centre = static_cast<std::size_t>(k.height / 2) * k.width + k.width / 2;
  const Capture off = simulate(one_camera(cam, SensorEffects::none()), scene, 2);
  SensorEffects fx = SensorEffects::none();
  fx.specular = true;
  const Capture on = simulate(one_camera(cam, fx), scene, 2);
  EXPECT_NEAR(off.cameras[0].intensity[centre], 320.0, 10.0);
  EXPECT_GT(on.cameras[0].intensity[centre], 5000);
  // The lobe is narrow: 40 px off-centre (atan(40/220) ≈ 10° incidence) the plastic is dark again.
  const std::size_t aside = centre + 40;
  EXPECT_LT(on.cameras[0].intensity[aside], 2 * off.cameras[0].intensity[aside] + 10);
}

TEST(SensorEffectsSwitch, PlacementJitterShiftsTheLoadAndItsTruthTogetherWithinTheDocumentedRange) {
  // docs/simulator.md: everything but clutter moves by one offset, uniform in ±15 mm (x) and
  // ±10 mm (y); truth box centres move with it. Checked on the rendered image: the centroid of the
  // box top's pixels (depth 1000 mm) from straight above, deprojected, is the truth centre.
  const Scene scene = box_on_floor();
  const ArchCamera cam = make_camera(Technology::StructuredLight, {0, 0, 1.5}, {0, 0, 0}, {0, -1, 0});
  const Intrinsics& k = cam.model.intrinsics;
  SensorEffects fx = SensorEffects::none();
  fx.placement_jitter = true;
  ArchRenderer r(one_camera(cam, fx));
  double max_shift = 0;
  for (std::uint64_t seed = 1; seed <= 6; ++seed) {
    SCOPED_TRACE("seed " + std::to_string(seed));
    Capture cap;
    r.render(scene, seed, cap);
    ASSERT_TRUE(cap.truth.has_value());
    ASSERT_EQ(cap.truth->boxes.size(), 1u);
    const Eigen::Vector3d shift = cap.truth->boxes[0].center - scene.truth.boxes[0].center;
    EXPECT_LE(std::abs(shift.x()), 0.015);
    EXPECT_LE(std::abs(shift.y()), 0.010);
    EXPECT_EQ(shift.z(), 0.0);
    EXPECT_DOUBLE_EQ(cap.truth->volume_m3, scene.truth.volume_m3);
    max_shift = std::max(max_shift, shift.head<2>().norm());
    Eigen::Vector2d sum = Eigen::Vector2d::Zero();
    int n = 0;
    for (int v = 0; v < k.height; ++v)
      for (int u = 0; u < k.width; ++u)
        if (cap.cameras[0].depth[static_cast<std::size_t>(v) * k.width + u] == 1000) {
          sum += down_point(k, 1.5, u, v, 1.0).head<2>();
          ++n;
        }
    ASSERT_GT(n, 0);
    EXPECT_NEAR((sum / n - cap.truth->boxes[0].center.head<2>()).norm(), 0.0, 0.001);  // pitch 1.7 mm
  }
  EXPECT_GT(max_shift, 0.002) << "six seeds should move the load";
}

}  // namespace
}  // namespace palvol::sim
