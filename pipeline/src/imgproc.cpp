// Fixed-memory binary image processing (paper §5.2, Algorithm 3). Every buffer comes from the
// caller and nothing here throws, so the measuring path never allocates; see imgproc.hpp for the
// contract of each function and tests/test_imgproc.cpp for the OpenCV cross-checks.
#include "palvol/pipeline/imgproc.hpp"

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <limits>
#include <numbers>
#include <utility>

namespace palvol::imgproc {
namespace {

[[nodiscard]] ConstMask as_const(Mask m) { return ConstMask{m.data, m.width, m.height, m.stride}; }

[[nodiscard]] std::size_t pixel_count(int width, int height) {
  return static_cast<std::size_t>(width) * static_cast<std::size_t>(height);
}

// One pass of a square morphology as running counts of "hits" inside the window: for dilate a hit
// is a foreground pixel, for erode a background one. Pixels outside the image are never hits,
// which is exactly OpenCV's default border (background for dilate, foreground for erode). The
// output is (hits > 0) for dilate and (hits == 0) for erode, both as 0/1.
template <bool kErode>
[[nodiscard]] inline int hit(std::uint8_t v) {
  return static_cast<int>((v != 0) != kErode);
}

template <bool kErode>
[[nodiscard]] inline std::uint8_t result(int hits) {
  return static_cast<std::uint8_t>((hits > 0) != kErode);
}

// Horizontal pass, src -> scratch: O(w) per row whatever the radius (running counts; used for
// rows too wide for horizontal_pass's stack buffers).
template <bool kErode>
void horizontal_pass_counts(ConstMask src, Mask out, int r) {
  const int w = src.width;
  for (int y = 0; y < src.height; ++y) {
    const std::uint8_t* s = src.row(y);
    std::uint8_t* d = out.row(y);
    int hits = 0;
    for (int i = 0; i < r; ++i) hits += hit<kErode>(s[i]);  // window of x = 0 is [0, r]
    // Branch-free stretches, by which ends of the window [x - r, x + r] are inside the row: only
    // the right end, neither (only when 2r >= w), both, only the left end.
    const int enter_only = std::min(r, w - r);
    int x = 0;
    for (; x < enter_only; ++x) {
      hits += hit<kErode>(s[x + r]);
      d[x] = result<kErode>(hits);
    }
    for (; x < r; ++x) d[x] = result<kErode>(hits);  // window covers the whole row (2r >= w)
    for (; x < w - r; ++x) {
      hits += hit<kErode>(s[x + r]);
      d[x] = result<kErode>(hits);
      hits -= hit<kErode>(s[x - r]);
    }
    for (; x < w; ++x) {
      d[x] = result<kErode>(hits);
      hits -= hit<kErode>(s[x - r]);
    }
  }
}

// out[i] = a[i] | b[i] (^ flip) for i < n, in blocks of a compile-time length so that -O2's
// cheap vectoriser takes them (it does not vectorise loops of unknown trip count).
inline void or_rows(const std::uint8_t* __restrict a, const std::uint8_t* __restrict b, std::uint8_t* __restrict out, int n,
                    std::uint8_t flip) {
  constexpr int kChunk = 64;
  int i = 0;
  for (; i + kChunk <= n; i += kChunk)
    for (int j = 0; j < kChunk; ++j) out[i + j] = static_cast<std::uint8_t>((a[i + j] | b[i + j]) ^ flip);
  for (; i < n; ++i) out[i] = static_cast<std::uint8_t>((a[i] | b[i]) ^ flip);
}

// Horizontal pass, src -> scratch, by doubling: with h = hit(src) on a row padded by r no-hit
// pixels on each side, b_2k[i] = b_k[i] | b_k[i + k] is "a hit in [i, i + 2k)", and the window
// [x - r, x + r] is the union of two windows of p = the largest power of two <= 2r + 1. That is
// log2(2r + 1) passes of byte ORs that vectorise, where the running counts carry a dependency
// from pixel to pixel; the results are the same 0/1 values.
template <bool kErode>
void horizontal_pass(ConstMask src, Mask out, int r) {
  constexpr int kMaxPadded = 4096;
  const int w = src.width;
  const int padded = w + 2 * r;
  if (r == 0 || padded > kMaxPadded) {
    horizontal_pass_counts<kErode>(src, out, r);
    return;
  }
  alignas(64) std::uint8_t buf_a[kMaxPadded];
  alignas(64) std::uint8_t buf_b[kMaxPadded];
  int p = 1;
  while (2 * p <= 2 * r + 1) p *= 2;
  const int off = 2 * r - p + 1;
  for (int y = 0; y < src.height; ++y) {
    const std::uint8_t* s = src.row(y);
    std::uint8_t* cur = buf_a;
    std::uint8_t* next = buf_b;
    std::fill(cur, cur + r, std::uint8_t{0});
    {
      constexpr int kChunk = 64;
      std::uint8_t* __restrict h = cur + r;
      int x = 0;
      for (; x + kChunk <= w; x += kChunk)
        for (int j = 0; j < kChunk; ++j) h[x + j] = static_cast<std::uint8_t>((s[x + j] != 0) != kErode);
      for (; x < w; ++x) h[x] = static_cast<std::uint8_t>((s[x] != 0) != kErode);
    }
    std::fill(cur + r + w, cur + padded, std::uint8_t{0});
    for (int k = 1; k < p; k *= 2) {
      or_rows(cur, cur + k, next, padded - k, 0);
      std::copy(cur + padded - k, cur + padded, next + padded - k);
      std::swap(cur, next);
    }
    or_rows(cur, cur + off, out.row(y), w, static_cast<std::uint8_t>(kErode));
  }
}

// One output row of the vertical pass over a block of columns, fused into a single sweep of the
// counts: add the row entering the window, write the result, drop the row leaving it. A
// compile-time width (kWidth > 0) for the full blocks and __restrict (a uint8_t store could
// otherwise alias the counts) let -O2 vectorise the loop.
template <bool kErode, int kWidth>
inline void vertical_row(int* __restrict counts, int bw, const std::uint8_t* __restrict enter, std::uint8_t* __restrict out,
                         const std::uint8_t* __restrict leave) {
  const int n = kWidth > 0 ? kWidth : bw;
  if (enter && leave) {
    for (int k = 0; k < n; ++k) {
      const int c = counts[k] + hit<kErode>(enter[k]);
      out[k] = result<kErode>(c);
      counts[k] = c - hit<kErode>(leave[k]);
    }
  } else if (enter) {
    for (int k = 0; k < n; ++k) {
      counts[k] += hit<kErode>(enter[k]);
      out[k] = result<kErode>(counts[k]);
    }
  } else if (leave) {
    for (int k = 0; k < n; ++k) {
      out[k] = result<kErode>(counts[k]);
      counts[k] -= hit<kErode>(leave[k]);
    }
  } else {
    for (int k = 0; k < n; ++k) out[k] = result<kErode>(counts[k]);
  }
}

template <bool kErode, int kWidth>
void vertical_block(ConstMask in, Mask dst, int x0, int bw, int r, int* counts) {
  const int h = in.height;
  std::fill(counts, counts + bw, 0);
  for (int i = 0; i < r; ++i) {
    const std::uint8_t* s = in.row(i) + x0;
    for (int k = 0; k < bw; ++k) counts[k] += hit<kErode>(s[k]);
  }
  for (int y = 0; y < h; ++y) {
    const std::uint8_t* enter = y + r < h ? in.row(y + r) + x0 : nullptr;
    const std::uint8_t* leave = y - r >= 0 ? in.row(y - r) + x0 : nullptr;
    vertical_row<kErode, kWidth>(counts, bw, enter, dst.row(y) + x0, leave);
  }
}

// Vertical pass, scratch -> dst. Walking a column at a time would stride through memory, so the
// columns are taken in blocks whose running counts live in a small stack array and the rows are
// read in order: still O(w*h), cache-friendly, and no heap.
template <bool kErode>
void vertical_pass(ConstMask in, Mask dst, int r) {
  constexpr int kBlock = 256;
  int counts[kBlock];
  int x0 = 0;
  for (; x0 + kBlock <= in.width; x0 += kBlock) vertical_block<kErode, kBlock>(in, dst, x0, kBlock, r, counts);
  if (x0 < in.width) vertical_block<kErode, 0>(in, dst, x0, in.width - x0, r, counts);
}

template <bool kErode>
void morph(ConstMask src, Mask dst, int radius, Mask scratch) {
  if (src.empty() || dst.empty() || scratch.empty() || src.width <= 0 || src.height <= 0) return;
  // Mismatched buffers are a caller bug; refusing is safer than writing out of bounds.
  if (dst.width != src.width || dst.height != src.height || scratch.width < src.width || scratch.height < src.height) return;
  // A window wider than the image sees the whole row/column, so clamping changes nothing but
  // keeps the index arithmetic far from overflow for absurd radii.
  const int r = std::max(radius, 0);
  const int rx = std::min(r, src.width - 1);
  const int ry = std::min(r, src.height - 1);
  const Mask tmp{scratch.data, src.width, src.height, scratch.stride};
  // src is fully consumed by the first pass before dst is written, hence dst may alias src.
  horizontal_pass<kErode>(src, tmp, rx);
  vertical_pass<kErode>(as_const(tmp), dst, ry);
}

[[nodiscard]] double cross(const Eigen::Vector2f& o, const Eigen::Vector2f& a, const Eigen::Vector2f& b) {
  // In double, where the differences and products of integer (pixel-corner) coordinates are
  // exact, so mask_min_area_rect's collinear row corners are dropped reliably.
  return (static_cast<double>(a.x()) - o.x()) * (static_cast<double>(b.y()) - o.y()) -
         (static_cast<double>(a.y()) - o.y()) * (static_cast<double>(b.x()) - o.x());
}

// Direction of an undirected side, folded into (-pi/2, pi/2]. Folded again after rounding to
// float, so a near-vertical side cannot come out as float(-pi/2).
[[nodiscard]] float normalise_angle(double a) {
  constexpr double kPi = std::numbers::pi;
  while (a <= -kPi / 2) a += kPi;
  while (a > kPi / 2) a -= kPi;
  auto f = static_cast<float>(a);
  constexpr float kPiF = std::numbers::pi_v<float>;
  if (f <= -kPiF / 2) f += kPiF;
  if (f > kPiF / 2) f -= kPiF;
  return f;
}

}  // namespace

void dilate(ConstMask src, Mask dst, int radius, Mask scratch) { morph<false>(src, dst, radius, scratch); }

void erode(ConstMask src, Mask dst, int radius, Mask scratch) { morph<true>(src, dst, radius, scratch); }

void close(ConstMask src, Mask dst, int radius, Mask scratch) {
  dilate(src, dst, radius, scratch);
  erode(as_const(dst), dst, radius, scratch);
}

std::int64_t green_area(ConstMask mask) {
  // A = ∮ x dy along the crack boundary. Only vertical pixel edges have dy != 0; walking each
  // boundary counter-clockwise, an edge where a row enters the foreground at x goes up (dy = -1)
  // and one where it leaves at x goes down (dy = +1), so each row adds sum(leave) - sum(enter),
  // which is its run lengths: the result is exactly the pixel count (paper §5.2).
  std::int64_t area = 0;
  for (int y = 0; y < mask.height; ++y) {
    const std::uint8_t* row = mask.row(y);
    bool inside = false;
    for (int x = 0; x < mask.width; ++x) {
      const bool fg = row[x] != 0;
      if (fg != inside) {
        area += fg ? -static_cast<std::int64_t>(x) : static_cast<std::int64_t>(x);
        inside = fg;
      }
    }
    if (inside) area += mask.width;  // the run reaching the right border leaves at x = width
  }
  return area;
}

double polygon_area(std::span<const Eigen::Vector2f> polygon) {
  const std::size_t n = polygon.size();
  if (n < 3) return 0.0;
  // Shoelace about the first vertex: the same Green's-theorem sum, but relative coordinates keep
  // the products small when the polygon sits far from the origin (metric floor coordinates).
  const Eigen::Vector2f& o = polygon[0];
  double twice = 0.0;
  for (std::size_t i = 1; i + 1 < n; ++i) twice += cross(o, polygon[i], polygon[i + 1]);
  return 0.5 * twice;
}

int convex_hull(std::span<Eigen::Vector2f> points, std::span<Eigen::Vector2f> hull) {
  const std::size_t n = points.size();
  if (hull.size() < n + 1) return -1;
  if (n == 0) return 0;
  std::sort(points.begin(), points.end(), [](const Eigen::Vector2f& a, const Eigen::Vector2f& b) {
    return a.x() < b.x() || (a.x() == b.x() && a.y() < b.y());
  });
  // After the lexicographic sort, first == last means every point is the same one.
  if (points.front() == points.back()) {
    hull[0] = points.front();
    return 1;
  }
  // Andrew's monotone chain. Popping on cross <= 0 drops collinear and repeated points. The stack
  // never exceeds n + 1: the partial upper chain shares at most its two end points with the lower
  // hull, which is why the header asks for n + 1 and not the textbook 2n.
  std::size_t k = 0;
  for (std::size_t i = 0; i < n; ++i) {
    while (k >= 2 && cross(hull[k - 2], hull[k - 1], points[i]) <= 0) --k;
    if (k == hull.size()) return -1;  // cannot happen (see above); kept so a bug cannot overrun
    hull[k++] = points[i];
  }
  const std::size_t lower = k + 1;
  for (std::size_t i = n - 1; i-- > 0;) {
    while (k >= lower && cross(hull[k - 2], hull[k - 1], points[i]) <= 0) --k;
    if (k == hull.size()) return -1;
    hull[k++] = points[i];
  }
  return static_cast<int>(k - 1);  // the last vertex repeats the first
}

RotatedRect min_area_rect(std::span<const Eigen::Vector2f> hull) {
  const int n = static_cast<int>(hull.size());
  RotatedRect rect;
  if (n == 0) return rect;
  const Eigen::Vector2d o = hull[0].cast<double>();
  if (n == 1) {
    rect.center = hull[0];
    return rect;
  }
  // Work relative to the first vertex, in double, so metric coordinates far from the origin do
  // not lose the small side lengths to cancellation.
  auto p = [&](int i) -> Eigen::Vector2d { return hull[static_cast<std::size_t>(i % n)].cast<double>() - o; };

  if (n == 2) {
    const Eigen::Vector2d d = p(1);
    rect.center = (o + 0.5 * d).cast<float>();
    rect.length = static_cast<float>(d.norm());
    rect.angle_rad = normalise_angle(std::atan2(d.y(), d.x()));
    return rect;
  }

  // Rotating calipers: the minimum rectangle has a side on a hull edge (Freeman & Shapira), and
  // for a counter-clockwise hull the vertices extreme along the edge (right), along its inward
  // normal (top) and against the edge (left) only move forward as the edge advances, so one
  // sweep is O(n). Indices grow without wrapping; the guards stop a degenerate input from
  // looping.
  double best_area = std::numeric_limits<double>::infinity();
  Eigen::Vector2d best_center = Eigen::Vector2d::Zero();
  double best_along = 0, best_across = 0;
  Eigen::Vector2d best_e = Eigen::Vector2d::UnitX();
  int right = 1, top = 1, left = 1;
  for (int i = 0; i < n; ++i) {
    const Eigen::Vector2d a = p(i);
    Eigen::Vector2d e = p(i + 1) - a;
    const double len = e.norm();
    if (!(len > 0.0)) continue;
    e /= len;
    const Eigen::Vector2d nrm(-e.y(), e.x());  // inward: the hull lies to the left of its edges
    right = std::max(right, i + 1);
    while (right < i + n && (p(right + 1) - p(right)).dot(e) > 0.0) ++right;
    top = std::max(top, right);
    while (top < i + n && (p(top + 1) - p(top)).dot(nrm) > 0.0) ++top;
    left = std::max(left, top);
    while (left < i + n && (p(left + 1) - p(left)).dot(e) < 0.0) ++left;

    const double max_e = (p(right) - a).dot(e);
    const double min_e = (p(left) - a).dot(e);
    const double max_n = (p(top) - a).dot(nrm);
    const double along = max_e - min_e;
    const double area = along * max_n;
    if (area < best_area) {
      best_area = area;
      best_along = along;
      best_across = max_n;
      best_e = e;
      best_center = a + e * (0.5 * (min_e + max_e)) + nrm * (0.5 * max_n);
    }
  }
  if (!std::isfinite(best_area)) {  // every edge had zero length: all vertices coincide
    rect.center = hull[0];
    return rect;
  }
  Eigen::Vector2d dir = best_e;
  double length = best_along, width = best_across;
  if (width > length) {
    std::swap(length, width);
    dir = Eigen::Vector2d(-best_e.y(), best_e.x());
  }
  rect.center = (o + best_center).cast<float>();
  rect.length = static_cast<float>(length);
  rect.width = static_cast<float>(width);
  rect.angle_rad = normalise_angle(std::atan2(dir.y(), dir.x()));
  return rect;
}

RotatedRect mask_min_area_rect(ConstMask mask, Eigen::Vector2f origin, float cell, std::span<Eigen::Vector2f> points,
                               std::span<Eigen::Vector2f> hull) {
  // Only a row's extreme pixels can be on the hull of the foreground, and their outer corners make
  // the rectangle enclose whole pixels rather than pixel centres (which would be one cell short).
  // The corners are taken in pixel units, where they are small integers and the hull's
  // collinearity tests are exact, and mapped to metric units at the end (the map is a
  // translation and a uniform scale, so it commutes with the minimum rectangle).
  std::size_t count = 0;
  for (int y = 0; y < mask.height; ++y) {
    const std::uint8_t* row = mask.row(y);
    int xl = 0;
    while (xl < mask.width && row[xl] == 0) ++xl;
    if (xl == mask.width) continue;
    int xr = mask.width - 1;
    while (row[xr] == 0) --xr;
    if (count + 4 > points.size()) return {};
    const auto fy0 = static_cast<float>(y), fy1 = static_cast<float>(y + 1);
    const auto fxl = static_cast<float>(xl), fxr = static_cast<float>(xr + 1);
    points[count++] = Eigen::Vector2f(fxl, fy0);
    points[count++] = Eigen::Vector2f(fxl, fy1);
    points[count++] = Eigen::Vector2f(fxr, fy0);
    points[count++] = Eigen::Vector2f(fxr, fy1);
  }
  if (count == 0) return {};
  const int m = convex_hull(points.first(count), hull);
  if (m <= 0) return {};
  RotatedRect r = min_area_rect(hull.first(static_cast<std::size_t>(m)));
  r.center = origin + r.center * cell;
  r.length *= cell;
  r.width *= cell;
  return r;
}

int label_components(ConstMask mask, std::span<std::int32_t> labels, std::span<std::int32_t> parent) {
  const int w = mask.width, h = mask.height;
  if (w <= 0 || h <= 0) return 0;
  if (labels.size() < pixel_count(w, h) || parent.empty()) return -1;
  std::int32_t* par = parent.data();
  par[0] = 0;  // background maps to itself in the final relabelling
  const auto capacity = static_cast<std::int64_t>(parent.size());

  // Union-find whose roots are always the smallest label of their set; that invariant is what
  // lets the flattening below compact labels in place in a single forward sweep.
  auto find = [par](std::int32_t a) {
    std::int32_t root = a;
    while (par[root] != root) root = par[root];
    while (par[a] != root) {  // path compression
      const std::int32_t next = par[a];
      par[a] = root;
      a = next;
    }
    return root;
  };
  auto unite = [&](std::int32_t a, std::int32_t b) {
    const std::int32_t ra = find(a), rb = find(b);
    if (ra < rb) {
      par[rb] = ra;
      return ra;
    }
    par[ra] = rb;
    return rb;
  };

  // First pass, raster order, 8-connectivity, looking only at the already labelled W, NW, N, NE.
  // When N is foreground it is already joined to W, NW and NE (they are its neighbours, seen
  // earlier), so it alone decides; otherwise only NW/W and NE can be in different sets. A new
  // label is made only when all four are background, so at most one per 2x2 block is made:
  // ceil(w/2)*ceil(h/2) + 1 entries of `parent` suffice, which is <= w*h/2 + 2.
  std::int32_t next = 1;
  for (int y = 0; y < h; ++y) {
    const std::uint8_t* row = mask.row(y);
    std::int32_t* lab = labels.data() + static_cast<std::ptrdiff_t>(y) * w;
    const std::int32_t* up = y > 0 ? lab - w : nullptr;
    for (int x = 0; x < w; ++x) {
      if (row[x] == 0) {
        lab[x] = 0;
        continue;
      }
      const std::int32_t n_ = up ? up[x] : 0;
      const std::int32_t nw = (up && x > 0) ? up[x - 1] : 0;
      const std::int32_t ne = (up && x + 1 < w) ? up[x + 1] : 0;
      const std::int32_t we = x > 0 ? lab[x - 1] : 0;
      std::int32_t l;
      if (n_ != 0) {
        l = n_;
      } else if (nw != 0) {
        l = ne != 0 ? unite(nw, ne) : nw;
      } else if (we != 0) {
        l = ne != 0 ? unite(we, ne) : we;
      } else if (ne != 0) {
        l = ne;
      } else {
        if (next >= capacity) return -1;
        par[next] = next;
        l = next++;
      }
      lab[x] = l;
    }
  }

  // Flatten and compact: a non-root points to a smaller label whose entry already holds its
  // set's final label; a root takes the next free one. Labels come out 1..n in raster order of
  // each component's first pixel.
  std::int32_t n = 0;
  for (std::int32_t i = 1; i < next; ++i) par[i] = par[i] < i ? par[par[i]] : ++n;
  const std::size_t total = pixel_count(w, h);
  for (std::size_t i = 0; i < total; ++i) labels[i] = par[labels[i]];
  return n;
}

namespace {
void fill_holes_bfs(Mask mask, std::span<std::int32_t> queue);
}  // namespace

void fill_holes(Mask mask, std::span<std::int32_t> queue) {
  const int w = mask.width, h = mask.height;
  if (w <= 0 || h <= 0 || queue.size() < pixel_count(w, h)) return;
  // Background outside the foreground's bounding box is connected to the image border around
  // the box, so the search can run on the box grown by one pixel, whose rim is all background:
  // the same holes, from a search over the box instead of over all the background.
  int x0 = w, x1 = -1, y0 = h, y1 = -1;
  for (int y = 0; y < h; ++y) {
    const std::uint8_t* row = mask.row(y);
    int first = 0;
    while (first < w && row[first] == 0) ++first;
    if (first == w) continue;
    int last = w - 1;
    while (row[last] == 0) --last;
    x0 = std::min(x0, first), x1 = std::max(x1, last);
    y0 = std::min(y0, y), y1 = y;
  }
  if (x1 < 0) return;  // no foreground, no holes
  if (x0 > 0 && y0 > 0 && x1 < w - 1 && y1 < h - 1) {
    const Mask box{mask.data + static_cast<std::ptrdiff_t>(y0 - 1) * mask.stride + (x0 - 1), x1 - x0 + 3, y1 - y0 + 3,
                   mask.stride};
    fill_holes_bfs(box, queue);
  } else {
    fill_holes_bfs(mask, queue);
  }
}

namespace {
void fill_holes_bfs(Mask mask, std::span<std::int32_t> queue) {
  const int w = mask.width, h = mask.height;
  // The foreground may hold any non-zero value, so no mask value is free to mark "reached". The
  // queue therefore doubles as the visited set: it is a FIFO threaded through the pixel indices,
  // queue[p] = the pixel queued after p (kEnd for the tail), kUnseen for never-queued pixels.
  constexpr std::int32_t kUnseen = -2;
  constexpr std::int32_t kEnd = -1;
  std::int32_t* q = queue.data();
  const std::size_t total = pixel_count(w, h);
  std::fill(q, q + total, kUnseen);
  std::int32_t head = kEnd, tail = kEnd;
  auto push = [&](int x, int y) {
    const std::int32_t p = y * w + x;
    if (q[p] != kUnseen || mask.at(x, y) != 0) return;
    q[p] = kEnd;
    if (tail == kEnd)
      head = p;
    else
      q[tail] = p;
    tail = p;
  };
  for (int x = 0; x < w; ++x) {
    push(x, 0);
    push(x, h - 1);
  }
  for (int y = 0; y < h; ++y) {
    push(0, y);
    push(w - 1, y);
  }
  // Breadth-first over 4-neighbours: a hole is background that 4-connectivity cannot leave,
  // the dual of the 8-connected foreground used by label_components.
  while (head != kEnd) {
    const std::int32_t p = head;
    const int y = p / w, x = p - y * w;
    if (x > 0) push(x - 1, y);
    if (x + 1 < w) push(x + 1, y);
    if (y > 0) push(x, y - 1);
    if (y + 1 < h) push(x, y + 1);
    head = q[p];  // read after the pushes: if p was the tail they linked the next pixel here
  }
  for (int y = 0; y < h; ++y) {
    std::uint8_t* row = mask.row(y);
    const std::int32_t* seen = q + static_cast<std::ptrdiff_t>(y) * w;
    for (int x = 0; x < w; ++x)
      if (row[x] == 0 && seen[x] == kUnseen) row[x] = 1;
  }
}
}  // namespace

}  // namespace palvol::imgproc
