// Unit tests for palvol::Pipeline (paper §3 segmentation, §5 volume). Two kinds of input:
//  * synthetic depth images from a camera looking straight down, built pixel by pixel with the
//    pinhole model worked out in the test, so every expected label, count, position and
//    height follows from hand geometry;
//  * noise-free simulated frames of boxes (palvol::sim, SensorEffects::none()) on the paper's arch,
//    checked against the scene's ground truth within quantisation bounds derived below.
#include "palvol/pipeline/pipeline.hpp"

#include "palvol/hal/arch.hpp"
#include "palvol/hal/sim/renderer.hpp"
#include "palvol/hal/sim/scene.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <functional>
#include <numbers>
#include <optional>
#include <string>
#include <vector>

namespace palvol {
namespace {

constexpr double kPi = std::numbers::pi;

// ---------------------------------------------------------------------------------------------
// A synthetic camera looking straight down from (0, 0, H): camera x = world +x, camera y = world
// -y, optical axis = world -z (a proper rotation: x × y = (1,0,0) × (0,-1,0) = (0,0,-1) = z).
// A pixel (u, v) with depth d (along the axis) is the world point
//   X = (u - cx)/f · d,   Y = -(v - cy)/f · d,   Z = H - d.
struct DownCamera {
  double H = 2.5;
  int w = 200, h = 160;
  double f = 200.0;
  [[nodiscard]] double cx() const { return (w - 1) / 2.0; }
  [[nodiscard]] double cy() const { return (h - 1) / 2.0; }
  [[nodiscard]] CameraModel model(Technology t = Technology::TimeOfFlight, bool intensity = false) const {
    CameraModel m;
    m.name = "down";
    m.technology = t;
    m.intrinsics = Intrinsics{w, h, f, f, cx(), cy()};
    Pose p = Pose::Identity();
    p.linear() << 1, 0, 0,  //
        0, -1, 0,           //
        0, 0, -1;
    p.translation() = Eigen::Vector3d(0, 0, H);
    m.camera_to_world = p;
    m.has_intensity = intensity;
    return m;
  }
  // Depth (mm) of a horizontal surface at height z.
  [[nodiscard]] std::uint16_t depth_mm(double z) const { return static_cast<std::uint16_t>(std::lround((H - z) * 1000.0)); }
  [[nodiscard]] double x_of(int u, double d) const { return (u - cx()) / f * d; }
  [[nodiscard]] double y_of(int v, double d) const { return -(v - cy()) / f * d; }
};

struct Image {
  int w = 0, h = 0;
  std::vector<std::uint16_t> depth, intensity;
  Image(int width, int height, std::uint16_t d, bool with_intensity = false, std::uint16_t a = 0)
      : w(width), h(height), depth(static_cast<std::size_t>(width) * height, d) {
    if (with_intensity) intensity.assign(depth.size(), a);
  }
  std::uint16_t& at(int u, int v) { return depth[static_cast<std::size_t>(v) * w + u]; }
  std::uint16_t& amp(int u, int v) { return intensity[static_cast<std::size_t>(v) * w + u]; }
  [[nodiscard]] FrameView view() const {
    FrameView f;
    f.depth = {depth.data(), w, h, w};
    if (!intensity.empty()) f.intensity = {intensity.data(), w, h, w};
    return f;
  }
};

ArchGeometry geometry_of(const CameraModel& m, const GroundPlane& ground = {}) {
  ArchGeometry g;
  g.cameras[0] = m;
  g.camera_count = 1;
  g.ground = ground;
  return g;
}

Pipeline make_pipeline(const ArchGeometry& g, const PipelineConfig& cfg = {}) {
  auto p = Pipeline::create(g, cfg);
  if (!p) {
    ADD_FAILURE() << p.error().message;
    std::abort();
  }
  return std::move(*p);
}

Measurement measure(Pipeline& p, const Image& img, MethodMask methods = kAllMethods) {
  const FrameView f = img.view();
  Measurement m;
  p.measure({&f, 1}, methods, m);
  return m;
}

PixelLabel label(const Pipeline& p, int u, int v) { return p.labels(0).at(u, v); }
bool kept(PixelLabel l) { return l == PixelLabel::Load || l == PixelLabel::Clutter; }
int count_label(const Pipeline& p, PixelLabel l) {
  const auto img = p.labels(0);
  int n = 0;
  for (int v = 0; v < img.height; ++v)
    for (int u = 0; u < img.width; ++u) n += img.at(u, v) == l;
  return n;
}
std::string reasons_text(std::uint32_t r) {
  char buf[256];
  return quality_text(r, buf);
}

// Angle between the long side and the x axis, folded into [0, pi/2].
double axis_angle(double yaw) {
  double a = std::fmod(std::abs(yaw), kPi);
  return std::min(a, kPi - a);
}

// ---------------------------------------------------------------------------------------------
// Steps 1-2: deprojection against the floor and the working volume.

TEST(Deprojection, PixelHeightAboveTheFloorDecidesGroundAgainstTheTolerance) {
  // H = 2.5 m, the floor reads 2500 mm everywhere. A pixel at 2486 mm is 14 mm above the floor,
  // under the 15 mm ground tolerance; one at 2484 mm is 16 mm up (kept as a point, then below the
  // 0.2 m fallback deck: removed as pallet). Heights do not depend on (u, v) for a camera
  // looking straight down. (The ground test comes first, so even the pixel at the image's edge,
  // X = -0.4475·2.486 = -1.11 m, outside the working volume, is ground; the kept one, at
  // X = 0.05·2.484 = 0.12 m, Y = 0.0475·2.484 = 0.12 m, is inside.)
  const DownCamera cam;
  Pipeline p = make_pipeline(geometry_of(cam.model()));
  Image img(cam.w, cam.h, 2500);
  img.at(10, 150) = 2486;
  img.at(110, 70) = 2484;
  const Measurement m = measure(p, img);
  EXPECT_EQ(label(p, 10, 150), PixelLabel::Ground);
  EXPECT_EQ(label(p, 110, 70), PixelLabel::Pallet);
  EXPECT_EQ(m.cameras[0].valid, cam.w * cam.h);
  EXPECT_EQ(m.cameras[0].ground, cam.w * cam.h - 1);
  EXPECT_EQ(m.cameras[0].pallet, 1);
  EXPECT_TRUE(m.reasons & kNoLoad) << reasons_text(m.reasons);
}

TEST(Deprojection, PixelPositionDecidesTheWorkingVolumeOnEverySide) {
  // Working volume x ∈ [-0.95, 0.95), y ∈ [-0.75, 0.75), z ∈ [0, 2). With f = 200, cx = 99.5,
  // cy = 79.5 (H = 2.5 m):
  //   u = 199: X = +0.4975·d → d 1900: 0.94525 (in),  d 1920: 0.95520 (out)
  //   u = 0:   X = -0.4975·d → d 1900: -0.94525 (in), d 1920: -0.95520 (out)
  //   v = 0:   Y = +0.3975·d → d 1880: 0.74730 (in),  d 1890: 0.75128 (out)
  //   v = 159: Y = -0.3975·d → d 1880: -0.74730 (in), d 1890: -0.75128 (out)
  //   centre:  Z = 2.5 - d   → d 510: 1.99 (in),       d 490: 2.01 (out)
  // The rows/columns near the centre put the other coordinates well inside.
  const DownCamera cam;
  Pipeline p = make_pipeline(geometry_of(cam.model()));
  Image img(cam.w, cam.h, 2500);
  struct Probe {
    int u, v;
    std::uint16_t d;
    bool inside;
  };
  const Probe probes[] = {{199, 78, 1900, true}, {199, 81, 1920, false}, {0, 78, 1900, true},   {0, 81, 1920, false},
                          {98, 0, 1880, true},   {101, 0, 1890, false},  {98, 159, 1880, true}, {101, 159, 1890, false},
                          {95, 79, 510, true},   {104, 79, 490, false}};
  for (const Probe& q : probes) img.at(q.u, q.v) = q.d;
  // Hand check of the expected coordinates (documents the arithmetic above).
  EXPECT_NEAR(cam.x_of(199, 1.900), 0.94525, 1e-9);
  EXPECT_NEAR(cam.y_of(0, 1.890), 0.751275, 1e-9);
  const Measurement m = measure(p, img);
  int outside = 0;
  for (const Probe& q : probes) {
    SCOPED_TRACE("pixel (" + std::to_string(q.u) + ", " + std::to_string(q.v) + ") depth " + std::to_string(q.d));
    if (q.inside) {
      EXPECT_TRUE(kept(label(p, q.u, q.v))) << static_cast<int>(label(p, q.u, q.v));
    } else {
      EXPECT_EQ(label(p, q.u, q.v), PixelLabel::Outside);
      ++outside;
    }
  }
  EXPECT_EQ(m.cameras[0].outside, outside);
  EXPECT_EQ(m.cameras[0].ground, cam.w * cam.h - 10);
}

TEST(Deprojection, FlatRectangleAtKnownDepthBecomesALoadOfTheHandComputedFootprint) {
  // 60 x 30 pixels at depth 1.5 m (1.0 m above the floor), the rest floor. One pixel spans
  // depth/f = 7.5 mm, so the pixels cover 60·7.5 = 450 mm along x and 30·7.5 = 225 mm along y.
  // Columns 110..169 and rows 25..54 are centred on u = 139.5, v = 39.5:
  // X = (139.5-99.5)/200·1.5 = +0.3, Y = -(39.5-79.5)/200·1.5 = +0.3.
  // The height map's rectangle goes through whole 5 mm cells, those whose centres the pixels'
  // footprints cover, and is then shrunk by one cell (half a cell per side, for the points of side
  // cameras that mark the cells they fall in): its sides are the pixels' cover less a cell, within
  // a cell. Height above the assumed deck: 1 - 0.144.
  const DownCamera cam;
  Pipeline p = make_pipeline(geometry_of(cam.model()));
  Image img(cam.w, cam.h, 2500);
  const int u0 = 110, nu = 60, v0 = 25, nv = 30;
  for (int v = v0; v < v0 + nv; ++v)
    for (int u = u0; u < u0 + nu; ++u) img.at(u, v) = 1500;
  const Measurement m = measure(p, img);
  const double pitch = 1.5 / cam.f, cell = p.config().heightmap_cell_m;

  EXPECT_EQ(m.load_points, nu * nv);
  EXPECT_EQ(m.cameras[0].load, nu * nv);
  EXPECT_EQ(m.cameras[0].ground, cam.w * cam.h - nu * nv);
  for (int v = 0; v < cam.h; ++v)
    for (int u = 0; u < cam.w; ++u) {
      const bool in = u >= u0 && u < u0 + nu && v >= v0 && v < v0 + nv;
      ASSERT_EQ(label(p, u, v), in ? PixelLabel::Load : PixelLabel::Ground) << "pixel (" << u << ", " << v << ")";
    }
  EXPECT_TRUE(m.reasons & kDeckAssumed);  // no side camera to see the pallet's edge
  EXPECT_FLOAT_EQ(m.deck_height_m, p.config().pallet_types[0].height_m);

  const MethodResult& hm = m.result(VolumeMethod::HeightMap);
  ASSERT_TRUE(hm.computed) << reasons_text(m.reasons);
  EXPECT_NEAR(hm.dims.length_m, nu * pitch - cell, cell + 1e-4);
  EXPECT_NEAR(hm.dims.width_m, nv * pitch - cell, cell + 1e-4);
  EXPECT_NEAR(hm.dims.center.x(), 0.3, cell / 2 + 1e-4);
  EXPECT_NEAR(hm.dims.center.y(), 0.3, cell / 2 + 1e-4);
  EXPECT_NEAR(axis_angle(hm.dims.yaw_rad), 0.0, 0.02) << "the long side runs along x (image u)";
  EXPECT_NEAR(hm.dims.height_m, 1.0 - p.config().pallet_types[0].height_m, 1e-4);
  // The height map itself: the cell holding (0.3, 0.3) is 1.0 m above the floor; (-0.3, -0.3) is empty.
  const auto map = p.height_map();
  const Eigen::Vector2f o = p.grid_origin();
  auto cell_at = [&](double x, double y) {
    return map.at(static_cast<int>((x - o.x()) / cell), static_cast<int>((y - o.y()) / cell));
  };
  EXPECT_NEAR(cell_at(0.3, 0.3), 1.0, 1e-4);
  EXPECT_TRUE(std::isnan(cell_at(-0.3, -0.3)));
  // Volume: the pixels' cover × the height, within one cell per side.
  const double above = 1.0 - p.config().pallet_types[0].height_m;
  const double a = nu * pitch * nv * pitch, perim = 2 * (nu + nv) * pitch;
  EXPECT_NEAR(hm.volume_m3, a * above, perim * cell * above);
}

// The first pass takes sixteen pixels at a time and the row's rest one by one; the
// structured-light compaction eight at a time, the ToF one pixel by pixel. Every pixel of images
// whose widths are not multiples of 16 or 8, with a no-depth stretch of 16 and more, floor,
// points under the deck, above it, and outside the working volume on every side, gets the label
// of its hand-computed point, for both kinds of camera.
TEST(Deprojection, EveryPixelOfOddSizedImagesGetsTheLabelOfItsHandComputedPoint) {
  struct Size {
    int w, h;
  };
  for (const Technology tech : {Technology::StructuredLight, Technology::TimeOfFlight})
    for (const Size size : {Size{37, 23}, Size{16, 5}, Size{5, 3}, Size{200, 11}}) {
      SCOPED_TRACE(std::string(tech == Technology::StructuredLight ? "structured light " : "ToF ") + std::to_string(size.w) +
                   "x" + std::to_string(size.h));
      DownCamera cam;
      cam.w = size.w, cam.h = size.h;
      cam.f = 10.37;  // wide: the sides reach beyond the working volume; no point falls on its faces
      PipelineConfig cfg;
      cfg.flying_pixel_jump_m = 0;  // no mixed-pixel test: labels follow from each pixel alone
      Pipeline p = make_pipeline(geometry_of(cam.model(tech)), cfg);
      Image img(cam.w, cam.h, 0);
      // Depths by a fixed pattern: none (a run of 19 per row), floor, 5 cm up (under the 0.2 m
      // fallback deck), 1 m up, 2.2 m up (above the working volume's 2 m top).
      const std::uint16_t kinds[] = {0, 2500, 2450, 1500, 300};
      for (int v = 0; v < cam.h; ++v)
        for (int u = 0; u < cam.w; ++u)
          img.at(u, v) = (u + 3 * v) % 29 >= 10 ? std::uint16_t{0} : kinds[static_cast<std::size_t>((u * 7 + v * 3) % 5)];
      const Measurement m = measure(p, img);
      const Box3& wv = cfg.working_volume;
      int valid = 0, ground = 0, outside = 0;
      for (int v = 0; v < cam.h; ++v)
        for (int u = 0; u < cam.w; ++u) {
          const std::uint16_t d = img.at(u, v);
          const double dm = d / 1000.0, x = cam.x_of(u, dm), y = cam.y_of(v, dm), z = cam.H - dm;
          const PixelLabel got = label(p, u, v);
          SCOPED_TRACE("pixel (" + std::to_string(u) + ", " + std::to_string(v) + ") depth " + std::to_string(d));
          if (d == 0) {
            ASSERT_EQ(got, PixelLabel::NoData);
            continue;
          }
          ++valid;
          if (z < cfg.ground_tolerance_m) {
            ASSERT_EQ(got, PixelLabel::Ground);
            ++ground;
          } else if (x < wv.min.x() || x >= wv.max.x() || y < wv.min.y() || y >= wv.max.y() || z >= wv.max.z()) {
            ASSERT_EQ(got, PixelLabel::Outside) << "at (" << x << ", " << y << ", " << z << ")";
            ++outside;
          } else if (z < m.deck_height_m + cfg.deck_margin_m) {
            ASSERT_EQ(got, PixelLabel::Pallet);  // under the deck cut
          } else {
            ASSERT_TRUE(got == PixelLabel::Load || got == PixelLabel::Clutter) << static_cast<int>(got);
          }
        }
      EXPECT_EQ(m.cameras[0].valid, valid);
      EXPECT_EQ(m.cameras[0].ground, ground);
      EXPECT_EQ(m.cameras[0].outside, outside);
      EXPECT_GT(valid - ground - outside, 0) << "the pattern must leave points in the working volume";
      EXPECT_GT(outside, 0) << "the pattern must reach beyond the working volume";
    }
}

// ---------------------------------------------------------------------------------------------
// Step 2 with a calibrated, tilted floor (§3.1).

TEST(GroundRemoval, TiltedCalibratedPlaneRemovesTheTiltedFloorAndKeepsTheBoxOnIt) {
  // The floor rises 3° towards +y and is 3 cm up at the origin: z = 0.03 + y·tan3°, i.e. the plane
  // n·p + d = 0 with n = (0, -sin3°, cos3°), d = -0.03·cos3°. The ray of pixel (u, v) is
  // r = (xn, -yn, -1) from c = (0, 0, H); it meets the plane offset by h (n·p + d = h) at depth
  //   t = ((H - 0.03)·cos3° - h) / (cos3° - yn·sin3°).
  // A box top 0.4 m above the plane fills pixels 80..119 x 60..99; everything else is floor.
  const double a = 3.0 * kPi / 180.0, z0 = 0.03;
  GroundPlane tilted;
  tilted.coeffs = Eigen::Vector4d(0.0, -std::sin(a), std::cos(a), -z0 * std::cos(a));
  const DownCamera cam;
  Image img(cam.w, cam.h, 0);
  int box = 0;
  for (int v = 0; v < cam.h; ++v)
    for (int u = 0; u < cam.w; ++u) {
      const double yn = (v - cam.cy()) / cam.f;
      const bool on_box = u >= 80 && u < 120 && v >= 60 && v < 100;
      box += on_box;
      const double hgt = on_box ? 0.4 : 0.0;
      const double t = ((cam.H - z0) * std::cos(a) - hgt) / (std::cos(a) - yn * std::sin(a));
      img.at(u, v) = static_cast<std::uint16_t>(std::lround(t * 1000.0));
    }
  const int floor = cam.w * cam.h - box;

  Pipeline p = make_pipeline(geometry_of(cam.model(), tilted));
  const Measurement m = measure(p, img);
  EXPECT_EQ(m.cameras[0].ground, floor);
  EXPECT_EQ(m.load_points, box);
  for (int v = 0; v < cam.h; ++v)
    for (int u = 0; u < cam.w; ++u) {
      const bool on_box = u >= 80 && u < 120 && v >= 60 && v < 100;
      ASSERT_EQ(label(p, u, v), on_box ? PixelLabel::Load : PixelLabel::Ground) << "pixel (" << u << ", " << v << ")";
    }
  const MethodResult& hm = m.result(VolumeMethod::HeightMap);
  ASSERT_TRUE(hm.computed);
  // Depth rounding to 1 mm moves a point by ≤ 0.5 mm along its ray.
  EXPECT_NEAR(hm.dims.height_m, 0.4 - p.config().pallet_types[0].height_m, 1e-3);

  // Control: with the level default plane the same floor spans heights -0.022..0.082 m, so a
  // large part of it is not ground. (Shows the tilt matters at this tolerance.)
  Pipeline level = make_pipeline(geometry_of(cam.model()));
  const Measurement ml = measure(level, img);
  EXPECT_LT(ml.cameras[0].ground, floor * 3 / 4);
}

// ---------------------------------------------------------------------------------------------
// Step 5: Euclidean clustering, the paper's rule (largest cluster is the load).

struct TwoBlobs {
  Image img;
  int big = 0, small = 0;
};

// Two square blobs 1.0 m above the floor (depth 1.5 m, 7.5 mm per pixel), rows 60..99 and 70..89.
// The big one (40 x 40 px) spans columns [u_big, u_big+40), the small one (20 x 20) starts `gap`
// empty columns after it; the nearest points are (gap + 1)·7.5 mm apart.
TwoBlobs two_blobs(const DownCamera& cam, int gap, bool big_first = true) {
  TwoBlobs b{Image(cam.w, cam.h, 2500)};
  const int u_first = 40, n_first = big_first ? 40 : 20;
  const int u_second = u_first + n_first + gap, n_second = big_first ? 20 : 40;
  auto fill = [&](int u0, int n, int v0) {
    for (int v = v0; v < v0 + n; ++v)
      for (int u = u0; u < u0 + n; ++u) b.img.at(u, v) = 1500;
  };
  fill(u_first, n_first, n_first == 40 ? 60 : 70);
  fill(u_second, n_second, n_second == 40 ? 60 : 70);
  b.big = 1600;
  b.small = 400;
  return b;
}

PipelineConfig paper_clustering() {
  PipelineConfig c;
  c.load_is_largest_cluster = true;  // §3.2: "only the one with the highest number of points"
  c.cluster_tolerance_m = 0.02f;
  c.min_cluster_points = 300;
  return c;
}

TEST(Clustering, BlobsFartherApartThanTwiceTheToleranceSplitAndTheLargerIsTheLoad) {
  // gap 7 → 8·7.5 = 60 mm between the nearest points, more than 2 x 20 mm: their 20 mm voxels can
  // never be neighbours.
  const DownCamera cam;
  for (bool big_first : {true, false}) {
    SCOPED_TRACE(big_first ? "big blob first" : "big blob second");
    Pipeline p = make_pipeline(geometry_of(cam.model()), paper_clustering());
    const TwoBlobs b = two_blobs(cam, 7, big_first);
    const Measurement m = measure(p, b.img);
    EXPECT_EQ(m.clusters, 2);
    EXPECT_EQ(m.load_points, b.big);
    EXPECT_EQ(m.cameras[0].load, b.big);
    EXPECT_EQ(m.cameras[0].clutter, b.small);
    const int big_u = big_first ? 60 : 40 + 20 + 7 + 20;  // a column inside the big blob
    const int small_u = big_first ? 40 + 40 + 7 + 10 : 50;
    EXPECT_EQ(label(p, big_u, 80), PixelLabel::Load);
    EXPECT_EQ(label(p, small_u, 80), PixelLabel::Clutter);
    EXPECT_FALSE(m.reasons & kAmbiguousLoad) << "400 points is far less than half of 1600";
    // The load's footprint is the big blob's: its 40 pixels cover 300 mm square, less the
    // rectangle's one cell (see the flat rectangle above), within a cell.
    const MethodResult& hm = m.result(VolumeMethod::HeightMap);
    ASSERT_TRUE(hm.computed);
    const float cell = p.config().heightmap_cell_m;
    EXPECT_NEAR(hm.dims.length_m, 40 * 0.0075 - cell, cell + 1e-4);
    EXPECT_NEAR(hm.dims.width_m, 40 * 0.0075 - cell, cell + 1e-4);
  }
}

TEST(Clustering, BlobsCloserThanTheToleranceMergeIntoOneLoad) {
  // gap 1 → 2·7.5 = 15 mm < 20 mm: the nearest points' voxels differ by at most one index.
  const DownCamera cam;
  Pipeline p = make_pipeline(geometry_of(cam.model()), paper_clustering());
  const TwoBlobs b = two_blobs(cam, 1);
  const Measurement m = measure(p, b.img);
  EXPECT_EQ(m.clusters, 1);
  EXPECT_EQ(m.load_points, b.big + b.small);
  EXPECT_EQ(m.cameras[0].clutter, 0);
  EXPECT_EQ(count_label(p, PixelLabel::Load), b.big + b.small);
}

// ---------------------------------------------------------------------------------------------
// measure()'s contract: bad input is a quality reason, never a crash.

TEST(MeasureContract, WrongFrameSizeOrCountSetsFrameMismatchAndMeasuresNothing) {
  const DownCamera cam;
  Pipeline p = make_pipeline(geometry_of(cam.model(Technology::TimeOfFlight, true)));
  Image good(cam.w, cam.h, 2500, true, 2000);
  for (int v = 60; v < 100; ++v)
    for (int u = 80; u < 120; ++u) good.at(u, v) = 1500;
  Image narrow(cam.w - 1, cam.h, 1500, true, 2000);
  Image short_img(cam.w, cam.h - 1, 1500, true, 2000);
  Image small_amp(cam.w, cam.h, 1500);
  small_amp.intensity.assign(static_cast<std::size_t>(cam.w / 2) * cam.h, 2000);

  auto expect_mismatch = [&](std::span<const FrameView> frames, const char* what) {
    SCOPED_TRACE(what);
    Measurement m;
    m.load_points = 12345;  // measure() must overwrite stale results
    p.measure(frames, kAllMethods, m);
    EXPECT_TRUE(m.reasons & kFrameMismatch) << reasons_text(m.reasons);
    EXPECT_FALSE(m.valid());
    EXPECT_EQ(m.load_points, 0);
    for (const MethodResult& r : m.methods) EXPECT_FALSE(r.computed);
  };
  const FrameView fn = narrow.view(), fs = short_img.view(), fg = good.view();
  expect_mismatch({&fn, 1}, "one column too few");
  expect_mismatch({&fs, 1}, "one row too few");
  FrameView amp = small_amp.view();
  amp.intensity = {small_amp.intensity.data(), cam.w / 2, cam.h, cam.w / 2};
  expect_mismatch({&amp, 1}, "intensity image of another size");
  FrameView null_depth = fg;
  null_depth.depth.data = nullptr;
  expect_mismatch({&null_depth, 1}, "no depth buffer");
  const FrameView two[] = {fg, fg};
  expect_mismatch(two, "two frames for one camera");
  expect_mismatch({}, "no frames");

  // The pipeline is unharmed: the right frame afterwards measures the 40 x 40 px box.
  Measurement m;
  p.measure({&fg, 1}, kAllMethods, m);
  EXPECT_FALSE(m.reasons & kFrameMismatch);
  EXPECT_EQ(m.load_points, 1600);
}

TEST(MeasureContract, NoDepthAtAllGivesNoLoadAndCameraNoData) {
  const Arch arch = paper_arch();
  ArchGeometry g;
  for (const auto& c : arch.cameras) g.cameras[static_cast<std::size_t>(g.camera_count++)] = c.model;
  PipelineConfig cfg;
  cfg.working_volume = arch.working_volume;
  Pipeline p = make_pipeline(g, cfg);
  std::vector<Image> images;
  for (int i = 0; i < g.camera_count; ++i) {
    const Intrinsics& k = g.cameras[static_cast<std::size_t>(i)].intrinsics;
    images.emplace_back(k.width, k.height, 0, g.cameras[static_cast<std::size_t>(i)].has_intensity, 0);
  }
  std::vector<FrameView> frames;
  for (const Image& im : images) frames.push_back(im.view());
  Measurement m;
  p.measure(frames, kAllMethods, m);
  EXPECT_TRUE(m.reasons & kNoLoad) << reasons_text(m.reasons);
  EXPECT_TRUE(m.reasons & kCameraNoData) << reasons_text(m.reasons);
  EXPECT_FALSE(m.reasons & kFrameMismatch);
  EXPECT_FALSE(m.valid());
  EXPECT_EQ(m.camera_count, 3);
  EXPECT_EQ(m.load_points, 0);
  for (int i = 0; i < 3; ++i) EXPECT_EQ(m.cameras[static_cast<std::size_t>(i)].valid, 0);
  for (const MethodResult& r : m.methods) EXPECT_FALSE(r.computed);
}

TEST(MeasureContract, OneBlindCameraAmongSeeingOnesSetsCameraNoData) {
  // Fewer than 1 % valid pixels in any one camera is "no data" even if another sees the load.
  const DownCamera cam;
  ArchGeometry g = geometry_of(cam.model());
  g.cameras[1] = cam.model();
  g.cameras[1].name = "blind";
  g.camera_count = 2;
  Pipeline p = make_pipeline(g);
  Image seeing(cam.w, cam.h, 2500), blind(cam.w, cam.h, 0);
  for (int i = 0; i < cam.w * cam.h / 100 - 1; ++i) blind.depth[static_cast<std::size_t>(i)] = 2500;  // 1 % minus one
  const FrameView frames[] = {seeing.view(), blind.view()};
  Measurement m;
  p.measure(frames, kAllMethods, m);
  EXPECT_TRUE(m.reasons & kCameraNoData);
  blind.depth[static_cast<std::size_t>(cam.w * cam.h / 100)] = 2500;  // exactly 1 %
  p.measure(frames, kAllMethods, m);
  EXPECT_FALSE(m.reasons & kCameraNoData) << reasons_text(m.reasons);
}

// ---------------------------------------------------------------------------------------------
// Step 4: reflection filter (§3.3, Algorithm 1) on a ToF-only geometry.
//
// The SR4000 model: 176 x 144, f = 220, 2.5 m up. The pallet's deck (black plastic, amplitude 300
// counts, under the 800 intensity threshold) is 0.194 m up (depth 2306 mm) over pixels 31..144 x
// 34..109 (≈ 1.2 x 0.8 m at 2.306 m / 220 = 10.5 mm per pixel). The floor reads 2500 mm, 1500
// counts. The filter's inputs are the paper's: the intensity filter, no height filter on this
// camera (deck_filter off: §3.2 gives the height filter only to the camera with neither colour
// nor intensity), no side cameras.
struct PalletView {
  DownCamera cam{2.5, 176, 144, 220.0};
  Image img{176, 144, 2500, true, 1500};
  static constexpr int u0 = 31, u1 = 145, v0 = 34, v1 = 110;
  PalletView() {
    for (int v = v0; v < v1; ++v)
      for (int u = u0; u < u1; ++u) img.at(u, v) = cam.depth_mm(0.194), img.amp(u, v) = 300;
  }
  // A disk of radius r px at (cu, cv) at height z with amplitude a; returns its pixel count.
  int disk(double cu, double cv, double r, double z, std::uint16_t a) {
    int n = 0;
    for (int v = 0; v < cam.h; ++v)
      for (int u = 0; u < cam.w; ++u)
        if ((u - cu) * (u - cu) + (v - cv) * (v - cv) <= r * r) img.at(u, v) = cam.depth_mm(z), img.amp(u, v) = a, ++n;
    return n;
  }
  bool in_disk(int u, int v, double cu, double cv, double r) const { return (u - cu) * (u - cu) + (v - cv) * (v - cv) <= r * r; }
};

PipelineConfig reflection_config(bool on) {
  PipelineConfig c;
  c.deck_filter = false;
  c.reflection_filter = on;
  c.intensity_min = 800;        // pallet: amplitude below this
  c.reflection_closing_px = 8;  // closes a hole of radius ≤ 8·√2 px (Chebyshev dilation)
  c.reflection_centre_fraction = 0.45f;
  c.reflection_height_m = 0.06f;
  return c;
}

TEST(ReflectionFilter, CentralHighlightAtPalletHeightIsLabelledReflection) {
  // A 6 px disk at the image centre reads 5000 counts at the deck's own height: the specular
  // highlight of Fig. 15. It is a hole in the dark pallet (closed by the 8 px closing), at the
  // centre, and no higher than the pallet: Algorithm 1 removes exactly those pixels.
  PalletView s;
  const double cu = s.cam.cx(), cv = s.cam.cy();
  const int n = s.disk(cu, cv, 6.0, 0.194, 5000);
  Pipeline p = make_pipeline(geometry_of(s.cam.model(Technology::TimeOfFlight, true)), reflection_config(true));
  const Measurement m = measure(p, s.img);
  EXPECT_EQ(m.cameras[0].reflection, n);
  EXPECT_EQ(count_label(p, PixelLabel::Reflection), n);
  for (int v = 0; v < s.cam.h; ++v)
    for (int u = 0; u < s.cam.w; ++u)
      if (s.in_disk(u, v, cu, cv, 6.0)) {
        ASSERT_EQ(label(p, u, v), PixelLabel::Reflection) << u << ", " << v;
      }
  EXPECT_EQ(count_label(p, PixelLabel::Pallet), (PalletView::u1 - PalletView::u0) * (PalletView::v1 - PalletView::v0) - n);
  EXPECT_TRUE(m.reasons & kNoLoad) << "the reflection must not be measured as a load";
}

TEST(ReflectionFilter, WithTheFilterOffTheHighlightIsKeptAsLoad) {
  PalletView s;
  const double cu = s.cam.cx(), cv = s.cam.cy();
  const int n = s.disk(cu, cv, 6.0, 0.194, 5000);
  Pipeline p = make_pipeline(geometry_of(s.cam.model(Technology::TimeOfFlight, true)), reflection_config(false));
  const Measurement m = measure(p, s.img);
  EXPECT_EQ(m.cameras[0].reflection, 0);
  EXPECT_EQ(count_label(p, PixelLabel::Reflection), 0);
  EXPECT_EQ(m.load_points, n);
  for (int v = 0; v < s.cam.h; ++v)
    for (int u = 0; u < s.cam.w; ++u)
      if (s.in_disk(u, v, cu, cv, 6.0)) {
        ASSERT_EQ(label(p, u, v), PixelLabel::Load) << u << ", " << v;
      }
}

TEST(ReflectionFilter, BrightPatchWellAboveThePalletIsNotAReflection) {
  // Same place and brightness, but a box top 0.5 m up (0.31 m above the deck, over the 0.06 m
  // step 4 allows): merchandise, not a reflection.
  PalletView s;
  const int n = s.disk(s.cam.cx(), s.cam.cy(), 6.0, 0.5, 5000);
  Pipeline p = make_pipeline(geometry_of(s.cam.model(Technology::TimeOfFlight, true)), reflection_config(true));
  const Measurement m = measure(p, s.img);
  EXPECT_EQ(m.cameras[0].reflection, 0);
  EXPECT_EQ(m.load_points, n);
}

TEST(ReflectionFilter, HighlightFarFromTheImageCentreIsNotAReflection) {
  // A 4 px disk centred 58.5 px from the image centre (its nearest pixel 54.5 px), beyond
  // 0.45 x the half-diagonal sqrt(87.5² + 71.5²) = 50.9 px, still inside the pallet region and
  // its closing: step 4 keeps only the centred candidates.
  PalletView s;
  const int n = s.disk(s.cam.cx() + 49, s.cam.cy() + 32, 4.0, 0.194, 5000);
  Pipeline p = make_pipeline(geometry_of(s.cam.model(Technology::TimeOfFlight, true)), reflection_config(true));
  const Measurement m = measure(p, s.img);
  EXPECT_EQ(m.cameras[0].reflection, 0);
  EXPECT_EQ(m.load_points, n);
}

// ---------------------------------------------------------------------------------------------
// Step 6: the three volume methods on noise-free boxes seen by the paper's arch.
//
// Scenes: a black plastic pallet lifted 0.05 m (deck at 0.194 m) carrying
//   single:    one 0.6 x 0.4 x 0.4 m box;
//   staircase: three 0.3 x 0.4 m boxes side by side along x, 0.5, 0.35 and 0.2 m tall (Fig. 17's
//              case: Algorithm 3 integrates it plane by plane).
// Both are shifted by (13, -7) mm so no face lies on a grid line (which is the typical case).
// SensorEffects::none(): no noise, no dropouts. The pipeline runs with its defaults except
// edge_lost_pixels = 0 (edge_dropout is off, so a silhouette loses no rows) and the arch's working
// volume.
//
// Quantisation bounds. Let E = Σ over the footprint's edges of (edge length · load height
// there) — for the single box 2·0.6·0.4 + 2·0.4·0.4 = 0.8 m²; for the staircase 2·0.3·(0.5 + 0.35 +
// 0.2) + 0.4·0.5 + 0.4·0.2 + 2·0.4·0.15 (the two steps) = 1.03 m². Moving every edge by δ changes
// the volume by at most δ·E (plus δ²-terms at the corners). A = footprint area, H = height.
//   Height map (cell c = 5 mm): each side within one cell → |ΔL|, |ΔW| ≤ 2c; the deck is measured
//     (±3 mm on noise-free edges) and flat tops are exact → |ΔH| ≤ 3 mm;
//     |ΔV| ≤ c·E + A·3 mm.       single: 4.17 % + 0.75 % = 4.9 %; staircase: 4.1 % + 0.9 % = 5.0 %.
//   Voxel (column cs = 10 mm): a column counts when any load point lies in it, and the points lie
//     on the faces, so each side grows by [0, cs): L ≤ L_meas ≤ L + 2cs; top centroids are exact and
//     MinDist is the face of the pallet (Algorithm 2; ±3 mm) →
//     -A·3 mm ≤ ΔV ≤ cs·E + 4cs²·H + A·3 mm.   single: [-0.75 %, +9.25 %].
//   Planes (image pixel cp = 5 mm; the top camera samples a plane at z every s = (2.5 - z)/fx_top,
//     8.2..9.5 mm here): a sample stands for a pitch-wide footprint around it. Inwards, an edge
//     moves by less than s (the last sample lies within s of the face); outwards by at most the
//     sample's half footprint (≤ s) plus its pixel (cp) → L - 2s ≤ L_meas ≤ L + 2(s + cp). Plane
//     heights are 2 mm-histogram means (±1 mm) and MinDist the deck (±3 mm) → |ΔH| ≤ 4 mm;
//     -s·E - A·4 mm ≤ ΔV ≤ (s + cp)·E + 4(s + cp)²·H + A·4 mm.   single: [-8.2 %, +12.7 %].

struct SceneRun {
  sim::Scene scene;
  Measurement m;
};

SceneRun run_scene(const std::string& boxes) {
  const std::string json = R"({"format": "palvol-scene/1", "name": "unit",
      "pallet": {"type": "plastic", "center": [0, 0], "lift_m": 0.05}, "boxes": [)" +
                           boxes + "]}";
  auto scene = sim::parse_scene(json, "inline");
  if (!scene) {
    ADD_FAILURE() << scene.error().message;
    return {};
  }
  Arch arch = paper_arch();
  arch.effects = SensorEffects::none();
  const Capture cap = sim::simulate(arch, *scene, 1);
  auto g = cap.geometry();
  if (!g) {
    ADD_FAILURE() << g.error().message;
    return {};
  }
  PipelineConfig cfg;
  cfg.working_volume = arch.working_volume;
  cfg.edge_lost_pixels = 0.0f;
  Pipeline p = make_pipeline(*g, cfg);
  std::vector<FrameView> frames;
  for (const auto& c : cap.cameras) frames.push_back(c.view());
  SceneRun r{*scene, {}};
  p.measure(frames, kAllMethods, r.m);
  return r;
}

class VolumeMethods : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    single_ = new SceneRun(run_scene(R"({"at": [0.013, -0.007, 0], "size": [0.6, 0.4, 0.4]})"));
    stairs_ = new SceneRun(run_scene(R"({"at": [-0.287, -0.007, 0], "size": [0.3, 0.4, 0.5]},
                                   {"at": [0.013, -0.007, 0], "size": [0.3, 0.4, 0.35]},
                                   {"at": [0.313, -0.007, 0], "size": [0.3, 0.4, 0.2]})"));
  }
  static void TearDownTestSuite() {
    delete single_;
    delete stairs_;
    single_ = stairs_ = nullptr;
  }
  static const SceneRun& single() { return *single_; }
  static const SceneRun& stairs() { return *stairs_; }

