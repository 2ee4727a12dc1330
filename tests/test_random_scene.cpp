// The scene randomiser (hal/sim/random_scene.cpp, docs/simulator.md "Random scenes"): the same
// seed gives the same bytes; each drawn scene's truth agrees with its own solids, computed here
// independently (convex hull and rotating calipers, not the parser's brute force); the solids do
// not pass through each other; every distribution reaches its extremes. No accuracy is asserted
// here: the bench reports it (palvol bench accuracy --random).
#include "palvol/hal/sim/random_scene.hpp"
#include "palvol/hal/sim/renderer.hpp"

#include <gtest/gtest.h>

#include "test_support.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <fstream>
#include <iterator>
#include <numbers>
#include <set>
#include <sstream>
#include <string>
#include <vector>

namespace palvol::sim {
namespace {

constexpr double kPi = std::numbers::pi;

std::string file_bytes(const std::filesystem::path& p) {
  std::ifstream in(p, std::ios::binary);
  return {std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>()};
}

// Points on a solid's surface outline, sampled here: a box's corners; a cylinder's rims every 0.5°.
std::vector<Eigen::Vector3d> sample(const Solid& s) {
  std::vector<Eigen::Vector3d> out;
  if (s.shape == Solid::Shape::Box) {
    for (int i = 0; i < 8; ++i) {
      const Eigen::Vector3d q((i & 1) ? 1 : -1, (i & 2) ? 1 : -1, (i & 4) ? 1 : -1);
      out.push_back(s.center + s.rotation * q.cwiseProduct(s.half_size));
    }
    return out;
  }
  for (int k = 0; k < 720; ++k) {
    const double a = 2 * kPi * k / 720;
    for (double z : {-1.0, 1.0})
      out.push_back(s.center + s.rotation * Eigen::Vector3d(s.half_size.x() * std::cos(a), s.half_size.x() * std::sin(a),
                                                            z * s.half_size.z()));
  }
  return out;
}

double solid_volume(const Solid& s) {
  const Eigen::Vector3d d = 2 * s.half_size;
  return s.shape == Solid::Shape::Box ? d.x() * d.y() * d.z() : kPi * s.half_size.x() * s.half_size.x() * d.z();
}

double cross(const Eigen::Vector2d& o, const Eigen::Vector2d& a, const Eigen::Vector2d& b) {
  return (a - o).x() * (b - o).y() - (a - o).y() * (b - o).x();
}

// Minimum-area enclosing rectangle: convex hull (monotone chain), then one side on each hull edge.
void min_area_rect(std::vector<Eigen::Vector2d> p, double& length, double& width) {
  std::sort(p.begin(), p.end(), [](const auto& a, const auto& b) { return a.x() < b.x() || (a.x() == b.x() && a.y() < b.y()); });
  std::vector<Eigen::Vector2d> h(2 * p.size());
  std::size_t k = 0;
  for (std::size_t i = 0; i < p.size(); ++i) {
    while (k >= 2 && cross(h[k - 2], h[k - 1], p[i]) <= 0) --k;
    h[k++] = p[i];
  }
  for (std::size_t i = p.size() - 1, t = k + 1; i > 0; --i) {
    while (k >= t && cross(h[k - 2], h[k - 1], p[i - 1]) <= 0) --k;
    h[k++] = p[i - 1];
  }
  h.resize(k - 1);
  double best = 1e18;
  for (std::size_t i = 0; i < h.size(); ++i) {
    const Eigen::Vector2d e = (h[(i + 1) % h.size()] - h[i]).normalized(), n(-e.y(), e.x());
    double u0 = 1e18, u1 = -1e18, v0 = 1e18, v1 = -1e18;
    for (const auto& q : h) {
      u0 = std::min(u0, q.dot(e)), u1 = std::max(u1, q.dot(e)), v0 = std::min(v0, q.dot(n)), v1 = std::max(v1, q.dot(n));
    }
    if ((u1 - u0) * (v1 - v0) < best) {
      best = (u1 - u0) * (v1 - v0);
      length = std::max(u1 - u0, v1 - v0), width = std::min(u1 - u0, v1 - v0);
    }
  }
}

// Separating-axis test of two oriented boxes (a cylinder as its bounding box), written here again:
// true when they overlap by more than `tol` along every axis.
bool interpenetrate(const Solid& a, const Solid& b, double tol) {
  std::vector<Eigen::Vector3d> axes;
  for (int i = 0; i < 3; ++i) axes.push_back(a.rotation.col(i)), axes.push_back(b.rotation.col(i));
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j) {
      const Eigen::Vector3d c = a.rotation.col(i).cross(b.rotation.col(j));
      if (c.norm() > 1e-6) axes.push_back(c.normalized());
    }
  for (const auto& ax : axes) {
    const double ra = (a.rotation.transpose() * ax).cwiseAbs().dot(a.half_size);
    const double rb = (b.rotation.transpose() * ax).cwiseAbs().dot(b.half_size);
    if (std::abs((b.center - a.center).dot(ax)) >= ra + rb - tol) return false;
  }
  return true;
}

const char* role_name(Solid::Role r) {
  switch (r) {
    case Solid::Role::Load: return "load";
    case Solid::Role::Pallet: return "pallet";
    case Solid::Role::Truck: return "truck";
    case Solid::Role::Operator: return "operator";
    case Solid::Role::Clutter: return "clutter";
  }
  return "?";
}

RandomScene draw_fast(std::uint64_t seed) { return draw_random_scene(seed, RandomSceneOptions{.visibility = false}); }

// ---------------------------------------------------------------------------------------------

TEST(RandomScene, TheSameSeedGivesTheSameCaptureByteForByte) {
  for (std::uint64_t seed : {3u, 1234u}) {
    const RandomScene a = draw_random_scene(seed), b = draw_random_scene(seed);
    ASSERT_EQ(a.scene.solids.size(), b.scene.solids.size());
    for (std::size_t i = 0; i < a.scene.solids.size(); ++i) {
      EXPECT_EQ(a.scene.solids[i].center, b.scene.solids[i].center);
      EXPECT_EQ(a.scene.solids[i].rotation, b.scene.solids[i].rotation);
      EXPECT_EQ(a.scene.solids[i].half_size, b.scene.solids[i].half_size);
    }
    ASSERT_EQ(a.arch.cameras.size(), b.arch.cameras.size());
    const Capture ca = simulate(a.arch, a.scene, seed), cb = simulate(b.arch, b.scene, seed);
    ASSERT_EQ(ca.cameras.size(), cb.cameras.size());
    for (std::size_t c = 0; c < ca.cameras.size(); ++c) {
      EXPECT_EQ(ca.cameras[c].depth, cb.cameras[c].depth) << "seed " << seed << " camera " << c;
      EXPECT_EQ(ca.cameras[c].intensity, cb.cameras[c].intensity);
      EXPECT_EQ(ca.cameras[c].color.size(), cb.cameras[c].color.size());
      EXPECT_TRUE(std::equal(ca.cameras[c].color.begin(), ca.cameras[c].color.end(), cb.cameras[c].color.begin(),
                             [](Rgb8 x, Rgb8 y) { return x.r == y.r && x.g == y.g && x.b == y.b; }));
      EXPECT_EQ(ca.cameras[c].model.camera_to_world.matrix(), cb.cameras[c].model.camera_to_world.matrix());
    }
    // The files too: manifest (truth included) and every PNG.
    palvol::testing::TempDir da, db;
    ASSERT_TRUE(write_capture(ca, da.path()));
    ASSERT_TRUE(write_capture(cb, db.path()));
    std::size_t files = 0;
    for (const auto& e : std::filesystem::directory_iterator(da.path())) {
      EXPECT_EQ(file_bytes(e.path()), file_bytes(db.path() / e.path().filename())) << e.path();
      ++files;
    }
    EXPECT_GE(files, 1 + a.arch.cameras.size());
    // A neighbouring seed draws another scene.
    const RandomScene other = draw_fast(seed + 1);
    EXPECT_NE(other.scene.truth.volume_m3, a.scene.truth.volume_m3);
  }
}

TEST(RandomScene, TruthFieldsSurviveTheCaptureFormat) {
  // A scene with a cylinder, so that the box list carries one.
  std::uint64_t seed = 1;
  RandomScene rs = draw_fast(seed);
  while (rs.draw.cylinders_upright + rs.draw.cylinders_lying == 0) rs = draw_fast(++seed);
  rs = draw_random_scene(seed);
  const Capture c = simulate(rs.arch, rs.scene, seed);
  palvol::testing::TempDir dir;
  ASSERT_TRUE(write_capture(c, dir.path()));
  auto back = read_capture(dir.path());
  ASSERT_TRUE(back) << back.error().message;
  ASSERT_TRUE(back->truth);
  const Truth& t = *back->truth;
  EXPECT_EQ(t.expect_valid, rs.scene.truth.expect_valid);
  EXPECT_EQ(t.expect_reasons, rs.scene.truth.expect_reasons);
  EXPECT_EQ(t.arch_class, arch_class_name(rs.draw.arch_class));
  EXPECT_EQ(t.scene, "random-" + std::to_string(seed));
  EXPECT_EQ(t.description, rs.scene.truth.description);
  ASSERT_TRUE(t.placement);
  ASSERT_TRUE(rs.scene.truth.placement);
  EXPECT_NEAR((t.placement->offset_mm - rs.scene.truth.placement->offset_mm).norm(), 0.0, 1e-9);
  EXPECT_DOUBLE_EQ(t.placement->rotation_deg, rs.scene.truth.placement->rotation_deg);
  EXPECT_EQ(t.placement->overhang_mm, rs.scene.truth.placement->overhang_mm);
  ASSERT_EQ(t.boxes.size(), rs.scene.truth.boxes.size());
  int cylinders = 0;
  for (std::size_t i = 0; i < t.boxes.size(); ++i) {
    EXPECT_EQ(t.boxes[i].cylinder, rs.scene.truth.boxes[i].cylinder);
    if (t.boxes[i].cylinder) {
      ++cylinders;
      EXPECT_NEAR((t.boxes[i].axis - rs.scene.truth.boxes[i].axis).norm(), 0.0, 1e-12);
    }
  }
  EXPECT_GT(cylinders, 0);
}

TEST(RandomScene, TruthAgreesWithItsOwnGeometryFor50Seeds) {
  constexpr double kOverhang = 0.05;
  for (std::uint64_t seed = 1; seed <= 50; ++seed) {
    SCOPED_TRACE("seed " + std::to_string(seed));
    const RandomScene rs = draw_fast(seed);
    const Scene& sc = rs.scene;
    const RandomDraw& d = rs.draw;
    double volume = 0, top = -1e9, lowest = 1e9;
    std::vector<Eigen::Vector2d> foot;
    int loads = 0, others = 0;
    bool upright = true;  // every solid stands on its base: the space under the upper surface is theirs
    std::array<double, 4> reach{-1e9, -1e9, -1e9, -1e9};  // the goods' farthest +x, -x, +y, -y (pallet frame)
    const Eigen::Rotation2Dd to_pallet(-d.pallet_yaw_deg * kPi / 180.0);
    for (const Solid& s : sc.solids) {
      if (s.role != Solid::Role::Load) {
        ++others;
        continue;
      }
      ++loads;
      volume += solid_volume(s);
      upright = upright && s.rotation.col(2).z() > 1.0 - 1e-9;
      for (const auto& p : sample(s)) {
        foot.emplace_back(p.x(), p.y());
        top = std::max(top, p.z());
        lowest = std::min(lowest, p.z());
        // Within the pallet's footprint plus the overhang allowance (pallet frame).
        const Eigen::Vector2d q = to_pallet * (Eigen::Vector2d(p.x(), p.y()) - d.pallet_center);
        EXPECT_LE(std::abs(q.x()), d.pallet_length_m / 2 + kOverhang + 1e-9);
        EXPECT_LE(std::abs(q.y()), d.pallet_width_m / 2 + kOverhang + 1e-9);
        reach = {std::max(reach[0], q.x()), std::max(reach[1], -q.x()), std::max(reach[2], q.y()), std::max(reach[3], -q.y())};
      }
    }
    ASSERT_GT(loads, 0);
    EXPECT_EQ(sc.truth.boxes.size(), static_cast<std::size_t>(loads));
    // The truth's volume is the space under the goods' upper surface (docs/simulator.md): their
    // own volume when every solid stands upright (to the 2 mm sampling of its outline), more
    // under a lying roll or a leaning box.
    if (upright) {
      EXPECT_NEAR(sc.truth.volume_m3, volume, 0.01 * volume);
    } else {
      EXPECT_GE(sc.truth.volume_m3, 0.99 * volume);
    }
    double l = 0, w = 0;
    min_area_rect(foot, l, w);
    EXPECT_NEAR(sc.truth.length_mm, l * 1000.0, 0.5);
    EXPECT_NEAR(sc.truth.width_mm, w * 1000.0, 0.5);
    EXPECT_NEAR(sc.truth.height_mm, (top - sc.deck_height_m) * 1000.0, 0.5);
    EXPECT_NEAR(sc.deck_height_m, d.lift_m + d.pallet_height_m, 1e-12);
    // The placement's overhang: how far the goods reach beyond each side of the drawn pallet, at
    // most the draw's overhang (to the 2 mm sampling of a cylinder's rim).
    ASSERT_TRUE(sc.truth.placement);
    const double half[4] = {d.pallet_length_m / 2, d.pallet_length_m / 2, d.pallet_width_m / 2, d.pallet_width_m / 2};
    for (std::size_t k = 0; k < 4; ++k) {
      EXPECT_NEAR(sc.truth.placement->overhang_mm[k], 1000.0 * std::max(0.0, reach[k] - half[k]), 2.0) << "side " << k;
      EXPECT_LE(sc.truth.placement->overhang_mm[k], 1000.0 * d.overhang_m + 2.0) << "side " << k;
    }
    EXPECT_GE(lowest, sc.deck_height_m - 1e-9);  // on the deck (or on the slip sheet)
    // The goods alone: nothing beyond them counts (a truck's handle would lengthen L by a metre).
    EXPECT_LE(sc.truth.length_mm, 1000.0 * (std::hypot(d.pallet_length_m, d.pallet_width_m) + 2 * kOverhang) + 1e-6);
    EXPECT_EQ(sc.truth.arch_class, arch_class_name(d.arch_class));
    EXPECT_EQ(sc.truth.scene, "random-" + std::to_string(seed));
    EXPECT_FALSE(sc.truth.description.empty());
    // No two solids pass through each other by more than 2 mm.
    for (std::size_t i = 0; i < sc.solids.size(); ++i)
      for (std::size_t j = i + 1; j < sc.solids.size(); ++j)
        EXPECT_FALSE(interpenetrate(sc.solids[i], sc.solids[j], 0.002))
            << role_name(sc.solids[i].role) << " " << i << " and " << role_name(sc.solids[j].role) << " " << j;
    // The arch: its class's cameras, within reach of the goods, the working volume over the pallet.
    const std::size_t cams[] = {3, 1, 2, 4};
    EXPECT_EQ(rs.arch.cameras.size(), cams[static_cast<int>(d.arch_class)]);
    EXPECT_EQ(d.sl_cameras + d.tof_cameras, static_cast<int>(rs.arch.cameras.size()));
    const Box3& wv = rs.arch.working_volume;
    EXPECT_LT(wv.min.x(), -0.9f);
    EXPECT_GT(wv.max.x(), 0.9f);
    EXPECT_GT(wv.max.z(), 1.3f);
    for (const ArchCamera& c : rs.arch.cameras) {
      const Eigen::Vector3d o = c.model.camera_to_world.translation();
      EXPECT_FALSE(wv.contains(static_cast<float>(o.x()), static_cast<float>(o.y()), static_cast<float>(o.z()))) << c.model.name;
      if (c.model.name == "top") {
        EXPECT_GE(o.z(), 2.2 - 0.03);
        EXPECT_LE(o.z(), 3.5 + 0.03);
        EXPECT_LT(c.model.camera_to_world.linear().col(2).z(), -0.99);  // looks down, within a few degrees
      }
    }
    EXPECT_TRUE(rs.arch.geometry());
  }
}

TEST(RandomScene, EveryDistributionReachesItsExtremesIn200Seeds) {
  std::set<int> classes, pallets, handlings, persons, styles, cameras;
  bool top_sl = false, top_tof = false, next = false, wall = false, rack = false, carton = false, film = false;
  bool upright = false, lying = false, wrapped = false, leaning = false, turned = false, dark = false, bright = false,
       tall = false;
  double top_lo = 9, top_hi = 0, yaw_lo = 9, yaw_hi = -9, handle_lo = 99, handle_hi = 0, foot_lo = 9, foot_hi = 0;
  double mast_lo = 9, mast_hi = 0, height_lo = 9, height_hi = 0, gap_hi = 0, overhang_hi = 0, off_lo = 9, off_hi = -9;
  int stacks_hi = 0;
  for (std::uint64_t seed = 1; seed <= 200; ++seed) {
    const RandomScene rs = draw_fast(seed);
    const RandomDraw& d = rs.draw;
    classes.insert(static_cast<int>(d.arch_class));
    pallets.insert(static_cast<int>(d.pallet));
    handlings.insert(static_cast<int>(d.handling));
    persons.insert(static_cast<int>(d.person));
    styles.insert(static_cast<int>(d.style));
    cameras.insert(static_cast<int>(rs.arch.cameras.size()));
    if (d.arch_class == ArchClass::TopOnly) (d.sl_cameras ? top_sl : top_tof) = true;
    next |= d.next_pallet, wall |= d.wall, rack |= d.rack, carton |= d.floor_carton, film |= d.floor_film;
    upright |= d.cylinders_upright > 0, lying |= d.cylinders_lying > 0, wrapped |= d.wrapped, leaning |= d.leaning;
    turned |= d.yawed_box, dark |= d.dark_cartons > 0, bright |= d.bright_cartons > 0, tall |= d.tall;
    if (d.top_height_m > 0) top_lo = std::min(top_lo, d.top_height_m), top_hi = std::max(top_hi, d.top_height_m);
    yaw_lo = std::min(yaw_lo, d.pallet_yaw_deg), yaw_hi = std::max(yaw_hi, d.pallet_yaw_deg);
    off_lo = std::min(off_lo, d.pallet_center.y()), off_hi = std::max(off_hi, d.pallet_center.y());
    if (d.handling == Handling::HandTruck) {
      handle_lo = std::min(handle_lo, d.handle_deg), handle_hi = std::max(handle_hi, d.handle_deg);
      foot_lo = std::min(foot_lo, d.foot_m), foot_hi = std::max(foot_hi, d.foot_m);
    }
    if (d.handling == Handling::Forklift) mast_lo = std::min(mast_lo, d.mast_m), mast_hi = std::max(mast_hi, d.mast_m);
    if (d.person != OperatorPose::None)
      height_lo = std::min(height_lo, d.person_height_m), height_hi = std::max(height_hi, d.person_height_m);
    gap_hi = std::max(gap_hi, d.max_gap_m), overhang_hi = std::max(overhang_hi, d.overhang_m);
    stacks_hi = std::max(stacks_hi, d.stacks);
  }
  EXPECT_EQ(classes.size(), static_cast<std::size_t>(kArchClassCount));
  EXPECT_EQ(pallets.size(), static_cast<std::size_t>(kPalletKindCount));
  EXPECT_EQ(handlings.size(), 3u);
  EXPECT_EQ(persons.size(), 4u);  // none, holding, beside, touching
  EXPECT_EQ(styles.size(), 4u);
  EXPECT_EQ(cameras, (std::set<int>{1, 2, 3, 4}));
  EXPECT_TRUE(top_sl && top_tof);
  EXPECT_TRUE(next && wall && rack && carton && film);
  EXPECT_TRUE(upright && lying && wrapped && leaning && turned && dark && bright && tall);
  EXPECT_LT(top_lo, 2.3);
  EXPECT_GT(top_hi, 3.4);
  EXPECT_LT(yaw_lo, -9.0);
  EXPECT_GT(yaw_hi, 9.0);
  EXPECT_LT(off_lo, -0.09);
  EXPECT_GT(off_hi, 0.09);
  EXPECT_LT(handle_lo, 7.0);
  EXPECT_GT(handle_hi, 63.0);
  EXPECT_LT(foot_lo, 0.14);
  EXPECT_GT(foot_hi, 0.46);
  EXPECT_LT(mast_lo, 0.25);
  EXPECT_GT(mast_hi, 0.55);
  EXPECT_LT(height_lo, 1.63);
  EXPECT_GT(height_hi, 1.87);
  EXPECT_GT(gap_hi, 0.08);
  EXPECT_GT(overhang_hi, 0.04);
  EXPECT_GE(stacks_hi, 6);
}

TEST(RandomScene, VisibilityVerdictsAreConsistent) {
  int valid = 0, invalid = 0;
  const std::set<std::string> known{"load-out-of-view", "load-occluded"};
  for (std::uint64_t seed = 1; seed <= 30; ++seed) {
    const RandomScene rs = draw_random_scene(seed);
    const Truth& t = rs.scene.truth;
    ASSERT_TRUE(t.expect_valid.has_value());
    EXPECT_EQ(*t.expect_valid, t.expect_reasons.empty()) << seed;
    for (const auto& r : t.expect_reasons) EXPECT_TRUE(known.count(r)) << r;
    (*t.expect_valid ? valid : invalid) += 1;
    // The same scene without the visibility traces has the same solids and dimensions.
    const RandomScene fast = draw_fast(seed);
    EXPECT_EQ(fast.scene.solids.size(), rs.scene.solids.size());
    EXPECT_EQ(fast.scene.truth.volume_m3, t.volume_m3);
    EXPECT_FALSE(fast.scene.truth.expect_valid.has_value());
  }
  // Most scenes can be measured; the distributions are wide enough that some cannot.
  EXPECT_GT(valid, 20);
}

// A scene of the given class that its arch sees whole.
RandomScene seen_scene(ArchClass cls) {
  for (std::uint64_t seed = 1;; ++seed) {
    RandomScene rs = draw_random_scene(seed);
    if (rs.draw.arch_class == cls && rs.scene.truth.expect_valid.value_or(false)) return rs;
  }
}

TEST(RandomScene, GoodsNoCameraSeesMustBeFlaggedOutOfView) {
  // Every camera turned to look the other way (180° about its own x axis): nothing is seen.
  RandomScene rs = seen_scene(ArchClass::Three);
  for (ArchCamera& c : rs.arch.cameras)
    c.model.camera_to_world.linear() = c.model.camera_to_world.linear() * Eigen::AngleAxisd(kPi, Eigen::Vector3d::UnitX());
  judge_visibility(rs);
  EXPECT_EQ(rs.scene.truth.expect_valid, false);
  EXPECT_EQ(rs.scene.truth.expect_reasons, std::vector<std::string>{"load-out-of-view"});
  // Goods taller than the working volume: out of view too, whatever the cameras see.
  RandomScene tall = seen_scene(ArchClass::Four);
  tall.arch.working_volume.max.z() = static_cast<float>(tall.scene.deck_height_m + tall.scene.truth.height_mm / 1000.0 - 0.05);
  judge_visibility(tall);
  EXPECT_EQ(tall.scene.truth.expect_reasons, std::vector<std::string>{"load-out-of-view"});
}

TEST(RandomScene, GoodsOnlyClutterHidesMustBeFlaggedOccluded) {
  // A thin shell (clutter) around the pallet and the goods hides them from every camera; without
  // it they are seen, so the verdict is "load-occluded".
  RandomScene rs = seen_scene(ArchClass::Three);
  const double top = rs.scene.deck_height_m + rs.scene.truth.height_mm / 1000.0 + 0.1;
  auto board = [&](Eigen::Vector3d c, Eigen::Vector3d size) {
    Solid b;
    b.center = c;
    b.half_size = size / 2;
    b.role = Solid::Role::Clutter;
    b.material = MaterialId::Concrete;
    rs.scene.solids.push_back(b);
  };
  board({0, 0, top}, {2.0, 1.8, 0.01});
  for (double s : {-1.0, 1.0}) {
    board({s * 0.99, 0, top / 2}, {0.01, 1.8, top});
    board({0, s * 0.89, top / 2}, {2.0, 0.01, top});
  }
  judge_visibility(rs);
  EXPECT_EQ(rs.scene.truth.expect_valid, false);
  EXPECT_EQ(rs.scene.truth.expect_reasons, std::vector<std::string>{"load-occluded"});
}

TEST(RandomScene, CylinderPrimitiveRendersAtItsSurface) {
  // An upright cylinder, radius 0.3, from z = 0 to 0.8, under a camera 2.5 m up looking straight
  // down: the centre pixel sees its top at depth 2.5 - 0.8 = 1.7 m. A camera 2 m away on the y axis
  // at 0.4 m height looking at the axis sees the mantle at depth 2 - 0.3 = 1.7 m.
  Scene scene;
  Solid c;
  c.shape = Solid::Shape::Cylinder;
  c.center = Eigen::Vector3d(0, 0, 0.4);
  c.half_size = Eigen::Vector3d(0.3, 0.3, 0.4);
  scene.solids.push_back(c);
  EXPECT_NEAR(c.volume(), kPi * 0.09 * 0.8, 1e-12);
  EXPECT_NEAR(c.top(), 0.8, 1e-12);
  auto cam = [](const Eigen::Vector3d& pos, const Eigen::Vector3d& at, const Eigen::Vector3d& down) {
    CameraModel m;
    m.name = "c";
    m.intrinsics = intrinsics_from_fov(101, 101, 40, 40);
    m.camera_to_world = look_at(pos, at, down);
    return m;
  };
  SolidTrace tr;
  trace_camera(cam({0, 0, 2.5}, {0, 0, 0}, {0, -1, 0}), scene, 1, tr);
  EXPECT_NEAR(tr.depth[50 * 101 + 50], 1.7, 1e-6);
  EXPECT_EQ(tr.solid[50 * 101 + 50], 0);
  trace_camera(cam({0, -2, 0.4}, {0, 0, 0.4}, {0, 0, -1}), scene, 1, tr);
  EXPECT_NEAR(tr.depth[50 * 101 + 50], 1.7, 1e-6);
  // 20 px right of centre: the ray leaves at tan = 20/fx; it meets the circle x² + (y+2)² ... in
  // the camera frame the mantle at lateral offset t·k, depth t: (t·k)² + (2 - t)² = 0.09.
  const double k = 20.0 / tr.fx;
  const double a = 1 + k * k, b = -4, cc = 4 - 0.09;
  EXPECT_NEAR(tr.depth[50 * 101 + 70], (-b - std::sqrt(b * b - 4 * a * cc)) / (2 * a), 1e-6);
  // A lying cylinder's bounding box half-sizes follow its axis: the truth's height is its top.
  Solid lying = c;
  lying.rotation = Eigen::AngleAxisd(kPi / 2, Eigen::Vector3d::UnitY()).toRotationMatrix();
  lying.center = Eigen::Vector3d(0, 0, 0.3);
  EXPECT_NEAR(lying.top(), 0.6, 1e-12);
  // Rendered through the sensor models with every effect off, the top camera's depth is 1.7 m.
  Arch arch;
  arch.name = "unit";
  ArchCamera top;
  top.model = cam({0, 0, 2.5}, {0, 0, 0}, {0, -1, 0});
  top.model.technology = Technology::TimeOfFlight;
  top.model.has_intensity = true;
  top.min_range_m = 0.1, top.max_range_m = 5.0;
  arch.cameras.push_back(top);
  arch.effects = SensorEffects::none();
  const Capture cap = simulate(arch, scene, 1);
  EXPECT_NEAR(cap.cameras[0].depth[50 * 101 + 50], 1700, 1);
}

}  // namespace
}  // namespace palvol::sim
