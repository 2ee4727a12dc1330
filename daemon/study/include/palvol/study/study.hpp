// The sensor study behind `palvol study`: characterising a depth camera as the paper's §2 does
// (Figs. 4-11). Precision is the per-pixel standard deviation of depth over N frames of a static
// scene, accuracy the mean error against a known flat target, interference the change of both when
// another emitter runs; the sweep does the same on the simulator. Numbers only: the pictures are
// palvol/report/study_pictures.hpp's. Tool path: allocates per study, never on the measuring path.
#pragma once

#include "palvol/base/result.hpp"
#include "palvol/hal/arch.hpp"
#include "palvol/hal/capture.hpp"
#include "palvol/hal/sim/scene.hpp"

#include <Eigen/Core>

#include <cstdint>
#include <filesystem>
#include <optional>
#include <string>
#include <vector>

namespace palvol::study {

// A known flat target. Either a plane perpendicular to the optical axis at `distance_m` (the
// paper's set-up, §2.1: "the error between the z-axis value and the real distance"), or a world
// plane a·x + b·y + c·z + d = 0 (the capture format's convention for ground_plane).
struct Target {
  std::optional<double> distance_m;
  std::optional<Eigen::Vector4d> world_plane;
  // A pixel belongs to the target when its mean depth lies within this share of the plane's
  // depth; pixels that see the background instead are left out.
  double tolerance = 0.10;
};

// Parses "a,b,c,d" (normalised so that (a, b, c) is a unit vector).
[[nodiscard]] Result<Eigen::Vector4d> parse_plane(const std::string& text);

// Per-pixel running mean and variance of depth (Welford), fixed memory: one slot per pixel, no
// frame buffer, so 100 frames (the paper's count) cost the same memory as 2.
class PixelStats {
 public:
  void reset(int width, int height, bool with_amplitude);
  // depth in mm (0 = no data); amplitude may be empty.
  void add(const std::uint16_t* depth, const std::uint16_t* amplitude);
  [[nodiscard]] int width() const { return w_; }
  [[nodiscard]] int height() const { return h_; }
  [[nodiscard]] int frames() const { return frames_; }
  [[nodiscard]] std::uint32_t count(std::size_t i) const { return n_[i]; }
  [[nodiscard]] double mean(std::size_t i) const { return mean_[i]; }
  [[nodiscard]] double variance(std::size_t i) const { return n_[i] > 1 ? m2_[i] / (n_[i] - 1) : 0.0; }  // sample
  [[nodiscard]] double m2(std::size_t i) const { return m2_[i]; }
  [[nodiscard]] double amplitude(std::size_t i) const { return amp_.empty() ? 0.0 : amp_[i]; }
  [[nodiscard]] bool has_amplitude() const { return !amp_.empty(); }

 private:
  int w_ = 0, h_ = 0, frames_ = 0;
  std::vector<std::uint32_t> n_;
  std::vector<double> mean_, m2_, amp_;
};

struct RegionStats {
  int pixels = 0;
  double mean_sigma_mm = 0;  // the paper's Fig. 4 statistic: mean of the per-pixel σ
  double median_sigma_mm = 0;
};

// What `palvol study precision` reports, with the per-pixel maps behind it.
struct Precision {
  std::string camera;
  Technology technology = Technology::StructuredLight;
  CameraModel model;
  int frames = 0;
  int width = 0, height = 0;
  // Per pixel (row-major): mean depth and σ in mm (NaN without ≥ 2 samples); the mask of the
  // analysed pixels (the target's, or every pixel with data) and of contour pixels among them.
  std::vector<float> mean_mm, sigma_mm, expected_mm;  // expected: the target's depth, NaN off it
  std::vector<std::uint8_t> analysed, contour, ever_dropped;
  std::vector<float> amplitude;                         // mean ToF amplitude, empty for structured light
  std::vector<std::uint32_t> count;                     // samples (frames with data) per pixel
  Eigen::Vector4d plane_cam = Eigen::Vector4d::Zero();  // the target, camera frame, when has_target
  // Summary over the analysed pixels.
  RegionStats all, centre, border, interior, contours;
  int pixels_with_data = 0;  // ≥ 2 samples, anywhere in the image
  double dropout_pct = 0;    // analysed pixels that lack data in at least one frame
  bool has_target = false;
  double target_depth_mm = 0;  // mean of the target's depth over its pixels
  double mean_error_mm = 0;    // accuracy: mean of (mean depth - true depth), signed
  double rms_error_mm = 0;     // over every sample: sqrt(mean(bias² + variance))
  double mean_amplitude = 0;   // ToF only, over the analysed pixels
};

// Accumulates the captures of one camera, one at a time (each is read, added and dropped).
class PrecisionStudy {
 public:
  // `camera` empty: the capture must have exactly one camera.
  explicit PrecisionStudy(std::string camera = {}) : camera_(std::move(camera)) {}
  [[nodiscard]] Result<> add(const Capture& capture, const std::string& source);
  [[nodiscard]] Result<> add_file(const std::filesystem::path& dir);
  [[nodiscard]] int frames() const { return stats_.frames(); }
  // Fails with fewer than 2 frames, or when a target is given that no pixel sees.
  [[nodiscard]] Result<Precision> finish(const std::optional<Target>& target) const;

