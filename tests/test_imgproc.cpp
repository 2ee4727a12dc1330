// Unit tests for palvol::imgproc (paper §5.2). OpenCV is the independent oracle: every function is
// compared with the OpenCV routine it replaces, plus hand-computed cases whose answer is known
// without running any code.
#include "palvol/pipeline/imgproc.hpp"

#include <gtest/gtest.h>
#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <map>
#include <numbers>
#include <random>
#include <string>
#include <vector>

namespace palvol::imgproc {
namespace {

constexpr float kPi = std::numbers::pi_v<float>;

Mask view(cv::Mat& m) { return Mask{m.ptr<std::uint8_t>(), m.cols, m.rows, static_cast<int>(m.step1())}; }
ConstMask cview(const cv::Mat& m) { return ConstMask{m.ptr<std::uint8_t>(), m.cols, m.rows, static_cast<int>(m.step1())}; }

// A 0/1 mask with foreground probability `density`, optionally smoothed into blobs so the
// morphology sees realistic shapes and not only salt-and-pepper noise.
cv::Mat random_mask(int w, int h, double density, std::mt19937& rng, bool blobs = false) {
  cv::Mat m(h, w, CV_8UC1);
  std::bernoulli_distribution fg(density);
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x) m.at<std::uint8_t>(y, x) = fg(rng) ? 1 : 0;
  if (blobs) {
    cv::Mat f;
    m.convertTo(f, CV_32F);
    cv::blur(f, f, cv::Size(5, 5));
    m = f > 0.5;
    m /= 255;
  }
  return m;
}

cv::Mat rect_kernel(int radius) { return cv::getStructuringElement(cv::MORPH_RECT, cv::Size(2 * radius + 1, 2 * radius + 1)); }

// Exact pixel comparison with a message naming the first differing pixel.
::testing::AssertionResult same_pixels(const cv::Mat& a, const cv::Mat& b) {
  if (a.size() != b.size()) return ::testing::AssertionFailure() << "sizes differ";
  for (int y = 0; y < a.rows; ++y)
    for (int x = 0; x < a.cols; ++x)
      if (a.at<std::uint8_t>(y, x) != b.at<std::uint8_t>(y, x))
        return ::testing::AssertionFailure() << "pixel (" << x << ", " << y << "): " << int{a.at<std::uint8_t>(y, x)} << " vs "
                                             << int{b.at<std::uint8_t>(y, x)};
  return ::testing::AssertionSuccess();
}

struct Size2 {
  int w, h;
};
// Degenerate strips, odd sizes, and one wider than the 256-column block of the vertical pass.
const std::vector<Size2> kSizes = {{1, 1}, {1, 17}, {23, 1}, {7, 5}, {64, 48}, {123, 77}, {300, 41}};
const std::vector<int> kRadii = {0, 1, 2, 3, 5, 9, 40};

enum class Op { Dilate, Erode, Close };

cv::Mat run_ours(Op op, const cv::Mat& src, int radius) {
  cv::Mat dst(src.size(), CV_8UC1, cv::Scalar(77));
  cv::Mat scratch(src.size(), CV_8UC1, cv::Scalar(99));
  switch (op) {
    case Op::Dilate: dilate(cview(src), view(dst), radius, view(scratch)); break;
    case Op::Erode: erode(cview(src), view(dst), radius, view(scratch)); break;
    case Op::Close: close(cview(src), view(dst), radius, view(scratch)); break;
  }
  return dst;
}

cv::Mat run_opencv(Op op, const cv::Mat& src, int radius) {
  cv::Mat dst;
  // Default anchor, one iteration, BORDER_CONSTANT with morphologyDefaultBorderValue: the border
  // behaviour the header promises to match.
  switch (op) {
    case Op::Dilate: cv::dilate(src, dst, rect_kernel(radius)); break;
    case Op::Erode: cv::erode(src, dst, rect_kernel(radius)); break;
    case Op::Close: cv::morphologyEx(src, dst, cv::MORPH_CLOSE, rect_kernel(radius)); break;
  }
  return dst;
}

void check_against_opencv(Op op) {
  std::mt19937 rng(1234);
  for (const Size2 s : kSizes)
    for (const int r : kRadii)
      for (const double density : {0.05, 0.5, 0.95})
        for (const bool blobs : {false, true}) {
          const cv::Mat src = random_mask(s.w, s.h, density, rng, blobs);
          SCOPED_TRACE(::testing::Message() << s.w << "x" << s.h << " r=" << r << " density=" << density << " blobs=" << blobs);
          EXPECT_TRUE(same_pixels(run_ours(op, src, r), run_opencv(op, src, r)));
        }
}

TEST(Morphology, DilateMatchesOpenCvOnRandomMasks) { check_against_opencv(Op::Dilate); }
TEST(Morphology, ErodeMatchesOpenCvOnRandomMasks) { check_against_opencv(Op::Erode); }
TEST(Morphology, CloseMatchesOpenCvMorphologyExOnRandomMasks) { check_against_opencv(Op::Close); }

TEST(Morphology, BorderIsBackgroundForDilateAndForegroundForErode) {
  // An all-foreground image survives erosion (outside counts as foreground) and an
  // all-background one stays empty under dilation (outside counts as background).
  cv::Mat full(9, 11, CV_8UC1, cv::Scalar(1));
  cv::Mat empty(9, 11, CV_8UC1, cv::Scalar(0));
  EXPECT_EQ(cv::countNonZero(run_ours(Op::Erode, full, 3)), 9 * 11);
  EXPECT_EQ(cv::countNonZero(run_ours(Op::Dilate, empty, 3)), 0);
  // A corner pixel dilates into a (r+1)x(r+1) square, clipped by the image.
  cv::Mat corner = empty.clone();
  corner.at<std::uint8_t>(0, 0) = 1;
  EXPECT_EQ(cv::countNonZero(run_ours(Op::Dilate, corner, 2)), 3 * 3);
}

TEST(Morphology, NonBinaryInputGivesZeroOneOutputMatchingOpenCvSupport) {
  // Any non-zero value is foreground; the output is 0/1 whatever the input values were.
  std::mt19937 rng(7);
  cv::Mat src = random_mask(40, 30, 0.3, rng) * 200;
  for (const Op op : {Op::Dilate, Op::Erode, Op::Close}) {
    const cv::Mat ours = run_ours(op, src, 2);
    cv::Mat expected = run_opencv(op, src, 2) != 0;
    expected /= 255;
    EXPECT_TRUE(same_pixels(ours, expected));
  }
}

TEST(Morphology, InPlaceAndStridedViewsMatchOpenCv) {
  // Views into larger images (stride != width), dst aliasing src, and a scratch larger than src.
  std::mt19937 rng(99);
  for (const int r : {1, 4}) {
    cv::Mat big = random_mask(90, 70, 0.4, rng, true);
    const cv::Rect roi(13, 7, 51, 44);
    const cv::Mat expected_dilate = run_opencv(Op::Dilate, big(roi).clone(), r);
    const cv::Mat expected_close = run_opencv(Op::Close, big(roi).clone(), r);
    cv::Mat scratch(100, 100, CV_8UC1);

    cv::Mat a = big.clone();
    cv::Mat sub = a(roi);
    dilate(cview(sub), view(sub), r, view(scratch));
    EXPECT_TRUE(same_pixels(sub, expected_dilate)) << "dilate in place, r=" << r;

    cv::Mat b = big.clone();
    cv::Mat sub_b = b(roi);
    close(cview(sub_b), view(sub_b), r, view(scratch));
    EXPECT_TRUE(same_pixels(sub_b, expected_close)) << "close in place, r=" << r;
    // Pixels outside the view are untouched.
    cv::Mat outside_a = a.clone(), outside_big = big.clone();
    outside_a(roi).setTo(0);
    outside_big(roi).setTo(0);
    EXPECT_TRUE(same_pixels(outside_a, outside_big));
  }
}

TEST(GreenArea, EqualsCountNonZeroOnRandomMasks) {
  std::mt19937 rng(5);
  for (const Size2 s : kSizes)
    for (const double density : {0.0, 0.1, 0.5, 0.9, 1.0})
      for (const bool blobs : {false, true}) {
        const cv::Mat m = random_mask(s.w, s.h, density, rng, blobs);
        EXPECT_EQ(green_area(cview(m)), cv::countNonZero(m)) << s.w << "x" << s.h << " " << density;
      }
}

TEST(GreenArea, EqualsCountNonZeroOnRasterisedShapes) {
  cv::Mat m(200, 260, CV_8UC1, cv::Scalar(0));
  cv::circle(m, cv::Point(70, 80), 45, cv::Scalar(1), cv::FILLED);
  const std::vector<cv::Point> tri = {{150, 20}, {250, 60}, {180, 190}};
  cv::fillPoly(m, std::vector<std::vector<cv::Point>>{tri}, cv::Scalar(1));
  cv::rectangle(m, cv::Rect(10, 150, 100, 40), cv::Scalar(1), cv::FILLED);
  cv::circle(m, cv::Point(60, 170), 12, cv::Scalar(0), cv::FILLED);     // a hole
  cv::rectangle(m, cv::Rect(0, 0, 260, 3), cv::Scalar(1), cv::FILLED);  // touches the borders
  cv::rectangle(m, cv::Rect(255, 0, 5, 200), cv::Scalar(1), cv::FILLED);
  EXPECT_EQ(green_area(cview(m)), cv::countNonZero(m));
  // And on a view with a stride: a rectangle of known size.
  cv::Mat r(50, 80, CV_8UC1, cv::Scalar(0));
  cv::rectangle(r, cv::Rect(5, 6, 30, 20), cv::Scalar(255), cv::FILLED);
  EXPECT_EQ(green_area(cview(r(cv::Rect(2, 2, 60, 40)))), 30 * 20);
}

std::vector<Eigen::Vector2f> poly(std::initializer_list<std::pair<float, float>> pts) {
  std::vector<Eigen::Vector2f> v;
  for (const auto& [x, y] : pts) v.emplace_back(x, y);
  return v;
}

TEST(PolygonArea, HandComputedPolygons) {
  EXPECT_DOUBLE_EQ(polygon_area(poly({{0, 0}, {1, 0}, {1, 1}, {0, 1}})), 1.0) << "unit square";
  EXPECT_DOUBLE_EQ(polygon_area(poly({{0, 0}, {4, 0}, {0, 3}})), 6.0) << "3-4-5 right triangle";
  // L: a 2x2 square missing its top-right unit square.
  EXPECT_DOUBLE_EQ(polygon_area(poly({{0, 0}, {2, 0}, {2, 1}, {1, 1}, {1, 2}, {0, 2}})), 3.0) << "L-shape";
  EXPECT_DOUBLE_EQ(polygon_area(poly({{0, 0}, {0, 1}, {1, 1}, {1, 0}})), -1.0) << "clockwise square";
  EXPECT_DOUBLE_EQ(polygon_area(poly({{0, 0}, {0, 3}, {4, 0}})), -6.0) << "clockwise triangle";
  // Far from the origin (metric floor coordinates): still exact for a 0.5 m x 0.25 m rectangle.
  EXPECT_NEAR(polygon_area(poly({{1000.f, 2000.f}, {1000.5f, 2000.f}, {1000.5f, 2000.25f}, {1000.f, 2000.25f}})), 0.125, 1e-9);
  EXPECT_EQ(polygon_area(poly({})), 0.0);
  EXPECT_EQ(polygon_area(poly({{1, 2}, {3, 4}})), 0.0) << "two points enclose nothing";
}

std::vector<std::pair<float, float>> sorted_pairs(const std::vector<Eigen::Vector2f>& v) {
  std::vector<std::pair<float, float>> s;
  for (const auto& p : v) s.emplace_back(p.x(), p.y());
  std::sort(s.begin(), s.end());
  return s;
}

std::vector<Eigen::Vector2f> our_hull(std::vector<Eigen::Vector2f> pts) {
  std::vector<Eigen::Vector2f> hull(pts.size() + 1);
  const int n = convex_hull(pts, hull);
  EXPECT_GE(n, 0);
  hull.resize(static_cast<std::size_t>(std::max(n, 0)));
  return hull;
}

std::vector<Eigen::Vector2f> random_points(int n, std::mt19937& rng, float scale = 10.0f) {
  std::normal_distribution<float> d(0.0f, scale);
  std::vector<Eigen::Vector2f> pts;
  for (int i = 0; i < n; ++i) pts.emplace_back(d(rng), 0.4f * d(rng) + 3.0f);
  return pts;
}

TEST(ConvexHull, MatchesOpenCvVertexSet) {
  std::mt19937 rng(11);
  for (const int n : {3, 4, 5, 10, 50, 500}) {
    for (int trial = 0; trial < 20; ++trial) {
      const auto pts = random_points(n, rng);
      std::vector<cv::Point2f> cv_pts;
      for (const auto& p : pts) cv_pts.emplace_back(p.x(), p.y());
      std::vector<cv::Point2f> cv_hull;
      cv::convexHull(cv_pts, cv_hull);
      std::vector<Eigen::Vector2f> expected;
      for (const auto& p : cv_hull) expected.emplace_back(p.x, p.y);
      const auto ours = our_hull(pts);
      EXPECT_EQ(sorted_pairs(ours), sorted_pairs(expected)) << "n=" << n;
    }
  }
}

TEST(ConvexHull, CounterClockwiseWithoutCollinearOrRepeatedVertices) {
  // Integer grid points: many exact collinearities and duplicates, including on the hull edges.
  std::mt19937 rng(3);
  std::uniform_int_distribution<int> c(0, 6);
  for (int trial = 0; trial < 200; ++trial) {
    std::vector<Eigen::Vector2f> pts;
    for (int i = 0; i < 40; ++i) pts.emplace_back(static_cast<float>(c(rng)), static_cast<float>(c(rng)));
    const auto hull = our_hull(pts);
    ASSERT_GE(hull.size(), 3u);
    EXPECT_GT(polygon_area(hull), 0.0) << "counter-clockwise";
    for (std::size_t i = 0; i < hull.size(); ++i) {
      const Eigen::Vector2f a = hull[i], b = hull[(i + 1) % hull.size()], d = hull[(i + 2) % hull.size()];
      const float turn = (b - a).x() * (d - b).y() - (b - a).y() * (d - b).x();
      EXPECT_GT(turn, 0.0f) << "strict left turn at every vertex (no collinear or repeated vertex)";
    }
    // Every input point is inside or on the hull.
    for (const auto& p : pts)
      for (std::size_t i = 0; i < hull.size(); ++i) {
        const Eigen::Vector2f a = hull[i], b = hull[(i + 1) % hull.size()];
        EXPECT_GE((b - a).x() * (p - a).y() - (b - a).y() * (p - a).x(), 0.0f);
      }
  }
  // A square with its edge midpoints and centre: only the four corners remain.
  const auto sq = our_hull(poly({{0, 0}, {1, 0}, {2, 0}, {2, 1}, {2, 2}, {1, 2}, {0, 2}, {0, 1}, {1, 1}, {0, 0}}));
  EXPECT_EQ(sorted_pairs(sq), sorted_pairs(poly({{0, 0}, {2, 0}, {2, 2}, {0, 2}})));
}

TEST(ConvexHull, HandlesFewerThanThreeDistinctPoints) {
  EXPECT_TRUE(our_hull({}).empty());
  EXPECT_EQ(sorted_pairs(our_hull(poly({{1, 2}}))), sorted_pairs(poly({{1, 2}})));
  EXPECT_EQ(sorted_pairs(our_hull(poly({{1, 2}, {1, 2}, {1, 2}}))), sorted_pairs(poly({{1, 2}})));
  EXPECT_EQ(sorted_pairs(our_hull(poly({{3, 1}, {1, 2}}))), sorted_pairs(poly({{1, 2}, {3, 1}})));
  EXPECT_EQ(sorted_pairs(our_hull(poly({{0, 0}, {1, 1}, {2, 2}, {3, 3}, {1, 1}}))), sorted_pairs(poly({{0, 0}, {3, 3}})))
      << "collinear points give the segment's end points";
  // Too small an output buffer is refused, not overrun.
  auto pts = poly({{0, 0}, {1, 0}, {0, 1}});
  std::vector<Eigen::Vector2f> small(3);
  EXPECT_EQ(convex_hull(pts, small), -1);
}

float rect_area(const RotatedRect& r) { return r.length * r.width; }

// True when every point lies inside `r` (up to `tol`).
::testing::AssertionResult encloses(const RotatedRect& r, const std::vector<Eigen::Vector2f>& pts, float tol) {
  const Eigen::Vector2f u(std::cos(r.angle_rad), std::sin(r.angle_rad));
  const Eigen::Vector2f v(-u.y(), u.x());
  for (const auto& p : pts) {
    const Eigen::Vector2f d = p - r.center;
    if (std::abs(d.dot(u)) > r.length / 2 + tol || std::abs(d.dot(v)) > r.width / 2 + tol)
      return ::testing::AssertionFailure() << "point (" << p.x() << ", " << p.y() << ") outside";
  }
  return ::testing::AssertionSuccess();
}

TEST(MinAreaRect, AreaMatchesOpenCvAndEnclosesThePoints) {
  std::mt19937 rng(17);
  for (const int n : {3, 4, 7, 20, 100, 1000}) {
    for (int trial = 0; trial < 25; ++trial) {
      auto pts = random_points(n, rng);
      // Rotate the cloud by a random angle so the answer is not near axis-aligned.
      const float a = std::uniform_real_distribution<float>(-kPi, kPi)(rng);
      for (auto& p : pts) p = Eigen::Rotation2Df(a) * p + Eigen::Vector2f(100.0f, -50.0f);
      std::vector<cv::Point2f> cv_pts;
      for (const auto& p : pts) cv_pts.emplace_back(p.x(), p.y());
      const cv::RotatedRect expected = cv::minAreaRect(cv_pts);
      const RotatedRect r = min_area_rect(our_hull(pts));
      const double expected_area = static_cast<double>(expected.size.area());
      EXPECT_NEAR(rect_area(r), expected_area, 1e-3 * expected_area) << "n=" << n;
      EXPECT_GE(r.length, r.width);
      EXPECT_GT(r.angle_rad, -kPi / 2);
      EXPECT_LE(r.angle_rad, kPi / 2);
      EXPECT_TRUE(encloses(r, pts, 1e-3f));
    }
  }
}

std::vector<Eigen::Vector2f> rotated_rect_corners(Eigen::Vector2f c, float length, float width, float angle) {
  const Eigen::Vector2f u(std::cos(angle), std::sin(angle));
  const Eigen::Vector2f v(-u.y(), u.x());
  const Eigen::Vector2f hu = u * (length / 2), hv = v * (width / 2);
  // Deliberately not in hull order: convex_hull must sort them out.
  return {c + hu + hv, c - hu - hv, c + hu - hv, c - hu + hv};
}

TEST(MinAreaRect, Rectangle4x2RotatedBy30DegreesIsRecovered) {
  const Eigen::Vector2f c(10.0f, -3.0f);
  const float a = 30.0f * kPi / 180.0f;
  const RotatedRect r = min_area_rect(our_hull(rotated_rect_corners(c, 4.0f, 2.0f, a)));
  EXPECT_NEAR(r.length, 4.0f, 1e-5f);
  EXPECT_NEAR(r.width, 2.0f, 1e-5f);
  EXPECT_NEAR(r.angle_rad, a, 1e-5f);
  EXPECT_NEAR(r.center.x(), c.x(), 1e-5f);
  EXPECT_NEAR(r.center.y(), c.y(), 1e-5f);
}

TEST(MinAreaRect, AngleOfLongSideIsNormalisedToMinusHalfPiExclusiveHalfPiInclusive) {
  // The long side of a rectangle turned by 120 degrees points at -60 degrees (same line).
  const RotatedRect r120 = min_area_rect(our_hull(rotated_rect_corners({0, 0}, 5.0f, 1.0f, 120.0f * kPi / 180.0f)));
  EXPECT_NEAR(r120.angle_rad, -60.0f * kPi / 180.0f, 1e-5f);
  EXPECT_NEAR(r120.length, 5.0f, 1e-5f);
  // Vertical long side: +pi/2, never -pi/2.
  const RotatedRect vert = min_area_rect(our_hull(poly({{0, 0}, {1, 0}, {1, 3}, {0, 3}})));
  EXPECT_FLOAT_EQ(vert.angle_rad, kPi / 2);
  EXPECT_FLOAT_EQ(vert.length, 3.0f);
  EXPECT_FLOAT_EQ(vert.width, 1.0f);
  // Horizontal long side: 0.
  const RotatedRect horiz = min_area_rect(our_hull(poly({{0, 0}, {3, 0}, {3, 1}, {0, 1}})));
  EXPECT_FLOAT_EQ(horiz.angle_rad, 0.0f);
  EXPECT_FLOAT_EQ(horiz.center.x(), 1.5f);
  EXPECT_FLOAT_EQ(horiz.center.y(), 0.5f);
}

TEST(MinAreaRect, DegenerateHulls) {
  EXPECT_EQ(rect_area(min_area_rect({})), 0.0f);
  const auto one = poly({{2, 3}});
  const RotatedRect p = min_area_rect(one);
  EXPECT_EQ(p.center, Eigen::Vector2f(2, 3));
  EXPECT_EQ(p.length, 0.0f);
  const RotatedRect seg = min_area_rect(our_hull(poly({{0, 0}, {3, 4}})));
  EXPECT_FLOAT_EQ(seg.length, 5.0f);
  EXPECT_EQ(seg.width, 0.0f);
  EXPECT_NEAR(seg.angle_rad, std::atan2(4.0f, 3.0f), 1e-6f);
}

struct MaskRectBuffers {
  std::vector<Eigen::Vector2f> points, hull;
  explicit MaskRectBuffers(int height)
      : points(static_cast<std::size_t>(4 * height + 1)), hull(static_cast<std::size_t>(4 * height + 1)) {}
};

TEST(MaskMinAreaRect, AxisAlignedRectangleGivesExactlySizeTimesCell) {
  const Eigen::Vector2f origin(-1.25f, 0.5f);
  const float cell = 0.01f;
  cv::Mat m(80, 120, CV_8UC1, cv::Scalar(0));
  const cv::Rect box(17, 9, 63, 41);  // 63 x 41 pixels
  m(box).setTo(1);
  MaskRectBuffers buf(m.rows);
  const RotatedRect r = mask_min_area_rect(cview(m), origin, cell, buf.points, buf.hull);
  EXPECT_FLOAT_EQ(r.length, 63.0f * cell);
  EXPECT_FLOAT_EQ(r.width, 41.0f * cell);
  EXPECT_FLOAT_EQ(r.angle_rad, 0.0f);
  // Whole pixels: [17, 80) x [9, 50) in pixel units, so the centre is at (48.5, 29.5) cells.
  EXPECT_NEAR(r.center.x(), origin.x() + 48.5f * cell, 1e-6f);
  EXPECT_NEAR(r.center.y(), origin.y() + 29.5f * cell, 1e-6f);

  // Taller than wide: the long side is vertical, angle +pi/2.
  cv::Mat t(80, 120, CV_8UC1, cv::Scalar(0));
  t(cv::Rect(3, 2, 10, 70)).setTo(255);
  const RotatedRect rt = mask_min_area_rect(cview(t), origin, cell, buf.points, buf.hull);
  EXPECT_FLOAT_EQ(rt.length, 70.0f * cell);
  EXPECT_FLOAT_EQ(rt.width, 10.0f * cell);
  EXPECT_FLOAT_EQ(rt.angle_rad, kPi / 2);

  // A single pixel is one cell square.
  cv::Mat one(5, 5, CV_8UC1, cv::Scalar(0));
  one.at<std::uint8_t>(4, 4) = 1;
  const RotatedRect r1 = mask_min_area_rect(cview(one), origin, cell, buf.points, buf.hull);
  EXPECT_FLOAT_EQ(r1.length, cell);
  EXPECT_FLOAT_EQ(r1.width, cell);
}

// Rasterised by pixel centres, the enclosing rectangle of whole pixels can overshoot the ideal
// outline by up to half a pixel diagonal at each end of a side: sqrt(2) cells, not one (a sweep over
// 3600 angles gives 0 <= measured - ideal <= 1.414 cells). The exact oracle is OpenCV's minAreaRect
// over every corner of every foreground pixel.
TEST(MaskMinAreaRect, RotatedRectangleWithinHalfAPixelDiagonalPerEndAndMatchesOpenCvOnAllCorners) {
  const Eigen::Vector2f origin(2.0f, -1.0f);
  const float cell = 0.02f;
  for (const float deg : {30.0f, -20.0f, 45.0f, 75.0f}) {
    const float a = deg * kPi / 180.0f;
    const float length_px = 60.0f, width_px = 25.0f;
    const Eigen::Vector2f c(70.3f, 55.7f);
    const Eigen::Vector2f u(std::cos(a), std::sin(a)), v(-std::sin(a), std::cos(a));
    // Rasterise by pixel centres inside the rectangle.
    cv::Mat m(120, 140, CV_8UC1, cv::Scalar(0));
    for (int y = 0; y < m.rows; ++y)
      for (int x = 0; x < m.cols; ++x) {
        const Eigen::Vector2f d = Eigen::Vector2f(static_cast<float>(x) + 0.5f, static_cast<float>(y) + 0.5f) - c;
        if (std::abs(d.dot(u)) <= length_px / 2 && std::abs(d.dot(v)) <= width_px / 2) m.at<std::uint8_t>(y, x) = 1;
      }
    MaskRectBuffers buf(m.rows);
    const RotatedRect r = mask_min_area_rect(cview(m), origin, cell, buf.points, buf.hull);
    SCOPED_TRACE(::testing::Message() << deg << " deg");
    const float tol = std::sqrt(2.0f) * cell;
    EXPECT_NEAR(r.length, length_px * cell, tol);
    EXPECT_NEAR(r.width, width_px * cell, tol);
    EXPECT_NEAR(r.center.x(), origin.x() + c.x() * cell, cell);
    EXPECT_NEAR(r.center.y(), origin.y() + c.y() * cell, cell);
    float da = r.angle_rad - a;  // the long side's direction, modulo pi
    while (da > kPi / 2) da -= kPi;
    while (da <= -kPi / 2) da += kPi;
    EXPECT_NEAR(da, 0.0f, 2.0f * kPi / 180.0f);
    // Whole pixels are enclosed: every foreground pixel's four corners.
    std::vector<Eigen::Vector2f> corners;
    for (int y = 0; y < m.rows; ++y)
      for (int x = 0; x < m.cols; ++x)
        if (m.at<std::uint8_t>(y, x) != 0)
          for (const int dy : {0, 1})
            for (const int dx : {0, 1})
              corners.push_back(origin + Eigen::Vector2f(static_cast<float>(x + dx), static_cast<float>(y + dy)) * cell);
    EXPECT_TRUE(encloses(r, corners, 1e-5f));
    std::vector<cv::Point2f> cv_corners;
    for (const auto& p : corners) cv_corners.emplace_back(p.x(), p.y());
    const cv::RotatedRect expected = cv::minAreaRect(cv_corners);
    const float ex_long = std::max(expected.size.width, expected.size.height);
    const float ex_short = std::min(expected.size.width, expected.size.height);
    EXPECT_NEAR(r.length, ex_long, 1e-3f * ex_long);
    EXPECT_NEAR(r.width, ex_short, 1e-3f * ex_short);
  }
}

TEST(MaskMinAreaRect, EmptyMaskOrTooSmallBuffersGiveZeroRect) {
  cv::Mat m(10, 10, CV_8UC1, cv::Scalar(0));
  MaskRectBuffers buf(m.rows);
  const RotatedRect r = mask_min_area_rect(cview(m), {0, 0}, 0.1f, buf.points, buf.hull);
  EXPECT_EQ(r.length, 0.0f);
  EXPECT_EQ(r.width, 0.0f);
  m.setTo(1);
  std::vector<Eigen::Vector2f> few(8);
  EXPECT_EQ(mask_min_area_rect(cview(m), {0, 0}, 0.1f, few, few).length, 0.0f);
}

// Same partition: a bijection between our labels and OpenCV's, with background 0 on both sides.
::testing::AssertionResult same_partition(const std::vector<std::int32_t>& ours, const cv::Mat& theirs) {
  std::map<std::int32_t, std::int32_t> fwd, back;
  for (int y = 0; y < theirs.rows; ++y)
    for (int x = 0; x < theirs.cols; ++x) {
      const std::int32_t a = ours[static_cast<std::size_t>(y * theirs.cols + x)], b = theirs.at<std::int32_t>(y, x);
      if ((a == 0) != (b == 0)) return ::testing::AssertionFailure() << "background differs at " << x << "," << y;
      const auto [f, fi] = fwd.emplace(a, b);
      const auto [g, gi] = back.emplace(b, a);
      if (f->second != b || g->second != a)
        return ::testing::AssertionFailure() << "labels do not correspond at " << x << "," << y;
    }
  return ::testing::AssertionSuccess();
}

std::vector<std::int32_t> parent_buffer(int w, int h) {
  return std::vector<std::int32_t>(static_cast<std::size_t>(w * h / 2 + 2));
}

TEST(LabelComponents, SameCountAndPartitionAsOpenCvConnectivity8) {
  std::mt19937 rng(23);
  for (const Size2 s : kSizes)
    for (const double density : {0.0, 0.2, 0.45, 0.6, 1.0})
      for (const bool blobs : {false, true}) {
        const cv::Mat m = random_mask(s.w, s.h, density, rng, blobs);
        cv::Mat cv_labels;
        const int expected = cv::connectedComponents(m, cv_labels, 8, CV_32S) - 1;  // minus background
        std::vector<std::int32_t> labels(static_cast<std::size_t>(s.w * s.h), -7);
        auto parent = parent_buffer(s.w, s.h);
        const int n = label_components(cview(m), labels, parent);
        SCOPED_TRACE(::testing::Message() << s.w << "x" << s.h << " density=" << density << " blobs=" << blobs);
        EXPECT_EQ(n, expected);
        EXPECT_TRUE(same_partition(labels, cv_labels));
        // Compact: every label 1..n is used.
        std::vector<bool> used(static_cast<std::size_t>(n + 1), false);
        for (const auto l : labels) {
          ASSERT_GE(l, 0);
          ASSERT_LE(l, n);
          used[static_cast<std::size_t>(l)] = true;
        }
        for (int i = 1; i <= n; ++i) EXPECT_TRUE(used[static_cast<std::size_t>(i)]) << "label " << i;
      }
}

TEST(LabelComponents, WorstCaseIsolatedPixelsFitTheDocumentedParentSize) {
  // One pixel per 2x2 block, on odd sizes: the most provisional labels a raster scan can make.
  for (const Size2 s : std::vector<Size2>{{1, 1}, {3, 3}, {9, 7}, {31, 1}, {1, 31}, {64, 64}}) {
    cv::Mat m(s.h, s.w, CV_8UC1, cv::Scalar(0));
    for (int y = 0; y < s.h; y += 2)
      for (int x = 0; x < s.w; x += 2) m.at<std::uint8_t>(y, x) = 1;
    std::vector<std::int32_t> labels(static_cast<std::size_t>(s.w * s.h));
    auto parent = parent_buffer(s.w, s.h);
    EXPECT_EQ(label_components(cview(m), labels, parent), ((s.w + 1) / 2) * ((s.h + 1) / 2));
  }
  // Diagonal-only contact is 8-connected: a checkerboard is one component.
  cv::Mat board(10, 10, CV_8UC1);
  for (int y = 0; y < 10; ++y)
    for (int x = 0; x < 10; ++x) board.at<std::uint8_t>(y, x) = static_cast<std::uint8_t>((x + y) % 2);
  std::vector<std::int32_t> labels(100);
  auto parent = parent_buffer(10, 10);
  EXPECT_EQ(label_components(cview(board), labels, parent), 1);
  // Too small buffers are refused.
  std::vector<std::int32_t> short_labels(99);
  EXPECT_EQ(label_components(cview(board), short_labels, parent), -1);
}

TEST(FillHoles, RingHoleIsFilledAndOutsideStaysZero) {
  cv::Mat m(12, 14, CV_8UC1, cv::Scalar(0));
  cv::rectangle(m, cv::Rect(3, 2, 8, 7), cv::Scalar(5), 1);  // 1-pixel ring, foreground value 5
  std::vector<std::int32_t> queue(static_cast<std::size_t>(m.cols * m.rows));
  fill_holes(view(m), queue);
  for (int y = 0; y < m.rows; ++y)
    for (int x = 0; x < m.cols; ++x) {
      const bool on_ring = (x == 3 || x == 10 || y == 2 || y == 8) && x >= 3 && x <= 10 && y >= 2 && y <= 8;
      const bool inside = x > 3 && x < 10 && y > 2 && y < 8;
      const int expected = on_ring ? 5 : inside ? 1 : 0;
      EXPECT_EQ(int{m.at<std::uint8_t>(y, x)}, expected) << x << "," << y;
    }
  // A diamond of four pixels touching only at corners still encloses its centre: the background
  // cannot escape through a diagonal gap, because holes are judged 4-connected.
  cv::Mat d(5, 5, CV_8UC1, cv::Scalar(0));
  d.at<std::uint8_t>(1, 2) = d.at<std::uint8_t>(2, 1) = d.at<std::uint8_t>(2, 3) = d.at<std::uint8_t>(3, 2) = 1;
  std::vector<std::int32_t> q(25);
  fill_holes(view(d), q);
  EXPECT_EQ(d.at<std::uint8_t>(2, 2), 1);
  EXPECT_EQ(cv::countNonZero(d), 5);
}

TEST(FillHoles, MatchesOpenCvFloodFillFromThePaddedBorder) {
  std::mt19937 rng(31);
  for (const Size2 s : kSizes)
    for (const double density : {0.3, 0.5, 0.65})
      for (const bool blobs : {false, true}) {
        const cv::Mat m = random_mask(s.w, s.h, density, rng, blobs);
        // Expected: pad with one background pixel all round, flood the background 4-connected
        // from the corner, and every still-unreached background pixel is a hole.
        cv::Mat padded;
        cv::copyMakeBorder(m, padded, 1, 1, 1, 1, cv::BORDER_CONSTANT, cv::Scalar(0));
        cv::floodFill(padded, cv::Point(0, 0), cv::Scalar(2), nullptr, cv::Scalar(0), cv::Scalar(0), 4);
        cv::Mat inner = padded(cv::Rect(1, 1, s.w, s.h));
        cv::Mat expected = m.clone();
        expected.setTo(1, inner == 0);

        // Run on a strided view to check that the queue indexing does not assume stride == width.
        cv::Mat big(s.h + 4, s.w + 9, CV_8UC1, cv::Scalar(3));
        cv::Mat sub = big(cv::Rect(4, 2, s.w, s.h));
        m.copyTo(sub);
        std::vector<std::int32_t> queue(static_cast<std::size_t>(s.w * s.h));
        fill_holes(view(sub), queue);
        SCOPED_TRACE(::testing::Message() << s.w << "x" << s.h << " density=" << density << " blobs=" << blobs);
        EXPECT_TRUE(same_pixels(sub, expected));
      }
}

}  // namespace
}  // namespace palvol::imgproc
