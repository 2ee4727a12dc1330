// What stands on the floor under the goods (ours, for the deck estimate, deck.cpp): a pallet, whose
// blocks and the openings between them a side or end camera sees, or a slip sheet, the goods'
// faces down to the floor. Resting on the floor the two have the same bottom edge; only the face
// above it tells them apart.
#include "steps.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <limits>
#include <span>

namespace palvol {

namespace {

constexpr int kBins = 128;  // 2 cm bins along a side: up to 2.56 m
// Points from 3 cm before the side to 30 cm behind it count: further out stand legs, wheels and
// cartons before the face (taking goods overhanging up to the 6 cm allowance lost more on the
// random scenes than it won), further in the pallet's inside.
constexpr float kBin = 0.02f, kDepthMin = -0.03f, kDepthMax = 0.3f;
// Bands above the lift (EN 13698: boards 22 mm, blocks 78 mm, the deck at 144 mm). The blocks'
// band starts 33 mm above the bottom board so that, seen from above through an opening, the
// board's top stays below it also with a lift of 2-3 cm that the bottom edge reads as 0. The foot
// band is the bottom board's or the goods' lowest face, open under a lifted pallet; the face band
// is the top board with the goods above it.
constexpr float kFootLow = 0.02f, kFootHigh = 0.04f;
constexpr float kBlocksLow = 0.055f, kBlocksHigh = 0.115f;
constexpr float kFaceLow = 0.122f, kFaceHigh = 0.24f;
enum Band : int { kNone = 0, kBlocks = 1, kFace = 2, kFoot = 3 };
// A face band point counts within kOnFace of the band's nearest point in its bin. A bin is open
// when its blocks' band holds under a quarter of the points per metre of height that its face
// band would hold were the face as tall as the band: with the goods set back only the top
// board's 22 mm are on the face, and the test is five times looser (it leans to blocks).
constexpr float kOnFace = 0.02f;
constexpr float kOpen = 0.25f * (kBlocksHigh - kBlocksLow) / (kFaceHigh - kFaceLow);
// A blocks' or foot band point shuts its bin within kOnFace of the face above it, or within
// kBlockDepth of the nearest blocks' band point within kNeighbours bins: goods overhanging the
// pallet stand nearer than its blocks, and an opening between two blocks lies deeper than both.
constexpr float kBlockDepth = 0.05f;
constexpr int kNeighbours = 10;

enum class Bin : std::uint8_t { Unseen, Open, Shut };

// The outline's side a side or end camera faces, and where a point lies against it.
struct FacingSide {
  const PalletPose* pallet;
  bool lengthwise;  // a long side
  float sign, half_len, half_across;
  int bins;