  static void print(const char* what, const SceneRun& r, VolumeMethod method) {
    const MethodResult& x = r.m.result(method);
    const Truth& t = r.scene.truth;
    std::printf("[ measured ] %s %-9s V %.6f m³ (truth %.6f, %+.2f %%)  L %.1f (%.1f)  W %.1f (%.1f)  H %.1f (%.1f) mm\n", what,
                method_name(method), x.volume_m3, t.volume_m3, 100.0 * (x.volume_m3 / t.volume_m3 - 1.0), x.dims.length_m * 1e3,
                t.length_mm, x.dims.width_m * 1e3, t.width_mm, x.dims.height_m * 1e3, t.height_mm);
  }

  static void expect_sane(const SceneRun& r) {
    EXPECT_TRUE(r.m.valid()) << reasons_text(r.m.reasons);
    EXPECT_TRUE(r.m.deck_estimated()) << reasons_text(r.m.reasons);
    EXPECT_EQ(r.m.clusters, 1);
  }

  static SceneRun* single_;
  static SceneRun* stairs_;
};
SceneRun* VolumeMethods::single_ = nullptr;
SceneRun* VolumeMethods::stairs_ = nullptr;

constexpr double kSingleE = 2 * 0.6 * 0.4 + 2 * 0.4 * 0.4;                                          // m²
constexpr double kStairsE = 2 * 0.3 * (0.5 + 0.35 + 0.2) + 0.4 * 0.5 + 0.4 * 0.2 + 2 * 0.4 * 0.15;  // m²
constexpr double kMm = 1e-3;

TEST_F(VolumeMethods, SegmentationOfNoiseFreeBoxesFindsOneValidLoadAndTheDeck) {
  for (const SceneRun* r : {&single(), &stairs()}) {
    expect_sane(*r);
    // The deck from the side cameras' view of the pallet's bottom edge (5 mm bins, then the
    // median of the columns): within 3 mm of the scene's 0.194 m.
    EXPECT_NEAR(r->m.deck_height_m, r->scene.deck_height_m, 3 * kMm);
  }
}

TEST_F(VolumeMethods, HeightMapSingleBoxWithinOneCellPerSide) {
  const SceneRun& r = single();
  print("single", r, VolumeMethod::HeightMap);
  const MethodResult& x = r.m.result(VolumeMethod::HeightMap);
  ASSERT_TRUE(x.computed);
  const double c = 0.005, A = 0.6 * 0.4, V = r.scene.truth.volume_m3;
  EXPECT_NEAR(x.dims.length_m, 0.6, 2 * c + 0.5 * kMm);
  EXPECT_NEAR(x.dims.width_m, 0.4, 2 * c + 0.5 * kMm);
  EXPECT_NEAR(x.dims.height_m, 0.4, 3 * kMm);
  EXPECT_NEAR(axis_angle(x.dims.yaw_rad), 0.0, 0.01);
  EXPECT_NEAR(x.volume_m3, V, c * kSingleE + A * 3 * kMm);
}

TEST_F(VolumeMethods, HeightMapStaircaseWithinOneCellPerSide) {
  const SceneRun& r = stairs();
  print("staircase", r, VolumeMethod::HeightMap);
  const MethodResult& x = r.m.result(VolumeMethod::HeightMap);
  ASSERT_TRUE(x.computed);
  const double c = 0.005, A = 0.9 * 0.4, V = r.scene.truth.volume_m3;
  EXPECT_NEAR(x.dims.length_m, 0.9, 2 * c + 0.5 * kMm);
  EXPECT_NEAR(x.dims.width_m, 0.4, 2 * c + 0.5 * kMm);
  // (Region growing once chained the 0.5 m and 0.35 m tops through the step's cells into one
  // surface of median height: H 457 mm, V +7.5 %.)
  EXPECT_NEAR(x.dims.height_m, 0.5, 3 * kMm);
  EXPECT_NEAR(x.volume_m3, V, c * kStairsE + A * 3 * kMm);
}

// The voxel and planes methods integrate down to MinDist, which Algorithms 2 and 3 define as the
// lowest point of the load, "which corresponds with the face of the pallet where the load is
// stacked": their heights are checked against the deck. (The lowest *surviving* load point lies
// deck + deck_margin_m + 3σz ≈ 25 mm higher, which the deck filter cut away.)

TEST_F(VolumeMethods, VoxelFootprintOfSingleBoxGrowsByAtMostOneColumnPerSide) {
  const SceneRun& r = single();
  print("single", r, VolumeMethod::Voxel);
  const MethodResult& x = r.m.result(VolumeMethod::Voxel);
  ASSERT_TRUE(x.computed);
  const double cs = 0.01;
  EXPECT_GE(x.dims.length_m, 0.6 - 0.5 * kMm);
  EXPECT_LE(x.dims.length_m, 0.6 + 2 * cs + 0.5 * kMm);
  EXPECT_GE(x.dims.width_m, 0.4 - 0.5 * kMm);
  EXPECT_LE(x.dims.width_m, 0.4 + 2 * cs + 0.5 * kMm);
}

TEST_F(VolumeMethods, VoxelHeightAndVolumeOfSingleBoxWithinColumnBound) {
  const SceneRun& r = single();
  const MethodResult& x = r.m.result(VolumeMethod::Voxel);
  ASSERT_TRUE(x.computed);
  const double cs = 0.01, A = 0.24, H = 0.4, V = r.scene.truth.volume_m3;
  EXPECT_NEAR(x.dims.height_m, H, 3 * kMm);
  EXPECT_GE(x.volume_m3, V - A * 3 * kMm);
  EXPECT_LE(x.volume_m3, V + cs * kSingleE + 4 * cs * cs * H + A * 3 * kMm);
}

TEST_F(VolumeMethods, VoxelStaircaseWithinColumnBound) {
  const SceneRun& r = stairs();
  print("staircase", r, VolumeMethod::Voxel);
  const MethodResult& x = r.m.result(VolumeMethod::Voxel);
  ASSERT_TRUE(x.computed);
  const double cs = 0.01, A = 0.36, H = 0.5, V = r.scene.truth.volume_m3;
  EXPECT_GE(x.dims.length_m, 0.9 - 0.5 * kMm);
  EXPECT_LE(x.dims.length_m, 0.9 + 2 * cs + 0.5 * kMm);
  EXPECT_GE(x.dims.width_m, 0.4 - 0.5 * kMm);
  EXPECT_LE(x.dims.width_m, 0.4 + 2 * cs + 0.5 * kMm);
  EXPECT_NEAR(x.dims.height_m, H, 3 * kMm);
  EXPECT_GE(x.volume_m3, V - A * 3 * kMm);
  EXPECT_LE(x.volume_m3, V + cs * kStairsE + 4 * cs * cs * H + A * 3 * kMm);
}

// Top camera sample pitch at height z: (2.5 - z) / fx with fx = 88 / tan(21.8°) ≈ 220.
double top_pitch(double z) { return (2.5 - z) / (88.0 / std::tan(43.6 / 2 * kPi / 180.0)); }

TEST_F(VolumeMethods, PlanesFootprintOfSingleBoxWithinTheTopCameraPitch) {
  const SceneRun& r = single();
  print("single", r, VolumeMethod::Planes);
  const MethodResult& x = r.m.result(VolumeMethod::Planes);
  ASSERT_TRUE(x.computed);
  const double cp = 0.005, s = top_pitch(0.594);  // 8.7 mm at the box top
  EXPECT_GE(x.dims.length_m, 0.6 - 2 * s);
  EXPECT_LE(x.dims.length_m, 0.6 + 2 * (s + cp));
  EXPECT_GE(x.dims.width_m, 0.4 - 2 * s);
  EXPECT_LE(x.dims.width_m, 0.4 + 2 * (s + cp));
  // One plane: V = A_meas · H_meas, so V / H_meas is the measured area, whatever MinDist is.
  const double area = x.volume_m3 / x.dims.height_m, P = 2.0;
  EXPECT_GE(area, 0.24 - s * P);
  EXPECT_LE(area, 0.24 + (s + cp) * P + 4 * (s + cp) * (s + cp));
}

TEST_F(VolumeMethods, PlanesHeightAndVolumeOfSingleBoxWithinPitchBound) {
  const SceneRun& r = single();
  const MethodResult& x = r.m.result(VolumeMethod::Planes);
  ASSERT_TRUE(x.computed);
  const double cp = 0.005, s = top_pitch(0.594), A = 0.24, H = 0.4, V = r.scene.truth.volume_m3;
  EXPECT_NEAR(x.dims.height_m, H, 4 * kMm);
  EXPECT_GE(x.volume_m3, V - s * kSingleE - A * 4 * kMm);
  EXPECT_LE(x.volume_m3, V + (s + cp) * kSingleE + 4 * (s + cp) * (s + cp) * H + A * 4 * kMm);
}

TEST_F(VolumeMethods, PlanesStaircaseWithinPitchBound) {
  const SceneRun& r = stairs();
  print("staircase", r, VolumeMethod::Planes);
  const MethodResult& x = r.m.result(VolumeMethod::Planes);
  ASSERT_TRUE(x.computed);
  const double cp = 0.005, s = top_pitch(0.394), A = 0.36, H = 0.5, V = r.scene.truth.volume_m3;  // s: lowest plane, largest
  // The last (lowest) plane holds every plane's points projected onto it: the whole footprint.
  EXPECT_GE(x.dims.length_m, 0.9 - 2 * s);
  EXPECT_LE(x.dims.length_m, 0.9 + 2 * (s + cp));
  EXPECT_GE(x.dims.width_m, 0.4 - 2 * s);
  EXPECT_LE(x.dims.width_m, 0.4 + 2 * (s + cp));
  EXPECT_NEAR(x.dims.height_m, H, 4 * kMm);
  EXPECT_GE(x.volume_m3, V - s * kStairsE - A * 4 * kMm);
  EXPECT_LE(x.volume_m3, V + (s + cp) * kStairsE + 4 * (s + cp) * (s + cp) * H + A * 4 * kMm);
}

// The clustering's books are fixed at create(): a load that needs more occupied voxels than
// max_voxels is flagged (and not trusted), never written past the end.
TEST(MeasureContract, MoreOccupiedVoxelsThanTheLimitIsFlaggedNotOverrun) {
  const std::string json = R"({"format": "palvol-scene/1", "name": "unit",
      "pallet": {"type": "plastic", "center": [0, 0], "lift_m": 0.05},
      "boxes": [{"size": [0.8, 0.6, 0.5], "at": [0, 0, 0]}]})";
  auto scene = sim::parse_scene(json, "inline");
  ASSERT_TRUE(scene) << scene.error().message;
  Arch arch = paper_arch();
  arch.effects = SensorEffects::none();
  const Capture cap = sim::simulate(arch, *scene, 1);
  auto g = cap.geometry();
  ASSERT_TRUE(g);
  std::vector<FrameView> frames;
  for (const auto& c : cap.cameras) frames.push_back(c.view());
  PipelineConfig cfg;
  cfg.working_volume = arch.working_volume;
  // Surfaces of a 0.8 x 0.6 x 0.5 m box and its pallet in 2 cm voxels: well over 1024.
  Measurement roomy, tight;
  make_pipeline(*g, cfg).measure(frames, kAllMethods, roomy);
  EXPECT_FALSE(roomy.reasons & kTooManyVoxels);
  EXPECT_TRUE(roomy.valid());
  cfg.max_voxels = 1024;
  make_pipeline(*g, cfg).measure(frames, kAllMethods, tight);
  EXPECT_TRUE(tight.reasons & kTooManyVoxels);
  EXPECT_FALSE(tight.valid());
  EXPECT_LT(tight.load_points, roomy.load_points);
  cfg.max_voxels = 1000;
  EXPECT_FALSE(Pipeline::create(*g, cfg));
}

}  // namespace
}  // namespace palvol
