// The pipeline's orchestration: create() sizes the buffers, set_geometry() takes a calibration,
// measure() runs the steps (steps.hpp, one file each) in order and times them.
#include "palvol/pipeline/pipeline.hpp"

#include "palvol/base/numeric.hpp"
#include "steps.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstring>
#include <span>
#include <string>

namespace palvol {

namespace {

using Clock = std::chrono::steady_clock;
float ms_between(Clock::time_point t0, Clock::time_point t1) { return std::chrono::duration<float, std::milli>(t1 - t0).count(); }

Grid2 make_grid(const Box3& wv, float cell) {
  Grid2 g;
  g.cell = cell;
  g.origin = Eigen::Vector2f(wv.min.x(), wv.min.y());
  g.nx = static_cast<int>(std::ceil((wv.max.x() - wv.min.x()) / cell));
  g.ny = static_cast<int>(std::ceil((wv.max.y() - wv.min.y()) / cell));
  return g;
}

// What create() refuses of a configuration, or an empty string.
std::string config_error(const ArchGeometry& g, const PipelineConfig& c) {
  if (g.camera_count <= 0 || g.camera_count > kMaxCameras)
    return "pipeline: expected 1 to " + std::to_string(kMaxCameras) + " cameras, got " + std::to_string(g.camera_count);
  const Box3& wv = c.working_volume;
  for (int i = 0; i < 3; ++i)
    if (!(wv.max[i] > wv.min[i])) return "pipeline: working_volume: max must exceed min on every axis";
  auto positive = [](float v) { return std::isfinite(v) && v > 0; };
  if (!positive(c.cluster_tolerance_m) || !positive(c.voxel_cell_m) || !positive(c.planes_pixel_m) ||
      !positive(c.heightmap_cell_m) || !positive(c.planes_bin_m) ||
      !(c.overhang_allowance_m >= 0 && c.overhang_allowance_m <= 0.5f))
    return "pipeline: cell sizes must be positive, overhang_allowance_m 0-0.5 m";
  if (c.pallet_type_count < 1 || c.pallet_type_count > kMaxPalletTypes)
    return "pipeline: expected 1 to " + std::to_string(kMaxPalletTypes) + " pallet types, got " +
           std::to_string(c.pallet_type_count);
  for (int i = 0; i < c.pallet_type_count; ++i) {
    const PalletType& t = c.pallet_types[static_cast<std::size_t>(i)];
    if (!(t.width_m >= 0.2f && t.length_m >= t.width_m && t.length_m <= 2.5f && t.height_m > 0 && t.height_m <= 0.3f))
      return "pipeline: pallet type \"" + t.name + "\": expected 0.2 m <= width <= length <= 2.5 m and 0 < height <= 0.3 m";
  }
  if (!(c.drift_bound_mm > 0)) return "pipeline: drift_bound_mm must be positive";
  if (c.planes_min_points < 1 || c.min_cluster_points < 1 || c.heightmap_min_region_cells < 1)
    return "pipeline: planes_min_points, min_cluster_points and heightmap_min_region_cells must be at least 1";
  if (c.cluster_tolerance_m < 0.005f || c.voxel_cell_m < 0.002f || c.planes_pixel_m < 0.001f || c.heightmap_cell_m < 0.001f)
    return "pipeline: a cell size is below its minimum (cluster 5 mm, voxel 2 mm, pixels 1 mm)";
  for (int i = 0; i < g.camera_count; ++i) {
    const Intrinsics& k = g.cameras[static_cast<std::size_t>(i)].intrinsics;
    if (k.width <= 0 || k.height <= 0 || k.width > 16384 || k.height > 16384)
      return "pipeline: camera " + g.cameras[static_cast<std::size_t>(i)].name + ": bad image size";
  }
  return {};
}

// Each camera's per-pixel and per-column buffers, the cloud (one point per pixel at most) and
// the reflection filter's images (the ToF cameras' largest width and height).
void size_cameras(const ArchGeometry& g, Pipeline::Workspace& ws) {
  std::size_t total_pixels = 0;
  int widest_top = 0, tallest_top = 0;
  for (int i = 0; i < g.camera_count; ++i) {
    const Intrinsics& k = g.cameras[static_cast<std::size_t>(i)].intrinsics;
    CameraWork& cw = ws.cams[static_cast<std::size_t>(i)];
    cw.width = k.width;
    cw.height = k.height;
    const std::size_t n = static_cast<std::size_t>(k.width) * k.height;
    cw.labels.assign(n, PixelLabel::NoData);
    cw.bottom_edge.assign(static_cast<std::size_t>(k.width), kNaN);
    cw.bottom_x.assign(static_cast<std::size_t>(k.width), 0.0f);
    cw.bottom_y.assign(static_cast<std::size_t>(k.width), 0.0f);
    cw.bottom_v.assign(static_cast<std::size_t>(k.width), 0);
    cw.bottom_dz.assign(static_cast<std::size_t>(k.width), 0.0f);
    cw.run.assign(static_cast<std::size_t>(k.width), 0);
    cw.row_x.resize(static_cast<std::size_t>(k.width));
    cw.row_y.resize(static_cast<std::size_t>(k.width));
    cw.row_z.resize(static_cast<std::size_t>(k.width));
    cw.row_keep.assign((static_cast<std::size_t>(k.width) + 7) / 8 * 8, 0);
    cw.xn.resize(static_cast<std::size_t>(k.width));
    cw.yn.resize(static_cast<std::size_t>(k.height));
    total_pixels += n;
    ws.deck_samples.resize(ws.deck_samples.size() + static_cast<std::size_t>(k.width));
    ws.deck_cam.resize(ws.deck_samples.size());
    ws.deck_u.resize(ws.deck_samples.size());
    if (g.cameras[static_cast<std::size_t>(i)].technology == Technology::TimeOfFlight) {
      widest_top = std::max(widest_top, k.width);
      tallest_top = std::max(tallest_top, k.height);
    }
  }
  Cloud& cl = ws.cloud;
  cl.x.resize(total_pixels);
  cl.y.resize(total_pixels);
  cl.z.resize(total_pixels);
  cl.pix.resize(total_pixels);
  cl.flags.resize(total_pixels);
  cl.sigma.resize(total_pixels);
  cl.vox.resize(total_pixels);
  const std::size_t tof_n = static_cast<std::size_t>(widest_top) * tallest_top;
  ws.refl_low.resize(tof_n);
  ws.refl_closed.resize(tof_n);
  ws.tof_point.resize(tof_n);
  ws.refl_scratch.resize(tof_n);
}

// The clustering's voxel grid and its books (at most max_voxels occupied voxels).
std::string size_voxels(const PipelineConfig& c, Pipeline::Workspace& ws) {
  const Box3& wv = c.working_volume;
  VoxelGrid& vg = ws.voxels;
  vg.cell = c.cluster_tolerance_m;
  vg.origin = wv.min;
  vg.nx = static_cast<int>(std::ceil((wv.max.x() - wv.min.x()) / vg.cell));
  vg.ny = static_cast<int>(std::ceil((wv.max.y() - wv.min.y()) / vg.cell));
  vg.nz = static_cast<int>(std::ceil((wv.max.z() - wv.min.z()) / vg.cell));
  const std::size_t nvox = static_cast<std::size_t>(vg.nx) * vg.ny * vg.nz;
  // At most 2^24 voxels: their linear indices are computed in floats (voxel_indices), exact to 2^24.
  if (nvox > (std::size_t{1} << 24))
    return "pipeline: working volume / cluster_tolerance_m gives " + std::to_string(nvox) +
           " voxels; at most 16777216 (a larger cluster_tolerance_m or a smaller working_volume)";
  vg.slot.assign(nvox, -1);
  if (c.max_voxels < 1024) return "pipeline: max_voxels must be at least 1024";
  const std::size_t max_occ = std::min({nvox, ws.cloud.x.size(), static_cast<std::size_t>(c.max_voxels)});
  vg.occupied.resize(max_occ);
  vg.parent.resize(max_occ);
  vg.points.resize(max_occ);
  vg.is_load.resize(max_occ);
  vg.over_pallet.resize(max_occ);
  vg.z_lo.resize(max_occ);
  vg.z_hi.resize(max_occ);
  vg.z_over.resize(max_occ);
  return {};
}

// The volume methods' grids over the working volume's footprint.
void size_volume_grids(const PipelineConfig& c, Pipeline::Workspace& ws) {
  const Box3& wv = c.working_volume;
  ws.vcol = make_grid(wv, c.voxel_cell_m);
  ws.vcol_top.resize(ws.vcol.size());
  ws.vcol_sum.resize(ws.vcol.size());
  ws.vcol_n.resize(ws.vcol.size());
  ws.vcol_mask.resize(ws.vcol.size());

  ws.pimg = make_grid(wv, c.planes_pixel_m);
  ws.plane_hist.resize(static_cast<std::size_t>(std::ceil((wv.max.z() - wv.min.z()) / c.planes_bin_m)) + 2);
  ws.plane_mask.resize(ws.pimg.size());
  ws.plane_closed.resize(ws.pimg.size());
  ws.plane_scratch.resize(ws.pimg.size());

  ws.hmap = make_grid(wv, c.heightmap_cell_m);
  const std::size_t hn = ws.hmap.size();
  ws.hm_cells.assign(hn, Pipeline::Workspace::HmCell{});
  ws.hm_height.resize(hn);
  ws.hm_sigma.resize(hn);
  ws.hm_mask.resize(hn);
  ws.hm_scratch.resize(hn);
  ws.hm_observed.resize(hn);
  ws.hm_top_cover.resize(hn);
  ws.hm_samples.resize(hn);
  ws.hm_labels.resize(hn);
  ws.hm_queue.resize(hn);
  ws.hm_values.resize(hn);
  ws.hm_dirty = {0, ws.hmap.nx, 0, ws.hmap.ny};
  ws.face_points.resize(4u << 16);

  ws.occ_grid = make_grid(wv, kOccupancyCell);
  ws.occ.resize(ws.occ_grid.size());
  ws.floor_seen.resize(ws.occ_grid.size());
  ws.occ_points.resize(ws.occ_grid.size());
  ws.floor_points.resize(ws.occ_grid.size());
  ws.occ_x.resize(ws.occ_grid.size());
  ws.occ_y.resize(ws.occ_grid.size());
  ws.fit_side = outline_fit_side(c);
  ws.fit_table.resize(static_cast<std::size_t>(ws.fit_side + 1) * static_cast<std::size_t>(ws.fit_side + 1));
  ws.edge_points.resize(ws.deck_samples.size());
  ws.face_values.resize(1u << 16);

  const int tallest = std::max({ws.vcol.ny, ws.pimg.ny, ws.hmap.ny});
  ws.rect_points.resize(static_cast<std::size_t>(4 * tallest + 1));
  ws.rect_hull.resize(static_cast<std::size_t>(4 * tallest + 2));
}

// The report views must never show a previous load: the height map starts empty. Only where the
// last measurements wrote: the rest is still empty.
void clear_height_map(Pipeline::Workspace& ws) {
  for (int y = ws.hm_dirty.y0; y < ws.hm_dirty.y1; ++y) {
    const std::size_t row = static_cast<std::size_t>(y) * ws.hmap.nx;
    std::fill(ws.hm_height.begin() + static_cast<std::ptrdiff_t>(row + ws.hm_dirty.x0),
              ws.hm_height.begin() + static_cast<std::ptrdiff_t>(row + ws.hm_dirty.x1), kNaN);
    std::fill(ws.hm_mask.begin() + static_cast<std::ptrdiff_t>(row + ws.hm_dirty.x0),
              ws.hm_mask.begin() + static_cast<std::ptrdiff_t>(row + ws.hm_dirty.x1), std::uint8_t{0});
  }
}

// One frame per camera, each of its camera's size (colour and intensity too, where present).
bool frames_fit(std::span<const FrameView> frames, const ArchGeometry& g, const Pipeline::Workspace& ws) {
  if (static_cast<int>(frames.size()) != g.camera_count) return false;
  for (int i = 0; i < g.camera_count; ++i) {
    const FrameView& f = frames[static_cast<std::size_t>(i)];
    const CameraWork& cw = ws.cams[static_cast<std::size_t>(i)];
    if (f.depth.width != cw.width || f.depth.height != cw.height || f.depth.data == nullptr ||
        (!f.color.empty() && (f.color.width != cw.width || f.color.height != cw.height)) ||
        (!f.intensity.empty() && (f.intensity.width != cw.width || f.intensity.height != cw.height)))
      return false;
  }
  return true;
}

// Step 6: the chosen volume methods, each timed. MinDist of Algorithms 2 and 3 is `base`; the
// height map measures from the deck.
void measure_volume(const PipelineConfig& cfg, const ArchGeometry& g, Pipeline::Workspace& ws, MethodMask methods, float base,
                    float deck, Measurement& out) {
  if (methods & method_bit(VolumeMethod::Voxel)) {
    const auto s = Clock::now();
    voxel_method(cfg, ws, base, out.methods[0]);
    out.methods[0].time_ms = ms_between(s, Clock::now());
  }
  if (methods & method_bit(VolumeMethod::Planes)) {
    const auto s = Clock::now();
    planes_method(cfg, g, ws, base, out.methods[1]);
    out.methods[1].time_ms = ms_between(s, Clock::now());
  }
  if (methods & method_bit(VolumeMethod::HeightMap)) {
    const auto s = Clock::now();
    heightmap_method(cfg, g, ws, deck, out.methods[2], out.reasons);
    out.methods[2].time_ms = ms_between(s, Clock::now());
  }
}

}  // namespace

const char* method_name(VolumeMethod m) {
  switch (m) {
    case VolumeMethod::Voxel: return "voxel";
    case VolumeMethod::Planes: return "planes";
    case VolumeMethod::HeightMap: return "heightmap";
  }
  return "?";
}

const char* deck_source_name(DeckSource s) {
  switch (s) {
    case DeckSource::Assumed: return "assumed";
    case DeckSource::SideFaces: return "side-faces";
    case DeckSource::TopRim: return "top-rim";
  }
  return "?";
}

const char* quality_text(std::uint32_t reasons, std::span<char> buf) {
  static constexpr struct {
    std::uint32_t bit;
    const char* name;
  } kNames[] = {{kNoLoad, "no-load"},
                {kTooFewPoints, "too-few-points"},
                {kLoadOutOfView, "load-out-of-view"},
                {kFootprintPartlyUnseen, "footprint-partly-unseen"},
                {kDeckAssumed, "deck-assumed"},
                {kCameraNoData, "camera-no-data"},
                {kAmbiguousLoad, "ambiguous-load"},
                {kFrameMismatch, "frame-mismatch"},
                {kTooManyVoxels, "too-many-voxels"},
                {kCalibrationDrift, "calibration-drift"}};
  if (buf.empty()) return "";
  std::size_t n = 0;
  buf[0] = '\0';
  for (const auto& e : kNames) {
    if (!(reasons & e.bit)) continue;
    const std::size_t len = std::strlen(e.name);
    if (n + len + 2 >= buf.size()) break;
    if (n > 0) buf[n++] = ',';
    std::memcpy(buf.data() + n, e.name, len);
    n += len;
    buf[n] = '\0';
  }
  return buf.data();
}

Pipeline::Pipeline(const ArchGeometry& g, const PipelineConfig& c)
    : config_(c), geometry_(g), ws_(std::make_unique<Workspace>()) {}
Pipeline::Pipeline(Pipeline&&) noexcept = default;
Pipeline& Pipeline::operator=(Pipeline&&) noexcept = default;
Pipeline::~Pipeline() = default;

Result<Pipeline> Pipeline::create(const ArchGeometry& g, const PipelineConfig& c) {
  if (std::string e = config_error(g, c); !e.empty()) return fail(e);
  Pipeline p(g, c);
  Workspace& ws = *p.ws_;
  size_cameras(g, ws);
  if (std::string e = size_voxels(c, ws); !e.empty()) return fail(e);
  size_volume_grids(c, ws);
  size_pose_check(c, g, ws);
  if (auto r = p.set_geometry(g); !r) return std::unexpected(r.error());
  return p;
}

Result<> Pipeline::set_geometry(const ArchGeometry& g) {
  if (g.camera_count != geometry_.camera_count) return fail("pipeline: the new geometry has a different number of cameras");
  const Eigen::Isometry3d floor = g.ground.floor_from_world();
  for (int i = 0; i < g.camera_count; ++i) {
    const CameraModel& m = g.cameras[static_cast<std::size_t>(i)];
    const CameraModel& old = geometry_.cameras[static_cast<std::size_t>(i)];
    if (m.intrinsics.width != old.intrinsics.width || m.intrinsics.height != old.intrinsics.height ||
        m.technology != old.technology)
      return fail("pipeline: camera " + m.name + " changed its resolution or technology");
    if (!(m.intrinsics.fx > 0) || !(m.intrinsics.fy > 0)) return fail("pipeline: camera " + m.name + ": fx, fy must be positive");
  }
  // Every camera checked: only now change anything, so a refused geometry leaves the old one whole.
  for (int i = 0; i < g.camera_count; ++i) {
    const CameraModel& m = g.cameras[static_cast<std::size_t>(i)];
    CameraWork& cw = ws_->cams[static_cast<std::size_t>(i)];
    const Eigen::Isometry3d T = floor * m.camera_to_world;
    cw.R = T.linear().cast<float>();
    cw.t = T.translation().cast<float>();
    cw.looks_down = cw.R(2, 2) < -0.9f;
    cw.fy = static_cast<float>(m.intrinsics.fy);
    for (int u = 0; u < m.intrinsics.width; ++u)
      cw.xn[static_cast<std::size_t>(u)] = static_cast<float>((u - m.intrinsics.cx) / m.intrinsics.fx);
    for (int v = 0; v < m.intrinsics.height; ++v)
      cw.yn[static_cast<std::size_t>(v)] = static_cast<float>((v - m.intrinsics.cy) / m.intrinsics.fy);
  }
  geometry_ = g;
  return {};
}

ImageView<const PixelLabel> Pipeline::labels(int camera) const {
  const CameraWork& cw = ws_->cams[static_cast<std::size_t>(camera)];
  return {cw.labels.data(), cw.width, cw.height, cw.width};
}
ImageView<const float> Pipeline::height_map() const { return {ws_->hm_height.data(), ws_->hmap.nx, ws_->hmap.ny, ws_->hmap.nx}; }
imgproc::ConstMask Pipeline::footprint() const { return {ws_->hm_mask.data(), ws_->hmap.nx, ws_->hmap.ny, ws_->hmap.nx}; }

void Pipeline::measure(std::span<const FrameView> frames, MethodMask methods, Measurement& out) {
  const auto t0 = Clock::now();
  out = Measurement{};
  out.camera_count = geometry_.camera_count;
  Workspace& ws = *ws_;
  clear_height_map(ws);
  ws.cloud.size = 0;
  ws.load_begin.fill(0);
  if (!frames_fit(frames, geometry_, ws)) {
    out.reasons |= kFrameMismatch;
    return;
  }
  // Steps 1-2: deprojection (§4) and ground removal (§3.1).
  deproject(config_, geometry_, frames, ws, out);
  const auto t1 = Clock::now();
  // Step 3: the pallet located and its deck measured (ours), then pallet removal (§3.2).
  locate_pallet(config_, geometry_, ws, out);
  const float deck = deck_height(config_, geometry_, ws, out);
  remove_pallet(config_, geometry_, ws, deck + config_.deck_margin_m);
  const auto t2 = Clock::now();
  // Step 4: the reflection filter (§3.3, Algorithm 1).
  remove_reflections(config_, geometry_, ws, out);
  const auto t3 = Clock::now();
  // Step 5: clustering (§3.2); the load's points to the cloud's front.
  out.load_points = cluster(config_, ws, out);
  const float min_dist = gather_load(config_, geometry_, ws, out);
  const auto t4 = Clock::now();
  // Step 6: volume (§5). MinDist of Algorithms 2 and 3 is "the face of the pallet where the
  // merchandise is stacked", which the paper finds as the lowest remaining point; with the deck
  // measured we take the deck itself, since the noise-aware cut leaves the lowest point 2-3 cm
  // above it.
  if (!(out.reasons & kNoLoad))
    measure_volume(config_, geometry_, ws, methods, out.deck_estimated() || ws.pallet.found ? deck : min_dist, deck, out);
  for (int m = kMethodCount - 1; m >= 0; --m)
    if (out.methods[static_cast<std::size_t>(m)].computed) {
      out.best = static_cast<VolumeMethod>(m);
      break;
    }
  const auto t5 = Clock::now();
  // Step 6d: where the load stands on the pallet (ours).
  place_on_pallet(config_, ws, out);
  const auto t5b = Clock::now();
  // Step 7: the cameras' poses checked (ours).
  if (config_.pose_check) check_poses(config_, geometry_, frames, ws, out);
  const auto t6 = Clock::now();
  out.times.deproject_ms = ms_between(t0, t1);
  out.times.pallet_ms = ms_between(t1, t2);
  out.times.reflection_ms = ms_between(t2, t3);
  out.times.cluster_ms = ms_between(t3, t4);
  out.times.volume_ms = ms_between(t4, t5);
  out.times.placement_ms = ms_between(t5, t5b);
  out.times.pose_ms = ms_between(t5b, t6);
  out.times.total_ms = ms_between(t0, t6);
}

}  // namespace palvol
