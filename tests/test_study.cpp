// palvol study (paper §2): the simulator's sensors measured as the paper measured real ones.
// Expectations are written from the published models, not from the study's own output: Nguyen,
// Izadi & Lovell 2012's σz for structured light; for ToF the amplitude model the simulator
// documents (docs/simulator.md: 32000 counts at 1 m for a white target, cos³ fall-off, specular
// lobe) fed into tof_sigma_range; the interference factor 1.5 per extra projector.
#include "palvol/study/study.hpp"

#include "palvol/hal/sim/renderer.hpp"

#include <gtest/gtest.h>

#include <unistd.h>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <numbers>

namespace palvol::study {
namespace {

namespace fs = std::filesystem;

// Nguyen et al. 2012, axial noise for θ below 60°, metres.
double nguyen(double z) { return 0.0012 + 0.0019 * (z - 0.4) * (z - 0.4); }

// sqrt(mean σ²) over the interior of the target (contours carry the lateral jitter crossing the
// silhouette, paper Fig. 5, which is not the axial model being checked).
double interior_rms_sigma(const Precision& p) {
  double s = 0;
  int n = 0;
  for (std::size_t i = 0; i < p.analysed.size(); ++i)
    if (p.analysed[i] && !p.contour[i]) s += double(p.sigma_mm[i]) * p.sigma_mm[i], ++n;
  return n ? std::sqrt(s / n) : 0.0;
}

TEST(StudySweep, StructuredLightSigmaFollowsNguyenAtEachDistance) {
  EXPECT_NEAR(sim::nguyen_sigma_z(2.0, 0.0), 0.0012 + 0.0019 * 1.6 * 1.6, 1e-12);
  // At 0.95, 0.99 and 1.155 m rounding the 1/8-px depth steps to whole millimetres used to make
  // σ 111 %, 87 % and 89 % of Nguyen's (fixed in the renderer by dithering that rounding).
  for (const double d : {0.8, 0.95, 0.99, 1.155, 1.5, 2.0, 2.5, 3.0, 3.5}) {
    const SweepPoint pt = sweep_point(Technology::StructuredLight, sim::MaterialId::Cardboard, d, 12, 7, true);
    ASSERT_TRUE(pt.seen) << d;
    EXPECT_GT(pt.precision.interior.pixels, 50000) << d;
    const double expected = nguyen(d) * 1000.0;
    EXPECT_NEAR(interior_rms_sigma(pt.precision), expected, 0.10 * expected) << "distance " << d << " m";
    // Accuracy: the model has no systematic error; the mean error is a fraction of σ.
    EXPECT_LT(std::abs(pt.mean_error_mm), 0.1 * expected + 0.2) << d;
    // 0.2 % per-pixel dropout per frame on cardboard (docs/simulator.md): 1 - 0.998^12 = 2.4 %.
    EXPECT_NEAR(pt.precision.dropout_pct, 100 * (1 - std::pow(0.998, 12)), 1.0) << d;
  }
}

TEST(StudySweep, StructuredLightIsOutOfRangeAt4m) {
  // The Xtion's range is 0.8-3.5 m (paper Table 1): at 4 m there is no data.
  EXPECT_FALSE(sweep_point(Technology::StructuredLight, sim::MaterialId::Cardboard, 4.0, 2).seen);
}

// The ToF σ the simulator documents for pixel (u, v) of a target perpendicular to the axis at
// depth D: range r = D·|ray|, incidence = off-axis angle, amplitude from tof_amplitude with the
// cos³ LED fall-off plus the specular lobe, σ of the range seen as depth (× cos).
double tof_expected_mm(const CameraModel& m, int u, int v, double D, sim::MaterialId mat) {
  const Intrinsics& k = m.intrinsics;
  const double x = (u - k.cx) / k.fx, y = (v - k.cy) / k.fy, len = std::sqrt(1 + x * x + y * y);
  const double c = 1.0 / len, r = D * len;
  const sim::Material& mt = sim::material(mat);
  double a = sim::tof_amplitude(mt.ir_albedo, c, r) * c * c * c;
  const double alpha = std::acos(c), lobe_width = 2.0 * std::numbers::pi / 180.0;
  a += mt.specular * std::exp(-0.5 * (alpha / lobe_width) * (alpha / lobe_width)) * 32000.0 / (r * r);
  return sim::tof_sigma_range(a) * c * 1000.0;
}

struct Versus {
  double measured = 0, expected = 0;
  int pixels = 0;
};

// Interior pixels, optionally only those off the specular lobe (over 8° off axis).
Versus tof_versus_model(const Precision& p, double D, sim::MaterialId mat, bool off_lobe) {
  Versus r;
  double sm = 0, se = 0;
  for (int v = 0; v < p.height; ++v)
    for (int u = 0; u < p.width; ++u) {
      const std::size_t i = static_cast<std::size_t>(v) * p.width + u;
      if (!p.analysed[i] || p.contour[i]) continue;
      const Intrinsics& k = p.model.intrinsics;
      const double x = (u - k.cx) / k.fx, y = (v - k.cy) / k.fy;
      if (off_lobe && std::atan(std::sqrt(x * x + y * y)) < 8.0 * std::numbers::pi / 180.0) continue;
      const double e = tof_expected_mm(p.model, u, v, D, mat);
      sm += double(p.sigma_mm[i]) * p.sigma_mm[i];
      se += e * e;
      ++r.pixels;
    }
  r.measured = std::sqrt(sm / r.pixels);
  r.expected = std::sqrt(se / r.pixels);
  return r;
}

TEST(StudySweep, TofSigmaFollowsTheAmplitudeModelAtEachDistance) {
  for (const double d : {0.8, 1.5, 3.0, 4.0}) {
    const SweepPoint pt = sweep_point(Technology::TimeOfFlight, sim::MaterialId::Cardboard, d, 24, 11, true);
    ASSERT_TRUE(pt.seen) << d;
    const Versus r = tof_versus_model(pt.precision, d, sim::MaterialId::Cardboard, false);
    EXPECT_GT(r.pixels, 5000) << d;
    EXPECT_NEAR(r.measured, r.expected, 0.10 * r.expected) << "distance " << d << " m";
    EXPECT_LT(std::abs(pt.mean_error_mm), 0.1 * r.expected + 0.2) << d;
  }
}

TEST(StudySweep, TofSigmaRisesOnTheBlackPalletAsTheModelSays) {
  // Paper §2.1, Fig. 4: the Mesa's precision is "pretty bad" on the plastic pallet. In the model
  // the black plastic returns 0.04 of the light (cardboard 0.55), and σ is inversely
  // proportional to the amplitude: about 14 times the cardboard's off the specular highlight.
  const double d = 1.5;
  const SweepPoint black = sweep_point(Technology::TimeOfFlight, sim::MaterialId::BlackPlastic, d, 24, 21, true);
  const SweepPoint card = sweep_point(Technology::TimeOfFlight, sim::MaterialId::Cardboard, d, 24, 21, true);
  ASSERT_TRUE(black.seen && card.seen);
  const Versus b = tof_versus_model(black.precision, d, sim::MaterialId::BlackPlastic, true);
  const Versus c = tof_versus_model(card.precision, d, sim::MaterialId::Cardboard, true);
  ASSERT_GT(b.pixels, 3000);
  EXPECT_NEAR(b.measured, b.expected, 0.10 * b.expected);
  EXPECT_NEAR(c.measured, c.expected, 0.10 * c.expected);
  EXPECT_NEAR(b.measured / c.measured, 0.55 / 0.04, 0.15 * 0.55 / 0.04);
  EXPECT_GT(black.sigma_mm, 8 * card.sigma_mm);
}

// --- Interference: two Xtions looking at one wall, side by side (paper Fig. 10) -------------

ArchCamera xtion(const char* name, double x) {
  ArchCamera c = paper_arch().cameras[1];
  c.model.name = name;
  c.model.camera_to_world = look_at({x, -1.5, 1.2}, {x, 0.0, 1.2}, {0, 0, -1});
  return c;
}

sim::Scene wall() {
  sim::Scene s;
  sim::Solid w;
  w.center = {0.0, 0.05, 1.2};
  w.half_size = {3.0, 0.05, 1.15};
  w.material = sim::MaterialId::Cardboard;
  w.role = sim::Solid::Role::Clutter;
  s.solids.push_back(w);
  return s;
}

Precision study_of(const Arch& arch, std::uint64_t first_seed, int frames) {
  sim::ArchRenderer r(arch);
  PrecisionStudy st("a");
  Capture c;
  for (int f = 0; f < frames; ++f) {
    r.render(wall(), first_seed + static_cast<std::uint64_t>(f), c);
    EXPECT_TRUE(st.add(c, "frame"));
  }
  Target t;
  t.distance_m = 1.5;
  auto p = st.finish(t);
  EXPECT_TRUE(p) << (p ? "" : p.error().message);
  return std::move(*p);
}

Interference interference(bool switch_on) {
  Arch alone;
  alone.cameras = {xtion("a", 0.0)};
  Arch together = alone;
  // B stands 0.8 m to the right: its pattern covers A's view from x = -0.04 m (its projector is
  // 7.5 cm further right and 10 % wider), i.e. from column 319.5 - 577.3 · 0.04 / 1.5 = 304 on.
  together.cameras.push_back(xtion("b", 0.8));
  together.effects.interference = switch_on;
  // Different seeds for the two series: independent frames, as two recording sessions are.
  auto r = compare(study_of(alone, 1, 12), study_of(together, 101, 12));
  EXPECT_TRUE(r);
  return std::move(*r);
}

TEST(StudyInterference, FindsTheSecondXtionWhereItsPatternLands) {
  const Interference r = interference(true);
  EXPECT_TRUE(r.found);
  // Where: the right part of A's image, from about column 304 to the border.
  EXPECT_NEAR(r.affected_u0, 304, 24);
  EXPECT_EQ(r.affected_u1, 639);
  EXPECT_EQ(r.affected_v0, 0);
  EXPECT_EQ(r.affected_v1, 479);
  // How much: σ × 1.5 under one extra projector (docs/simulator.md), measured in the affected
  // columns; the left part is unchanged.
  double ra = 0, rt = 0, la = 0, lt = 0;
  for (int v = 0; v < 480; ++v)
    for (int u = 0; u < 640; ++u) {
      const std::size_t i = static_cast<std::size_t>(v) * 640 + u;
      if (!r.alone.analysed[i] || !r.together.analysed[i] || r.alone.contour[i] || r.together.contour[i]) continue;
      const double a2 = double(r.alone.sigma_mm[i]) * r.alone.sigma_mm[i],
                   t2 = double(r.together.sigma_mm[i]) * r.together.sigma_mm[i];
      if (u >= 340) ra += a2, rt += t2;
      if (u < 270) la += a2, lt += t2;
    }
  std::printf(
      "interference on: mean σ %.2f -> %.2f mm (%+.1f %%), lit columns σ x %.3f, unlit x %.3f, dropout %.1f -> %.1f %%, "
      "depth change %+.2f mm, affected %.1f %% (columns %d-%d)\n",
      r.sigma_alone_mm, r.sigma_together_mm, r.sigma_change_pct, std::sqrt(rt / ra), std::sqrt(lt / la), r.dropout_alone_pct,
      r.dropout_together_pct, r.mean_depth_change_mm, r.affected_pct, r.affected_u0, r.affected_u1);
  EXPECT_NEAR(std::sqrt(rt / ra), 1.5, 0.15);
  EXPECT_NEAR(std::sqrt(lt / la), 1.0, 0.05);
  // Accuracy is not affected (paper §2.2: "the accuracy is not affected").
  EXPECT_LT(std::abs(r.mean_depth_change_mm), 0.3);
  // 2 % holes per frame where the pattern lands: 1 - 0.98^12 = 22 % of those pixels drop at least once.
  EXPECT_GT(r.dropout_together_pct, r.dropout_alone_pct + 5.0);
}

TEST(StudyInterference, AnXtionPatternOnTheSr4000) {
  // Paper Fig. 8: the Mesa's variability rises a little with an Asus running. The model: σ × 1.15
  // where an Xtion's pattern lands (docs/simulator.md). The SR4000 at A's place, the Xtion at B's.
  Arch alone;
  alone.cameras = {paper_arch().cameras[2]};
  alone.cameras[0].model.name = "a";
  alone.cameras[0].model.camera_to_world = look_at({0.0, -1.5, 1.2}, {0.0, 0.0, 1.2}, {0, 0, -1});
  Arch together = alone;
  together.cameras.push_back(xtion("b", 0.8));
  auto r = compare(study_of(alone, 1, 12), study_of(together, 101, 12));
  ASSERT_TRUE(r) << r.error().message;
  EXPECT_TRUE(r->found);
  // x = -0.04 m on the wall is column 87.5 - 220.1 · 0.04 / 1.5 = 82 of the SR4000's image.
  EXPECT_NEAR(r->affected_u0, 82, 16);
  EXPECT_EQ(r->affected_u1, 175);
  double ra = 0, rt = 0;
  for (int v = 0; v < 144; ++v)
    for (int u = 100; u < 176; ++u) {
      const std::size_t i = static_cast<std::size_t>(v) * 176 + u;
      if (!r->alone.analysed[i] || !r->together.analysed[i] || r->alone.contour[i] || r->together.contour[i]) continue;
      ra += double(r->alone.sigma_mm[i]) * r->alone.sigma_mm[i];
      rt += double(r->together.sigma_mm[i]) * r->together.sigma_mm[i];
    }
  EXPECT_NEAR(std::sqrt(rt / ra), 1.15, 0.05);
  EXPECT_LT(std::abs(r->mean_depth_change_mm), 0.3);
}

TEST(StudyInterference, FindsNothingWithTheSwitchOff) {
  const Interference r = interference(false);
  std::printf(
      "interference off: mean σ %.2f -> %.2f mm (%+.1f %%), dropout %.1f -> %.1f %%, depth change %+.2f mm, affected %.1f %%\n",
      r.sigma_alone_mm, r.sigma_together_mm, r.sigma_change_pct, r.dropout_alone_pct, r.dropout_together_pct,
      r.mean_depth_change_mm, r.affected_pct);
  EXPECT_FALSE(r.found) << r.affected_pct << " % affected";
  EXPECT_LT(std::abs(r.sigma_change_pct), 3.0);
  EXPECT_LT(std::abs(r.mean_depth_change_mm), 0.3);
}

// --- Streaming statistics and accuracy on hand-made frames --------------------------------

CameraCapture frame(const char* name, int w, int h, std::uint16_t value) {
  CameraCapture c;
  c.model.name = name;
  c.model.intrinsics = intrinsics_from_fov(w, h, 60, 45);
  c.depth.assign(static_cast<std::size_t>(w) * h, value);
  return c;
}

Capture capture_of(std::vector<CameraCapture> cams) {
  Capture c;
  c.cameras = std::move(cams);
  return c;
}

TEST(StudyPrecision, WelfordMeanSigmaAndDropout) {
  PixelStats s;
  s.reset(2, 1, false);
  const std::uint16_t f[4][2] = {{1000, 5}, {1002, 5}, {0, 5}, {1004, 5}};
  for (const auto& x : f) s.add(x, nullptr);
  EXPECT_EQ(s.frames(), 4);
  EXPECT_EQ(s.count(0), 3u);
  EXPECT_DOUBLE_EQ(s.mean(0), 1002.0);
  EXPECT_DOUBLE_EQ(s.variance(0), 4.0);  // sample variance of 1000, 1002, 1004
  EXPECT_DOUBLE_EQ(s.variance(1), 0.0);
}

TEST(StudyPrecision, AccuracyAndRmsAgainstAWorldPlane) {
  // Camera at the world origin looking along world z (identity pose); the target is z = 2 m.
  PrecisionStudy st;
  for (int k = 0; k < 4; ++k) {
    CameraCapture c = frame("cam", 32, 24, 0);
    for (std::size_t i = 0; i < c.depth.size(); ++i) c.depth[i] = k % 2 ? 2015 : 2005;  // +10 mm bias, σ ≈ 5.8
    ASSERT_TRUE(st.add(capture_of({c}), "f" + std::to_string(k)));
  }
  Target t;
  t.world_plane = Eigen::Vector4d(0, 0, 1, -2);
  auto p = st.finish(t);
  ASSERT_TRUE(p) << p.error().message;
  EXPECT_EQ(p->all.pixels, 32 * 24);
  EXPECT_NEAR(p->mean_error_mm, 10.0, 1e-9);
  EXPECT_NEAR(p->all.mean_sigma_mm, std::sqrt(100.0 / 3.0), 1e-5);  // σ maps are float
  EXPECT_NEAR(p->rms_error_mm, std::sqrt(100.0 + 25.0), 1e-9);      // bias² + population variance
  EXPECT_NEAR(p->target_depth_mm, 2000.0, 1e-9);
  EXPECT_DOUBLE_EQ(p->dropout_pct, 0.0);
  // The contour ring: the image border is not a contour; a flat target has none.
  EXPECT_EQ(p->contours.pixels, 0);
}

TEST(StudyPrecision, ReadsCaptureDirectories) {
  const fs::path dir = fs::temp_directory_path() / ("palvol-test_study-" + std::to_string(::getpid()));
  fs::remove_all(dir);
  std::vector<std::string> dirs;
  for (int k = 0; k < 3; ++k) {
    CameraCapture c = frame("cam", 16, 12, static_cast<std::uint16_t>(1500 + k));
    dirs.push_back((dir / std::to_string(k)).string());
    ASSERT_TRUE(write_capture(capture_of({c}), dirs.back()));
  }
  auto p = precision_of(dirs, "", std::nullopt);
  fs::remove_all(dir);
  ASSERT_TRUE(p) << p.error().message;
  EXPECT_EQ(p->frames, 3);
  EXPECT_NEAR(p->all.mean_sigma_mm, 1.0, 1e-9);
}

// --- Bad input: each a clear message ------------------------------------------------------

TEST(StudyBadInput, CapturesOfDifferentSizes) {
  PrecisionStudy st;
  ASSERT_TRUE(st.add(capture_of({frame("cam", 32, 24, 1000)}), "c1"));
  auto r = st.add(capture_of({frame("cam", 64, 48, 1000)}), "c2");
  ASSERT_FALSE(r);
  EXPECT_EQ(r.error().message,
            "c2: camera \"cam\" is 64x48 but in c1 it is 32x24: captures of different cameras are mixed; a study needs "
            "N frames of one camera");
}

TEST(StudyBadInput, CapturesOfDifferentCameras) {
  PrecisionStudy st;
  ASSERT_TRUE(st.add(capture_of({frame("left", 32, 24, 1000)}), "c1"));
  auto r = st.add(capture_of({frame("top", 32, 24, 1000)}), "c2");
  ASSERT_FALSE(r);
  EXPECT_NE(r.error().message.find("c2: camera \"top\" but c1 has \"left\": captures of different cameras are mixed"),
            std::string::npos)
      << r.error().message;
}

TEST(StudyBadInput, SeveralCamerasWithoutChoosingOne) {
  PrecisionStudy st;
  auto r = st.add(capture_of({frame("left", 8, 8, 1), frame("top", 8, 8, 1)}), "c1");
  ASSERT_FALSE(r);
  EXPECT_EQ(r.error().message, "c1: has 2 cameras (left, top); choose one with --camera NAME");
  PrecisionStudy named("right");
  auto r2 = named.add(capture_of({frame("left", 8, 8, 1), frame("top", 8, 8, 1)}), "c1");
  ASSERT_FALSE(r2);
  EXPECT_EQ(r2.error().message, "c1: no camera \"right\" (it has: left, top)");
}

TEST(StudyBadInput, FewerThanTwoFrames) {
  PrecisionStudy st;
  auto none = st.finish(std::nullopt);
  ASSERT_FALSE(none);
  EXPECT_NE(none.error().message.find("at least 2 frames of the camera, got 0"), std::string::npos);
  ASSERT_TRUE(st.add(capture_of({frame("cam", 8, 8, 1000)}), "c1"));
  auto one = st.finish(std::nullopt);
  ASSERT_FALSE(one);
  EXPECT_NE(one.error().message.find("at least 2 frames of the camera, got 1"), std::string::npos) << one.error().message;
}

TEST(StudyBadInput, TargetPlaneThatNoPixelSees) {
  PrecisionStudy st;
  for (int k = 0; k < 2; ++k) ASSERT_TRUE(st.add(capture_of({frame("cam", 8, 8, 1000)}), "c"));
  Target behind;  // z = -1 m: behind the camera (identity pose looks along +z)
  behind.world_plane = Eigen::Vector4d(0, 0, 1, 1);
  auto r = st.finish(behind);
  ASSERT_FALSE(r);
  EXPECT_NE(r.error().message.find("no pixel of camera \"cam\" looks at it"), std::string::npos) << r.error().message;
  Target far;  // in view, but every pixel reads 1 m, not 3 m
  far.distance_m = 3.0;
  auto r2 = st.finish(far);
  ASSERT_FALSE(r2);
  EXPECT_NE(r2.error().message.find("target at 3.000 m: no pixel of camera \"cam\" sees it: 64 pixels look at the plane "
                                    "but the closest mean depth is 66.7 % off the plane"),
            std::string::npos)
      << r2.error().message;
}

TEST(StudyBadInput, MalformedPlane) {
  EXPECT_FALSE(parse_plane("0,0,1"));
  EXPECT_FALSE(parse_plane("0,0,1,x"));
  EXPECT_FALSE(parse_plane("0,0,0,1"));
  EXPECT_FALSE(parse_plane("0,0,1,2,3"));
  auto p = parse_plane("0,0,2,-4");
  ASSERT_TRUE(p);
  EXPECT_DOUBLE_EQ((*p)[2], 1.0);
  EXPECT_DOUBLE_EQ((*p)[3], -2.0);
}

TEST(StudyBadInput, InterferenceOfDifferentCameras) {
  PrecisionStudy a, b;
  for (int k = 0; k < 2; ++k) {
    ASSERT_TRUE(a.add(capture_of({frame("left", 8, 8, static_cast<std::uint16_t>(1000 + k))}), "a"));
    ASSERT_TRUE(b.add(capture_of({frame("top", 8, 8, static_cast<std::uint16_t>(1000 + k))}), "b"));
  }
  auto r = compare(*a.finish(std::nullopt), *b.finish(std::nullopt));
  ASSERT_FALSE(r);
  EXPECT_NE(r.error().message.find("an interference study compares one camera"), std::string::npos);
}

}  // namespace
}  // namespace palvol::study
