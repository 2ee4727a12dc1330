// palvol simulate --random and palvol bench accuracy --random (docs/simulator.md, "Random scenes").
#include "random_bench.hpp"
#include "progress.hpp"

#include "palvol/base/numeric.hpp"
#include "palvol/hal/sim/random_scene.hpp"
#include "palvol/hal/sim/renderer.hpp"
#include "palvol/platform/files.hpp"

#include <nlohmann/json.hpp>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <iostream>
#include <map>
#include <numbers>
#include <numeric>
#include <span>
#include <thread>

namespace palvol::cli {

namespace {

// The arch as an arch file (docs/arch-format.md) that load_arch reads back to the same cameras.
std::string arch_toml(const Arch& a) {
  auto num = [](double v) { return format_number(v); };
  auto vec = [&](const Eigen::Vector3d& v) { return "[" + num(v.x()) + ", " + num(v.y()) + ", " + num(v.z()) + "]"; };
  std::string s = "# Drawn by palvol simulate --random (docs/simulator.md, \"Random scenes\").\n";
  s += "name = \"" + a.name + "\"\n\n[working_volume]\n";
  const Box3& wv = a.working_volume;
  s += "min_m = " + vec(wv.min.cast<double>()) + "\nmax_m = " + vec(wv.max.cast<double>()) + "\n";
  for (const ArchCamera& c : a.cameras) {
    const auto& k = c.model.intrinsics;
    const Pose& p = c.model.camera_to_world;
    const double hfov = 2.0 * std::atan((k.width / 2.0) / k.fx) * 180.0 / std::numbers::pi;
    const double vfov = 2.0 * std::atan((k.height / 2.0) / k.fy) * 180.0 / std::numbers::pi;
    const bool sl = c.model.technology == Technology::StructuredLight;
    s += "\n[[camera]]\nname = \"" + c.model.name + "\"\ntechnology = \"" + (sl ? "structured_light" : "tof") + "\"\n";
    s += "width = " + std::to_string(k.width) + "\nheight = " + std::to_string(k.height) + "\n";
    s += "fov_deg = [" + num(hfov) + ", " + num(vfov) + "]\n";
    s += std::string("color = ") + (c.model.has_color ? "true" : "false") + "\n";
    s += std::string("intensity = ") + (c.model.has_intensity ? "true" : "false") + "\n";
    s += "position_m = " + vec(p.translation()) + "\n";
    s += "look_at_m = " + vec(p.translation() + p.linear().col(2)) + "\n";
    s += "image_down = " + vec(p.linear().col(1)) + "\n";
    s += "range_m = [" + num(c.min_range_m) + ", " + num(c.max_range_m) + "]\n";
    if (sl) s += "baseline_m = " + num(c.baseline_m) + "\n";
  }
  return s;
}

// The pallet the pipeline found against the scene's: its type's size (either way round), then its
// centre within 5 cm and its sides within 3 degrees.
enum class PalletFit : std::uint8_t { Right, Misplaced, WrongSize, NotFound };
constexpr int kPalletFitCount = 4;
const char* pallet_fit_name(PalletFit f) {
  switch (f) {
    case PalletFit::Right: return "right";
    case PalletFit::Misplaced: return "misplaced";
    case PalletFit::WrongSize: return "wrong size";
    case PalletFit::NotFound: return "not found";
  }
  return "?";
}

PalletFit pallet_fit(const Measurement& m, const PipelineConfig& cfg, const sim::PalletOutline& truth) {
  if (m.pallet_type < 0) return PalletFit::NotFound;
  const PalletType& t = cfg.pallet_types[static_cast<std::size_t>(m.pallet_type)];
  const double l = t.length_m, w = t.width_m;
  const bool same = std::abs(l - truth.length_m) < 0.02 && std::abs(w - truth.width_m) < 0.02;
  const bool turned = std::abs(w - truth.length_m) < 0.02 && std::abs(l - truth.width_m) < 0.02;
  if (!same && !turned) return PalletFit::WrongSize;
  // The sides' directions agree modulo a quarter turn (a square or turned type) or a half turn.
  const double period = same && turned ? std::numbers::pi / 2 : std::numbers::pi;
  double dyaw = std::remainder(m.pallet_yaw_rad - truth.yaw_rad - (same ? 0.0 : std::numbers::pi / 2), period);
  const double off = (m.pallet_centre.cast<double>() - truth.center).norm();
  return off <= 0.05 && std::abs(dyaw) <= 3.0 * std::numbers::pi / 180 ? PalletFit::Right : PalletFit::Misplaced;
}

// One random scene measured with all three methods.
struct SceneResult {
  std::uint64_t seed = 0;
  sim::ArchClass arch_class = sim::ArchClass::Three;
  std::string description;
  double true_volume_m3 = 0;
  bool expect_valid = true;
  std::vector<std::string> expect_reasons;
  bool valid = true;
  std::uint32_t reasons = 0;
  VolumeMethod best = VolumeMethod::HeightMap;
  bool computed[kMethodCount] = {};
  bool looks_down = false;  // a camera of the arch looks down (projecting planes needs one)
  TruthError err[kMethodCount];
  // --knock: the knock drawn (camera -1: none), what the pose check said, and the reported
  // method's error on the same scene rendered without the knock.
  sim::Knock knock;
  int drift_camera = -1;
  bool idle_flagged = false;  // the check between pallets (the empty arch) said calibration-drift
  TruthError unknocked[kMethodCount];
  double render_ms = 0, measure_ms = 0;
  std::string error;  // the pipeline could not be made for this arch
  // Where the error comes from: the pallet found against the scene's, and the deck's height.
  PalletFit pallet = PalletFit::NotFound;
  double deck_err_mm = kNaN;
  std::string pallet_type;  // the type found ("-": none)
  DeckSource deck_source = DeckSource::Assumed;
};

// The scene's capture, rendered by `arch` (the knocked one, for a knock).
Capture render(const sim::Scene& scene, const Arch& arch, std::uint64_t seed) {
  sim::ArchRenderer renderer(arch);
  Capture capture;
  renderer.render(scene, seed, capture);
  return capture;
}

void measure(Pipeline& pipeline, const Capture& capture, Measurement& m) {
  std::vector<FrameView> frames;
  for (const auto& c : capture.cameras) frames.push_back(c.view());
  pipeline.measure(frames, kAllMethods, m);
}

SceneResult run_one(std::uint64_t seed, bool effects_none, bool knock) {
  SceneResult r;
  r.seed = seed;
  const auto t0 = std::chrono::steady_clock::now();
  sim::RandomScene rs = sim::draw_random_scene(seed);
  if (effects_none) rs.arch.effects = SensorEffects::none();
  r.arch_class = rs.draw.arch_class;
  r.description = rs.scene.description;
  const Truth& t = rs.scene.truth;
  r.true_volume_m3 = t.volume_m3;
  r.expect_valid = t.expect_valid.value_or(true);
  r.expect_reasons = t.expect_reasons;
  // As the pipeline tells a camera looking down (pipeline.cpp): its axis within 26° of the vertical.
  for (const ArchCamera& c : rs.arch.cameras) r.looks_down = r.looks_down || c.model.camera_to_world.linear()(2, 2) < -0.9;
  if (knock) r.knock = sim::draw_knock(seed, rs.arch);
  Arch physical = rs.arch;  // where the cameras really are: the calibration (rs.arch) is not told
  if (r.knock.camera >= 0) {
    auto& pose = physical.cameras[static_cast<std::size_t>(r.knock.camera)].model.camera_to_world;
    pose = sim::knocked_pose(pose, r.knock);
  }
  const Capture capture = render(rs.scene, physical, seed);
  const auto t1 = std::chrono::steady_clock::now();
  auto geometry = rs.arch.geometry();
  if (!geometry) {
    r.error = geometry.error().message;
    return r;
  }
  // Its own pipeline for its own arch (each scene has another arch).
  auto pipeline = Pipeline::create(*geometry, pipeline_config_for(&rs.arch));
  if (!pipeline) {
    r.error = pipeline.error().message;
    return r;
  }
  Measurement m;
  measure(*pipeline, capture, m);
  const auto t2 = std::chrono::steady_clock::now();
  r.drift_camera = m.drift_camera;
  if (r.knock.camera >= 0) {
    Measurement clean;
    measure(*pipeline, render(rs.scene, rs.arch, seed), clean);
    for (int k = 0; k < kMethodCount; ++k) r.unknocked[k] = error_against(clean.methods[static_cast<std::size_t>(k)], t);
  }
  if (knock) {
    // Between pallets: the empty arch (the floor; the random arches have no structure of their own).
    const Capture idle = render(sim::Scene{}, physical, seed + 1);
    std::vector<FrameView> frames;
    for (const auto& c : idle.cameras) frames.push_back(c.view());
    Measurement im;
    pipeline->measure(frames, 0, im);
    r.idle_flagged = (im.reasons & kCalibrationDrift) != 0;
  }
  r.valid = m.valid();
  r.reasons = m.reasons;
  if (rs.scene.pallet) r.pallet = pallet_fit(m, pipeline->config(), *rs.scene.pallet);
  r.deck_err_mm = 1000.0 * (m.deck_height_m - rs.scene.deck_height_m);
  r.deck_source = m.deck_source;
  r.pallet_type = m.pallet_type < 0 ? "-" : pipeline->config().pallet_types[static_cast<std::size_t>(m.pallet_type)].name;
  r.best = m.best;
  for (int k = 0; k < kMethodCount; ++k) {
    r.computed[k] = m.methods[static_cast<std::size_t>(k)].computed;
    r.err[k] = error_against(m.methods[static_cast<std::size_t>(k)], t);
  }
  r.render_ms = std::chrono::duration<double, std::milli>(t1 - t0).count();
  r.measure_ms = std::chrono::duration<double, std::milli>(t2 - t1).count();
  return r;
}

std::vector<std::string> reason_names(std::uint32_t reasons) {
  char buf[256];
  std::vector<std::string> out;
  const std::string s = quality_text(reasons, buf);
  std::size_t at = 0;
  while (at < s.size()) {
    std::size_t comma = s.find(',', at);
    if (comma == std::string::npos) comma = s.size();
    std::string name = s.substr(at, comma - at);
    while (!name.empty() && name.front() == ' ') name.erase(name.begin());
    if (!name.empty()) out.push_back(name);
    at = comma + 1;
  }
  return out;
}

// Mean, 95th percentile (nearest rank) and maximum of absolute errors.
struct Figures {
  double mean = kNaN, p95 = kNaN, max = kNaN;
};
Figures figures(std::vector<double> v) {
  Figures f;
  if (v.empty()) return f;
  f.mean = std::accumulate(v.begin(), v.end(), 0.0) / static_cast<double>(v.size());
  const std::size_t rank = static_cast<std::size_t>(std::ceil(0.95 * static_cast<double>(v.size()))) - 1;
  std::nth_element(v.begin(), v.begin() + static_cast<std::ptrdiff_t>(rank), v.end());
  f.p95 = v[rank];
  f.max = *std::max_element(v.begin(), v.end());
  return f;
}

// The error figures of one method over a set of scenes: over the scenes valid in truth, with the
// values the pipeline reported, flagged or not, computed or not (a method not computed reports
// zeros: -100 %). Only projecting planes on an arch without a camera looking down, where it
// cannot be computed, is counted apart (not_computed).
struct MethodStats {
  std::vector<double> volume, length, width, height, median_src;
  int false_invalid = 0, missed_invalid = 0, not_computed = 0, scenes = 0, truth_valid = 0;
  Figures fv, fl, fw, fh;
  double median_volume = kNaN;
};

MethodStats method_stats(std::span<const SceneResult* const> rs, int k) {
  MethodStats s;
  for (const SceneResult* r : rs) {
    ++s.scenes;
    if (!r->error.empty()) continue;
    if (r->expect_valid) {
      ++s.truth_valid;
      if (!r->valid) ++s.false_invalid;
      if (static_cast<VolumeMethod>(k) == VolumeMethod::Planes && !r->looks_down) {
        ++s.not_computed;
        continue;
      }
      s.volume.push_back(std::abs(r->err[k].volume_pct));
      s.length.push_back(std::abs(r->err[k].length_mm));
      s.width.push_back(std::abs(r->err[k].width_mm));
      s.height.push_back(std::abs(r->err[k].height_mm));
    } else if (r->valid) {
      ++s.missed_invalid;
    }
  }
  s.fv = figures(s.volume), s.fl = figures(s.length), s.fw = figures(s.width), s.fh = figures(s.height);
  std::vector<double> v = s.volume;
  if (!v.empty()) s.median_volume = median_inplace(std::span<double>(v));
  return s;
}

// v to `decimals` places, so that the JSON shows 12.7 rather than 12.700000000000001.
double round_to(double v, int decimals) {
  const double scale = std::pow(10.0, decimals);
  return std::isfinite(v) ? std::round(v * scale) / scale : v;
}

nlohmann::ordered_json figures_json(const Figures& f, int decimals) {
  auto j = [&](double v) {
    return std::isfinite(v) ? nlohmann::ordered_json(round_to(v, decimals)) : nlohmann::ordered_json(nullptr);
  };
  return {{"mean", j(f.mean)}, {"p95", j(f.p95)}, {"max", j(f.max)}};
}

nlohmann::ordered_json methods_json(std::span<const SceneResult* const> rs) {
  nlohmann::ordered_json j = nlohmann::ordered_json::object();
  for (int k = 0; k < kMethodCount; ++k) {
    const MethodStats s = method_stats(rs, k);
    j[method_name(static_cast<VolumeMethod>(k))] = {
        {"volume_abs_pct", figures_json(s.fv, 2)},
        {"length_abs_mm", figures_json(s.fl, 1)},
        {"width_abs_mm", figures_json(s.fw, 1)},
        {"height_abs_mm", figures_json(s.fh, 1)},
        {"volume_abs_pct_median",
         std::isfinite(s.median_volume) ? nlohmann::ordered_json(round_to(s.median_volume, 2)) : nlohmann::ordered_json(nullptr)},
        {"false_invalid", s.false_invalid},
        {"missed_invalid", s.missed_invalid},
        {"not_computed", s.not_computed},
        {"measured", static_cast<int>(s.volume.size())},
        {"volume_over_5pct", std::count_if(s.volume.begin(), s.volume.end(), [](double v) { return v > 5.0; })},
        {"volume_over_10pct", std::count_if(s.volume.begin(), s.volume.end(), [](double v) { return v > 10.0; })}};
  }
  return j;
}

// --knock: how the pose check did (docs/calibration.md, "Drift"), for the reported method `rk`.
struct KnockStats {
  int knocked = 0, significant = 0, detected = 0, named = 0, unknocked = 0, false_alarms = 0;
  int valid_and_wrong = 0, valid_and_wrong_by_knock = 0;
  int idle_detected = 0, idle_false_alarms = 0, either = 0;  // between pallets; by either check
  // Knocks (any size) that move the result beyond tolerance against the unknocked scene's, and
  // how many of them the result itself flags, or either check.
  int harmful = 0, harmful_detected = 0, harmful_either = 0;
  double detected_pct = kNaN, false_alarm_pct = kNaN, named_pct = kNaN;
  double idle_detected_pct = kNaN, idle_false_alarm_pct = kNaN, either_pct = kNaN;
  double harmful_detected_pct = kNaN, harmful_either_pct = kNaN;
};
bool beyond_tolerance(double volume_pct, double l_mm, double w_mm, double h_mm) {
  return std::abs(volume_pct) > 1.0 || std::abs(l_mm) > 10.0 || std::abs(w_mm) > 10.0 || std::abs(h_mm) > 10.0;
}
KnockStats knock_stats(std::span<const SceneResult* const> rs, int rk) {
  KnockStats k;
  for (const SceneResult* r : rs) {
    if (!r->error.empty()) continue;
    const bool flagged = (r->reasons & kCalibrationDrift) != 0;
    if (r->knock.camera < 0) {
      ++k.unknocked;
      k.false_alarms += flagged;
      k.idle_false_alarms += r->idle_flagged;
      continue;
    }
    ++k.knocked;
    if (r->knock.significant()) {
      ++k.significant;
      k.detected += flagged;
      k.named += flagged && r->drift_camera == r->knock.camera;
      k.idle_detected += r->idle_flagged;
      k.either += flagged || r->idle_flagged;
    }
    const TruthError& e = r->err[rk];
    if (r->valid && beyond_tolerance(e.volume_pct, e.length_mm, e.width_mm, e.height_mm)) ++k.valid_and_wrong;
    const TruthError& u = r->unknocked[rk];
    const bool harm = beyond_tolerance(e.volume_pct - u.volume_pct, e.length_mm - u.length_mm, e.width_mm - u.width_mm,
                                       e.height_mm - u.height_mm);
    k.valid_and_wrong_by_knock += harm && r->valid;
    k.harmful += harm;
    k.harmful_detected += harm && flagged;
    k.harmful_either += harm && (flagged || r->idle_flagged);
  }
  auto pct = [](int a, int b) { return b > 0 ? 100.0 * a / b : kNaN; };
  k.detected_pct = pct(k.detected, k.significant);
  k.false_alarm_pct = pct(k.false_alarms, k.unknocked);
  k.named_pct = pct(k.named, k.detected);
  k.idle_detected_pct = pct(k.idle_detected, k.significant);
  k.idle_false_alarm_pct = pct(k.idle_false_alarms, k.unknocked);
  k.either_pct = pct(k.either, k.significant);
  k.harmful_detected_pct = pct(k.harmful_detected, k.harmful);
  k.harmful_either_pct = pct(k.harmful_either, k.harmful);
  return k;
}

nlohmann::ordered_json knock_json(const KnockStats& k) {
  auto j = [](double v) { return std::isfinite(v) ? nlohmann::ordered_json(round_to(v, 2)) : nlohmann::ordered_json(nullptr); };
  return {{"detected_pct", j(k.detected_pct)},
          {"false_alarm_pct", j(k.false_alarm_pct)},
          {"valid_and_wrong", k.valid_and_wrong},
          {"valid_and_wrong_by_knock", k.valid_and_wrong_by_knock},
          {"named_right_pct", j(k.named_pct)},
          {"between_pallets", {{"detected_pct", j(k.idle_detected_pct)}, {"false_alarm_pct", j(k.idle_false_alarm_pct)}}},
          {"detected_by_either_pct", j(k.either_pct)},
          {"harmful", k.harmful},
          {"harmful_detected_pct", j(k.harmful_detected_pct)},
          {"harmful_detected_by_either_pct", j(k.harmful_either_pct)},
          {"knocked", k.knocked},
          {"significant", k.significant},
          {"unknocked", k.unknocked}};
}

void print_knock(const char* title, const KnockStats& k) {
  std::printf(
      "  %-10s knocked %3d (significant %3d): detected %6.2f %%, named right %6.2f %%; false alarms %6.2f %% of %d;"
      " valid and wrong %d (by the knock itself %d)\n"
      "  %-10s between pallets: detected %6.2f %%, false alarms %6.2f %%; detected by either %6.2f %%\n"
      "  %-10s harmful (beyond 1 %% or 10 mm against the unknocked result): %d, flagged %6.2f %%, by either %6.2f %%\n",
      title, k.knocked, k.significant, k.detected_pct, k.named_pct, k.false_alarm_pct, k.unknocked, k.valid_and_wrong,
      k.valid_and_wrong_by_knock, "", k.idle_detected_pct, k.idle_false_alarm_pct, k.either_pct, "", k.harmful,
      k.harmful_detected_pct, k.harmful_either_pct);
}

void print_table(const char* title, std::span<const SceneResult* const> rs) {
  int tv = 0;
  for (const SceneResult* r : rs) tv += r->expect_valid ? 1 : 0;
  std::printf("\n%s: %zu scenes, %d valid in truth\n", title, rs.size(), tv);
  std::printf("  %-10s %6s | %8s %8s %8s %8s | %8s %8s %8s | %8s %8s | %8s %8s | %6s %6s %6s\n", "method", "n", "mean|e|%",
              "med|e|%", "p95|e|%", "max|e|%", "mean|dL|", "p95|dL|", "max|dL|", "mean|dW|", "p95|dW|", "mean|dH|", "p95|dH|",
              "f.inv", "m.inv", "n.c.");
  for (int k = 0; k < kMethodCount; ++k) {
    const MethodStats s = method_stats(rs, k);
    std::printf("  %-10s %6zu | %8.2f %8.2f %8.2f %8.2f | %8.1f %8.1f %8.1f | %8.1f %8.1f | %8.1f %8.1f | %6d %6d %6d\n",
                method_name(static_cast<VolumeMethod>(k)), s.volume.size(), s.fv.mean, s.median_volume, s.fv.p95, s.fv.max,
                s.fl.mean, s.fl.p95, s.fl.max, s.fw.mean, s.fw.p95, s.fh.mean, s.fh.p95, s.false_invalid, s.missed_invalid,
                s.not_computed);
  }
}

// Where the reported method's error comes from: the scenes valid in truth by how well the pallet
// and its deck were found (within 10 mm, 10-50 mm, over 50 mm off), with their share of the
// summed |volume error|.
constexpr const char* kDeckOff[] = {"within 10 mm", "10-50 mm off", "over 50 mm off"};
struct SourceCell {
  int n = 0;
  double sum = 0, worst = 0;
};
struct Sources {
  SourceCell cells[kPalletFitCount][3];
  double total = 0;
};
Sources error_sources(std::span<const SceneResult* const> rs, int rk) {
  Sources s;
  for (const SceneResult* r : rs) {
    if (!r->expect_valid || !r->error.empty()) continue;
    const double d = std::abs(r->deck_err_mm);
    SourceCell& c = s.cells[static_cast<int>(r->pallet)][!(d > 10.0) ? 0 : d <= 50.0 ? 1 : 2];
    const double e = std::abs(r->err[rk].volume_pct);
    ++c.n, c.sum += e, c.worst = std::max(c.worst, e), s.total += e;
  }
  return s;
}

void print_sources(const Sources& s, int rk) {
  std::printf("\nWhere the error comes from (%s; scenes valid in truth; the pallet and deck found against the scene's):\n",
              method_name(static_cast<VolumeMethod>(rk)));
  std::printf("  %-11s %-15s %6s %10s %10s %10s\n", "pallet", "deck", "scenes", "mean|e|%", "max|e|%", "share %");
  for (int f = 0; f < kPalletFitCount; ++f)
    for (int k = 0; k < 3; ++k) {
      const SourceCell& c = s.cells[f][k];
      if (c.n == 0) continue;
      std::printf("  %-11s %-15s %6d %10.2f %10.2f %10.1f\n", pallet_fit_name(static_cast<PalletFit>(f)), kDeckOff[k], c.n,
                  c.sum / c.n, c.worst, s.total > 0 ? 100.0 * c.sum / s.total : 0.0);
    }
}

nlohmann::ordered_json sources_json(const Sources& s) {
  nlohmann::ordered_json j = nlohmann::ordered_json::array();
  for (int f = 0; f < kPalletFitCount; ++f)
    for (int k = 0; k < 3; ++k) {
      const SourceCell& c = s.cells[f][k];
      if (c.n == 0) continue;
      j.push_back({{"pallet", pallet_fit_name(static_cast<PalletFit>(f))},
                   {"deck", kDeckOff[k]},
                   {"scenes", c.n},
                   {"volume_abs_pct_mean", round_to(c.sum / c.n, 2)},
                   {"volume_abs_pct_max", round_to(c.worst, 2)},
                   {"share_pct", round_to(s.total > 0 ? 100.0 * c.sum / s.total : 0.0, 1)}});
    }
  return j;
}

}  // namespace

int simulate_random(const Args& args) {
  if (args.value("scene") || args.value("arch") || args.value("seed"))
    return args.usage_error("--random SEED draws its own scene and arch (no --scene, --arch or --seed)");
  auto out = args.value("out");
  if (!out) return args.usage_error("needs --out DIR");
  auto seed = args.integer("random", 1, 0, 1'000'000'000);
  if (!seed) return args.bad(seed.error());
  auto off = effects_off(args);
  if (!off) return args.bad(off.error());
  if (auto ok = prepare_output_dir(*out, "out"); !ok) return args.bad(ok.error());
  sim::RandomScene rs = sim::draw_random_scene(static_cast<std::uint64_t>(*seed));
  if (*off) rs.arch.effects = SensorEffects::none();
  const Capture c = sim::simulate(rs.arch, rs.scene, static_cast<std::uint64_t>(*seed));
  if (auto w = write_capture(c, *out); !w) return args.failed(w.error().message);
  const std::filesystem::path arch_file = std::filesystem::path(*out) / "arch.toml";
  if (auto w = write_file_atomic(arch_file, arch_toml(rs.arch)); !w) return args.failed(w.error().message);
  const Truth& t = rs.scene.truth;
  std::string reasons;
  for (const auto& r : t.expect_reasons) reasons += (reasons.empty() ? "" : ", ") + r;
  std::printf("%s -> %s (arch: %s)\n  %s\n  truth: %.4f m3, %.0f x %.0f x %.0f mm; %s%s%s\n", rs.scene.name.c_str(), out->c_str(),
              arch_file.c_str(), t.description.c_str(), t.volume_m3, t.length_mm, t.width_mm, t.height_mm,
              t.expect_valid.value_or(true) ? "valid" : "must be flagged NOT VALID", reasons.empty() ? "" : ": ",
              reasons.c_str());
  return 0;
}

int bench_random(const Args& args) {
  if (args.value("scenes") || args.value("seeds") || args.value("arch") || args.value("calibration"))
    return args.usage_error("--random draws its own scenes and arches (no --scenes, --seeds, --arch or --calibration)");
  auto n = args.integer("random", 100, 1, 100000);
  auto first = args.integer("seed", 1, 0, 1'000'000'000);
  auto off = effects_off(args);
  for (const Error* e : {n ? nullptr : &n.error(), first ? nullptr : &first.error(), off ? nullptr : &off.error()})
    if (e) return args.bad(*e);
  const bool json = args.flag("json");
  const bool knock = args.flag("knock");
  const auto count = static_cast<std::size_t>(*n);
  std::vector<SceneResult> results(count);
  std::atomic<std::size_t> next{0};
  const auto t0 = std::chrono::steady_clock::now();
  Progress progress("palvol bench accuracy", count, "scenes");
  // Two workers (the box's two cores); each renders and measures whole scenes.
  auto work = [&] {
    for (std::size_t i = next++; i < count; i = next++) {
      results[i] = run_one(static_cast<std::uint64_t>(*first) + i, *off, knock);
      progress.step();
    }
  };
  std::thread other(work);
  work();
  other.join();
  const double elapsed = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();

  std::vector<const SceneResult*> all;
  for (const auto& r : results) {
    if (!r.error.empty()) std::cerr << "palvol bench accuracy: seed " << r.seed << ": " << r.error << "\n";
    all.push_back(&r);
  }
  std::map<sim::ArchClass, std::vector<const SceneResult*>> by_arch;
  for (const SceneResult* r : all) by_arch[r->arch_class].push_back(r);
  std::map<VolumeMethod, int> best_count;
  for (const SceneResult* r : all) ++best_count[r->best];
  const VolumeMethod reported = std::max_element(best_count.begin(), best_count.end(), [](const auto& a, const auto& b) {
                                  return a.second < b.second;
                                })->first;
  const int rk = static_cast<int>(reported);
  // The worst: valid in truth, by the reported method's volume error.
  std::vector<const SceneResult*> worst;
  for (const SceneResult* r : all)
    if (r->expect_valid && r->error.empty()) worst.push_back(r);
  std::stable_sort(worst.begin(), worst.end(), [&](const SceneResult* a, const SceneResult* b) {
    return std::abs(a->err[rk].volume_pct) > std::abs(b->err[rk].volume_pct);
  });
  worst.resize(std::min<std::size_t>(worst.size(), 10));

  if (json) {
    nlohmann::ordered_json j;
    j["scenes"] = count;
    j["seed"] = *first;
    j["effects"] = *off ? "none" : "all";
    j["methods"] = methods_json(all);
    j["reported_method"] = method_name(reported);
    if (knock) j["knock"] = knock_json(knock_stats(all, rk));
    j["by_arch"] = nlohmann::ordered_json::object();
    for (const auto& [cls, rs] : by_arch) {
      nlohmann::ordered_json a = methods_json(rs);
      if (knock) a["knock"] = knock_json(knock_stats(rs, rk));
      int tv = 0;
      for (const SceneResult* r : rs) tv += r->expect_valid ? 1 : 0;
      j["by_arch"][sim::arch_class_name(cls)] = a;
      j["by_arch"][sim::arch_class_name(cls)]["scenes"] = rs.size();
      j["by_arch"][sim::arch_class_name(cls)]["valid_in_truth"] = tv;
    }
    j["worst"] = nlohmann::ordered_json::array();
    for (const SceneResult* r : worst)
      j["worst"].push_back({{"seed", r->seed},
                            {"method", method_name(reported)},
                            {"volume_pct", round_to(r->err[rk].volume_pct, 2)},
                            {"length_mm", round_to(r->err[rk].length_mm, 1)},
                            {"width_mm", round_to(r->err[rk].width_mm, 1)},
                            {"height_mm", round_to(r->err[rk].height_mm, 1)},
                            {"valid", r->valid},
                            {"reasons", reason_names(r->reasons)},
                            {"arch_class", sim::arch_class_name(r->arch_class)},
                            {"pallet_found", pallet_fit_name(r->pallet)},
                            {"pallet_type", r->pallet_type},
                            {"deck_error_mm", std::isfinite(r->deck_err_mm) ? nlohmann::ordered_json(round_to(r->deck_err_mm, 1))
                                                                            : nlohmann::ordered_json(nullptr)},
                            {"description", r->description}});
    nlohmann::ordered_json fi = nlohmann::ordered_json::array(), mi = nlohmann::ordered_json::array();
    for (const SceneResult* r : all) {
      if (r->expect_valid && !r->valid) fi.push_back({{"seed", r->seed}, {"reasons", reason_names(r->reasons)}});
      if (!r->expect_valid && r->valid) mi.push_back({{"seed", r->seed}, {"expect_reasons", r->expect_reasons}});
    }
    j["false_invalid"] = fi;
    j["missed_invalid"] = mi;
    j["error_sources"] = sources_json(error_sources(all, rk));
    j["valid_in_truth"] = std::count_if(all.begin(), all.end(), [](const SceneResult* r) { return r->expect_valid; });
    j["elapsed_s"] = round_to(elapsed, 1);
    std::cout << j.dump(2) << "\n";
    return 0;
  }

  std::printf(
      "palvol bench accuracy --random: %zu random scenes and arches, seeds %ld to %ld, effects %s (docs/simulator.md)\n\n", count,
      *first, *first + *n - 1, *off ? "none" : "all");
  std::printf("%-7s %-10s %-15s %8s | %8s %8s %8s | %7s %7s %7s | %-10s %-15s %7s %-10s | %-9s %s\n", "seed", "arch", "pallet",
              "true dm3", "voxel %", "planes %", "hmap %", "dL mm", "dW mm", "dH mm", "found", "as", "deck mm", "deck from",
              "expected", "pipeline says");
  for (const SceneResult* r : all) {
    char reasons[256];
    const std::string pallet =
        r->description.substr(r->description.find("]; ") + 3, r->description.find(" pallet") - r->description.find("]; ") - 3);
    auto pct = [&](int k) { return r->computed[k] ? format_number(r->err[k].volume_pct, 2) : std::string("-"); };
    std::printf("%-7llu %-10s %-15s %8.1f | %8s %8s %8s | %+7.0f %+7.0f %+7.0f | %-10s %-15s %+7.0f %-10s | %-9s %s%s%s\n",
                static_cast<unsigned long long>(r->seed), sim::arch_class_name(r->arch_class), pallet.c_str(),
                r->true_volume_m3 * 1000.0, pct(0).c_str(), pct(1).c_str(), pct(2).c_str(), r->err[rk].length_mm,
                r->err[rk].width_mm, r->err[rk].height_mm, pallet_fit_name(r->pallet), r->pallet_type.c_str(), r->deck_err_mm,
                deck_source_name(r->deck_source), r->expect_valid ? "valid" : "NOT VALID", r->valid ? "valid" : "NOT VALID",
                r->reasons ? ": " : "", quality_text(r->reasons, reasons));
  }
  print_table("All scenes", all);
  for (const auto& [cls, rs] : by_arch) print_table((std::string("Arch ") + sim::arch_class_name(cls)).c_str(), rs);
  print_sources(error_sources(all, rk), rk);
  std::printf(
      "\n  (|e| over the scenes valid in truth; f.inv: valid in truth but flagged not valid; m.inv: must be\n"
      "   flagged but said valid; n.c.: planes left out where no camera looks down; a method not\n"
      "   computed elsewhere counts with its zeros)\n");
  if (knock) {
    std::printf("\nKnocks (docs/calibration.md, \"Drift\"; %s; significant: 0.5 deg or 10 mm):\n", method_name(reported));
    print_knock("all", knock_stats(all, rk));
    for (const auto& [cls, rs] : by_arch) print_knock(sim::arch_class_name(cls), knock_stats(rs, rk));
  }
  std::printf("\nWorst scenes (%s):\n", method_name(reported));
  for (std::size_t i = 0; i < std::min<std::size_t>(worst.size(), 5); ++i) {
    const SceneResult* r = worst[i];
    char reasons[256];
    std::printf("  seed %llu: %+.2f %%, dL %+.0f dW %+.0f dH %+.0f mm, %s%s%s\n    %s\n",
                static_cast<unsigned long long>(r->seed), r->err[rk].volume_pct, r->err[rk].length_mm, r->err[rk].width_mm,
                r->err[rk].height_mm, r->valid ? "valid" : "NOT VALID", r->reasons ? ": " : "", quality_text(r->reasons, reasons),
                r->description.c_str());
  }
  double render = 0, measure = 0;
  for (const SceneResult* r : all) render += r->render_ms, measure += r->measure_ms;
  std::printf("\n%.1f s in 2 threads (drawing and rendering %.0f ms, measuring %.0f ms per scene on average)\n", elapsed,
              render / static_cast<double>(count), measure / static_cast<double>(count));
  return 0;
}

}  // namespace palvol::cli
