// Fixed-memory binary image processing for the volume methods (paper §5.2, Algorithm 3):
// morphology, Green's-theorem area, convex hull and minimum-area rectangle, connected components.
// These do what OpenCV's dilate/erode/contourArea/minAreaRect/connectedComponents do, but take
// every buffer from the caller so a measurement allocates nothing; tests check them against OpenCV.
#pragma once

#include "palvol/pipeline/types.hpp"

#include <Eigen/Core>

#include <cstdint>
#include <span>

namespace palvol::imgproc {

using Mask = ImageView<std::uint8_t>;  // 0 = background, anything else = foreground
using ConstMask = ImageView<const std::uint8_t>;

// Square structuring element of side 2*radius+1 (OpenCV MORPH_RECT). Pixels outside the image
// count as background for dilate and as foreground for erode (OpenCV's default border behaviour).
// `scratch` must be at least as large as src and must not alias src or dst; dst must be the size
// of src and may alias it. Output is 0/1. With mismatched buffers the call does nothing.
void dilate(ConstMask src, Mask dst, int radius, Mask scratch);
void erode(ConstMask src, Mask dst, int radius, Mask scratch);
// Closing = dilate then erode (fills holes and gaps narrower than the element).
void close(ConstMask src, Mask dst, int radius, Mask scratch);

// Area of the foreground by Green's theorem, A = ∮ x dy, summed over every boundary of the mask
// taken along the pixels' edges (crack boundary). Exact: equals the number of foreground pixels.
[[nodiscard]] std::int64_t green_area(ConstMask mask);

// Signed area of a closed polygon by Green's theorem (shoelace); counter-clockwise is positive
// (x right, y up; in image coordinates, y down, that is a visually clockwise polygon).
[[nodiscard]] double polygon_area(std::span<const Eigen::Vector2f> polygon);

// Convex hull (Andrew's monotone chain). Sorts `points` in place; writes the hull, counter-clockwise,
// into `hull` (capacity >= points.size() + 1) and returns the number of hull vertices, or -1 if
// `hull` is too small. Collinear and repeated points are dropped; 1 or 2 points give themselves.
[[nodiscard]] int convex_hull(std::span<Eigen::Vector2f> points, std::span<Eigen::Vector2f> hull);

struct RotatedRect {
  Eigen::Vector2f center = Eigen::Vector2f::Zero();
  float length = 0;     // long side
  float width = 0;      // short side, width <= length
  float angle_rad = 0;  // direction of the long side, in (-pi/2, pi/2]
};

// Minimum-area enclosing rectangle of a convex polygon (rotating calipers).
[[nodiscard]] RotatedRect min_area_rect(std::span<const Eigen::Vector2f> hull);

// Minimum-area rectangle of a mask's foreground, in metric units: pixel (x, y) covers
// [origin + x*cell, origin + (x+1)*cell) and likewise for y. Uses the outer corners of each row's
// extreme pixels, so the rectangle encloses whole pixels. `points` and `hull` need 4*mask.height+1
// entries. Returns a zero rectangle for an empty mask (or too small buffers).
[[nodiscard]] RotatedRect mask_min_area_rect(ConstMask mask, Eigen::Vector2f origin, float cell,
                                             std::span<Eigen::Vector2f> points, std::span<Eigen::Vector2f> hull);

// 8-connected components of the foreground. labels[y*width+x] = 0 for background, else 1..n.
// `parent` needs width*height/2+2 entries (union-find scratch; ceil(w/2)*ceil(h/2)+1 is the exact
// worst case). `labels` is indexed by width, not by the mask's stride. Returns n, or -1 if a
// buffer is too small.
[[nodiscard]] int label_components(ConstMask mask, std::span<std::int32_t> labels, std::span<std::int32_t> parent);

// Sets every background pixel not 4-connected to the image border to foreground (fills holes).
// `queue` needs width*height entries (else nothing is done). mask is modified in place; existing
// foreground values are kept, filled pixels become 1.
void fill_holes(Mask mask, std::span<std::int32_t> queue);

}  // namespace palvol::imgproc