  // The point's depth behind the side and its bin along it.
  void place(float x, float y, float& depth, int& bin) const {
    const Eigen::Vector2f q = pallet->local(x, y);
    depth = half_across - sign * (lengthwise ? q.y() : q.x());
    bin = static_cast<int>(((lengthwise ? q.x() : q.y()) + half_len) / kBin);
  }
};

FacingSide facing_side(const PalletPose& p, const CameraWork& cw) {
  const Eigen::Vector2f cam = p.local(cw.t.x(), cw.t.y());
  FacingSide s{&p, std::abs(cam.y()) * p.half_l > std::abs(cam.x()) * p.half_w, 0, 0, 0, 0};
  s.sign = (s.lengthwise ? cam.y() : cam.x()) < 0 ? -1.0f : 1.0f;
  s.half_len = s.lengthwise ? p.half_l : p.half_w;
  s.half_across = s.lengthwise ? p.half_w : p.half_l;
  s.bins = std::min(kBins, static_cast<int>(2 * s.half_len / kBin));
  return s;
}

int band_of(float dz) {
  if (dz >= kBlocksLow && dz <= kBlocksHigh) return kBlocks;
  if (dz >= kFaceLow && dz <= kFaceHigh) return kFace;
  if (dz >= kFootLow && dz <= kFootHigh) return kFoot;
  return kNone;
}

struct SideBins {
  std::array<float, kBins> face, nearest, reach;  // nearest face and blocks' band points; how deep one shuts its bin
  std::array<int, kBins> face_n{}, blocks_n{}, foot_n{};
};

// The camera's points in the three bands into `scratch` (band · kBins + bin, depth), with each
// bin's nearest face and blocks' band point; returns how many. Mixed pixels lie between a face
// and what is behind it and are left out. Of a dense (structured-light) camera every fourth
// point: the bands' ratio is what counts.
std::size_t band_points(const Cloud& cl, const CameraWork& cw, const FacingSide& side, float lift, SideBins& sb,
                        std::span<Eigen::Vector2f> scratch) {
  sb.face.fill(std::numeric_limits<float>::infinity());
  sb.nearest.fill(std::numeric_limits<float>::infinity());
  const std::size_t step = cw.width * cw.height > 100000 ? 4 : 1;
  std::size_t kept = 0;
  for (std::size_t i = cw.begin; i < cw.end && kept < scratch.size(); i += step) {
    if (cl.flags[i] & kMixed) continue;
    const int band = band_of(cl.z[i] - lift);
    if (band == kNone) continue;
    float depth = 0;
    int b = 0;
    side.place(cl.x[i], cl.y[i], depth, b);
    if (depth < kDepthMin || depth > kDepthMax || b < 0 || b >= side.bins) continue;
    if (band != kFoot) {
      float& least = (band == kFace ? sb.face : sb.nearest)[static_cast<std::size_t>(b)];
      least = std::min(least, depth);
    }
    scratch[kept++] = Eigen::Vector2f(static_cast<float>(band * kBins + b), depth);
  }
  return kept;
}

// Per bin, the points of each band that lie on its face (the face band) or shut it (the others).
void count_on_face(int bins, std::span<const Eigen::Vector2f> points, SideBins& sb) {
  for (int k = 0; k < bins; ++k) {
    float least = std::numeric_limits<float>::infinity();
    for (int j = std::max(0, k - kNeighbours); j <= std::min(bins - 1, k + kNeighbours); ++j)
      least = std::min(least, sb.nearest[static_cast<std::size_t>(j)]);
    sb.reach[static_cast<std::size_t>(k)] = std::max(sb.face[static_cast<std::size_t>(k)] + kOnFace, least + kBlockDepth);
  }
  for (const Eigen::Vector2f& pt : points) {
    const int code = static_cast<int>(pt.x()), band = code / kBins;
    const auto bin = static_cast<std::size_t>(code % kBins);
    if (pt.y() > (band == kFace ? sb.face[bin] + kOnFace : sb.reach[bin])) continue;
    ++(band == kBlocks ? sb.blocks_n : band == kFace ? sb.face_n : sb.foot_n)[bin];
  }
}

// Runs of open bins (unseen ones between them neither break nor end a run) without a shut bin
// just before and just after become unseen: an opening lies between two blocks, and a side open
// from end to end is something in front of the face or a curve (a lying roll).
void drop_unbounded_openings(std::span<Bin> bins) {
  const std::size_t n = bins.size();
  std::size_t k = 0;
  bool shut_before = false;
  while (k < n) {
    if (bins[k] != Bin::Open) {
      shut_before = shut_before || bins[k] == Bin::Shut;
      ++k;
      continue;
    }
    const std::size_t first = k;
    while (k < n && bins[k] != Bin::Shut) ++k;  // through open and unseen bins to the next shut one
    if (!shut_before || k == n)
      std::fill(bins.begin() + static_cast<std::ptrdiff_t>(first), bins.begin() + static_cast<std::ptrdiff_t>(k), Bin::Unseen);
  }
}

// One camera's verdict and the bins it saw: blocks with an opening of 12 cm or more and a
// quarter of the side open; one face with at most an eighth open and no opening of 8 cm.
Underside side_verdict(int bins, const SideBins& sb, int& observed) {
  std::array<Bin, kBins> state;
  for (std::size_t i = 0; i < static_cast<std::size_t>(bins); ++i) {
    const bool open = static_cast<float>(sb.blocks_n[i]) < kOpen * static_cast<float>(sb.face_n[i]) || sb.foot_n[i] == 0;
    state[i] = sb.face_n[i] < 3 ? Bin::Unseen : open ? Bin::Open : Bin::Shut;
  }
  drop_unbounded_openings(std::span(state.data(), static_cast<std::size_t>(bins)));
  int open = 0, run = 0, longest = 0;
  observed = 0;
  for (std::size_t i = 0; i < static_cast<std::size_t>(bins); ++i) {
    if (state[i] == Bin::Unseen) continue;
    ++observed;
    open += state[i] == Bin::Open;
    run = state[i] == Bin::Open ? run + 1 : 0;
    longest = std::max(longest, run);
  }
  const float longest_m = static_cast<float>(longest) * kBin;
  if (observed < 10) return Underside::Unknown;
  if (longest_m >= 0.12f && open * 4 >= observed) return Underside::Blocks;
  if (open * 8 <= observed && longest_m < 0.08f) return Underside::Flat;
  return Underside::Unknown;
}

}  // namespace

Underside underside(const ArchGeometry& g, Pipeline::Workspace& ws, float lift) {
  std::span<Eigen::Vector2f> scratch(ws.face_points);  // free until refine_faces
  int blocks = 0, flat = 0;
  for (int ci = 0; ci < g.camera_count; ++ci) {
    const CameraWork& cw = ws.cams[static_cast<std::size_t>(ci)];
    if (cw.looks_down) continue;
    const FacingSide side = facing_side(ws.pallet, cw);
    SideBins sb;
    const std::size_t kept = band_points(ws.cloud, cw, side, lift, sb, scratch);
    count_on_face(side.bins, scratch.first(kept), sb);
    int observed = 0;
    // Each camera's verdict weighs with the bins it saw.
    const Underside v = side_verdict(side.bins, sb, observed);
    if (v == Underside::Blocks) blocks += observed;
    if (v == Underside::Flat) flat += observed;
  }
  return blocks == 0 && flat == 0 ? Underside::Unknown : blocks >= flat ? Underside::Blocks : Underside::Flat;
}

}  // namespace palvol