 private:
  std::string camera_;
  std::optional<CameraModel> model_;
  std::string first_source_;
  PixelStats stats_;
};

// Reads CAPTURES... (directories) into one study.
[[nodiscard]] Result<Precision> precision_of(const std::vector<std::string>& dirs, const std::string& camera,
                                             const std::optional<Target>& target);

// The same camera alone and with another emitter running (paper §2.2, Figs. 7-11).
struct Interference {
  Precision alone, together;
  std::vector<float> sigma_change_mm;                // together - alone, per pixel (NaN where either lacks data)
  double sigma_alone_mm = 0, sigma_together_mm = 0;  // mean σ over pixels analysed in both
  double sigma_change_pct = 0;
  double dropout_alone_pct = 0, dropout_together_pct = 0;
  double mean_depth_change_mm = 0;  // accuracy change: mean over common pixels of the mean depth change
  double affected_pct = 0;          // share of the common pixels in blocks where σ or dropout rose
  int common_pixels = 0;
  std::vector<std::uint8_t> affected;                                        // per pixel, 1 in an affected block
  int affected_u0 = 0, affected_u1 = -1, affected_v0 = 0, affected_v1 = -1;  // bounding box
  bool found = false;
};

// Compares two studies of the same camera. Blocks of 16 x 16 pixels are tested: a block is
// affected when its pooled variance rises by more than 20 % and beyond chance (F test), or when
// its share of dropping pixels rises by more than 5 points beyond chance.
[[nodiscard]] Result<Interference> compare(Precision alone, Precision together);

// --- The sweep on the simulator (Figs. 4 and 6) --------------------------------------------

// One camera of the paper's kind (the Xtion's or the SR4000's model from paper_arch())
// standing 1.5 m above the floor, looking horizontally at a flat box whose front face is
// `distance_m` away and covers the central 60 % of the field of view (so there are contours).
[[nodiscard]] Arch target_arch(Technology technology, double distance_m);
[[nodiscard]] sim::Scene target_scene(const Arch& arch, sim::MaterialId material, double distance_m);

struct SweepPoint {
  Technology technology = Technology::StructuredLight;
  sim::MaterialId material = sim::MaterialId::Cardboard;
  double distance_m = 0;
  int frames = 0;
  bool seen = false;    // false: no pixel of the target had data (out of range, too dark)
  int pixels = 0;       // target pixels with data
  double sigma_mm = 0;  // mean per-pixel σ over the target (Fig. 4)
  double median_sigma_mm = 0;
  double interior_sigma_mm = 0;  // away from the target's contours
  double model_sigma_mm = 0;     // what the simulator's noise model claims for the same pixels
  double mean_error_mm = 0;      // Fig. 6
  double dropout_pct = 0;
  Precision precision;  // kept only when asked (tests)
};

// Renders `frames` captures (seeds first_seed...) of the target and studies them.
[[nodiscard]] SweepPoint sweep_point(Technology technology, sim::MaterialId material, double distance_m, int frames,
                                     std::uint64_t first_seed = 1, bool keep_maps = false);

// The noise the simulator claims for a pixel of the study: Nguyen's σz for structured light; for
// ToF tof_sigma_range of the pixel's measured mean amplitude, as depth (range σ times cos of the
// off-axis angle). NaN where the pixel has no data.
[[nodiscard]] double model_sigma_mm(const Precision& p, std::size_t pixel);

}  // namespace palvol::study
