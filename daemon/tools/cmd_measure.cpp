// palvol simulate / palvol measure.
#include "cli.hpp"
#include "random_bench.hpp"

#include "palvol/hal/calibration_file.hpp"
#include "palvol/hal/sim/renderer.hpp"
#include "palvol/hal/sim/scene.hpp"
#include "palvol/report/measurement_report.hpp"

#include <nlohmann/json.hpp>

#include <cstdio>
#include <iostream>
#include <numbers>

namespace palvol::cli {

namespace {

const Command kSimulate{"palvol simulate",
                        "usage: palvol simulate --scene FILE [--seed N] [--arch FILE] [--effects all|none] --out DIR\n"
                        "       palvol simulate --random SEED [--effects all|none] --out DIR\n"
                        "  renders what the simulated arch's cameras see of a scene (docs/scene-format.md) into the\n"
                        "  capture DIR (docs/capture-format.md), with the scene's truth; --random draws the scene and\n"
                        "  the arch (DIR/arch.toml) from SEED (docs/simulator.md)\n",
                        {"scene", "seed", "out", "arch", "effects", "random"}};

const Command kMeasure{"palvol measure",
                       "usage: palvol measure DIR [--method voxel|planes|heightmap|all] [--json] [--report OUTDIR]\n"
                       "                          [--arch FILE] [--calibration FILE]\n"
                       "  measures the capture DIR with the pipeline; with the capture's truth, the error against it\n"
                       "  --report OUTDIR     PNGs: depth, segmentation, top view\n"
                       "  --arch FILE         the arch's working volume (default: the capture's own)\n"
                       "  --calibration FILE  poses and floor from `palvol calibrate` instead of the capture's\n"
                       "  exit 0 valid, 3 flagged not valid (the reasons are printed), 2 bad input\n",
                       {"method", "report", "arch", "calibration"},
                       {"json"}};

}  // namespace

int cmd_simulate(const std::vector<std::string>& argv) {
  const Args args(kSimulate, argv);
  if (auto code = args.exit_now()) return *code;
  if (!args.positional().empty()) return args.usage_error("unexpected argument \"" + args.positional()[0] + "\"");
  if (args.value("random")) return simulate_random(args);  // a random scene and arch (random_bench.cpp)
  auto scene_path = args.value("scene");
  auto out = args.value("out");
  if (!scene_path || !out) return args.usage_error("needs --scene FILE (or --random SEED) and --out DIR");
  auto seed = args.integer("seed", 1, 0, 1'000'000'000);
  if (!seed) return args.bad(seed.error());
  auto arch = arch_from(args);
  if (!arch) return args.bad(arch.error());
  auto off = effects_off(args);
  if (!off) return args.bad(off.error());
  if (*off) arch->effects = SensorEffects::none();
  auto scene = sim::load_scene(*scene_path);
  if (!scene) return args.bad(scene.error());
  if (auto ok = prepare_output_dir(*out, "out"); !ok) return args.bad(ok.error());
  const Capture c = sim::simulate(*arch, *scene, static_cast<std::uint64_t>(*seed));
  if (auto w = write_capture(c, *out); !w) return args.failed(w.error().message);
  std::printf("%s: %s, seed %ld -> %s (truth: %.4f m3, %.0f x %.0f x %.0f mm)\n", scene_path->c_str(), scene->name.c_str(), *seed,
              out->c_str(), scene->truth.volume_m3, scene->truth.length_mm, scene->truth.width_mm, scene->truth.height_mm);
  return 0;
}

namespace {

nlohmann::json to_json(const Measurement& m, const Capture& c, const Pipeline& p) {
  nlohmann::json j;
  char reasons[256];
  j["valid"] = m.valid();
  j["quality"] = quality_text(m.reasons, reasons);
  j["best_method"] = method_name(m.best);
  j["deck_height_m"] = m.deck_height_m;
  j["deck_measured"] = m.deck_estimated();
  j["deck_source"] = deck_source_name(m.deck_source);
  if (m.pallet_type >= 0) {
    const PalletType& pt = p.config().pallet_types[static_cast<std::size_t>(m.pallet_type)];
    j["pallet"] = {{"type", pt.name},
                   {"centre_m", {m.pallet_centre.x(), m.pallet_centre.y()}},
                   {"yaw_deg", m.pallet_yaw_rad * 180.0 / std::numbers::pi}};
  }
  if (const Measurement::Placement& pl = m.placement; pl.known)
    j["placement"] = {{"offset_mm", {pl.offset_m.x() * 1000.0, pl.offset_m.y() * 1000.0}},
                      {"rotation_deg", pl.rotation_rad * 180.0 / std::numbers::pi},
                      {"overhang_mm",
                       {{"+x", pl.overhang_m[0] * 1000.0},
                        {"-x", pl.overhang_m[1] * 1000.0},
                        {"+y", pl.overhang_m[2] * 1000.0},
                        {"-y", pl.overhang_m[3] * 1000.0}}}};
  j["clusters"] = m.clusters;
  j["load_points"] = m.load_points;
  for (int k = 0; k < kMethodCount; ++k) {
    const auto& r = m.methods[static_cast<std::size_t>(k)];
    if (!r.computed) continue;
    nlohmann::json mj;
    mj["volume_m3"] = r.volume_m3;
    mj["length_mm"] = r.dims.length_m * 1000.0;
    mj["width_mm"] = r.dims.width_m * 1000.0;
    mj["height_mm"] = r.dims.height_m * 1000.0;
    mj["time_ms"] = r.time_ms;
    if (c.truth) {
      const TruthError e = error_against(r, *c.truth);
      mj["error"] = {
          {"volume_pct", e.volume_pct}, {"length_mm", e.length_mm}, {"width_mm", e.width_mm}, {"height_mm", e.height_mm}};
    }
    j["methods"][method_name(static_cast<VolumeMethod>(k))] = mj;
  }
  j["times_ms"] = {{"deproject", m.times.deproject_ms}, {"pallet", m.times.pallet_ms}, {"reflection", m.times.reflection_ms},
                   {"cluster", m.times.cluster_ms},     {"volume", m.times.volume_ms}, {"placement", m.times.placement_ms},
                   {"pose", m.times.pose_ms},           {"total", m.times.total_ms}};
  auto estimate = [](const PoseDrift::Estimate& e) {
    return nlohmann::json{{"points", e.points},
                          {"rms_mm", e.rms_mm},
                          {"rotation_deg", {e.rotation_deg.x(), e.rotation_deg.y(), e.rotation_deg.z()}},
                          {"shift_mm", {e.shift_mm.x(), e.shift_mm.y(), e.shift_mm.z()}},
                          {"effect_mm", e.effect_mm},
                          {"effect_sigma_mm", e.effect_sigma_mm}};
  };
  for (int i = 0; i < m.camera_count; ++i) {
    const auto& s = m.cameras[static_cast<std::size_t>(i)];
    const PoseDrift& d = m.drift[static_cast<std::size_t>(i)];
    j["cameras"][p.geometry().cameras[static_cast<std::size_t>(i)].name] = {
        {"valid", s.valid},
        {"ground", s.ground},
        {"outside", s.outside},
        {"pallet", s.pallet},
        {"reflection", s.reflection},
        {"clutter", s.clutter},
        {"load", s.load},
        {"drift",
         {{"floor", estimate(d.floor)},
          {"overlap", estimate(d.overlap)},
          {"against_bound", d.against(p.config().drift_bound_mm)}}}};
  }
  j["drift"] = {
      {"camera", m.drift_camera >= 0 ? nlohmann::json(p.geometry().cameras[static_cast<std::size_t>(m.drift_camera)].name)
                                     : nlohmann::json(nullptr)},
      {"effect_mm", m.drift_mm},
      {"against_bound", m.drift_against},
      {"bound_mm", p.config().drift_bound_mm},
      {"pivot_m", {m.pivot.x(), m.pivot.y(), m.pivot.z()}}};
  if (c.truth)
    j["truth"] = {{"volume_m3", c.truth->volume_m3},
                  {"length_mm", c.truth->length_mm},
                  {"width_mm", c.truth->width_mm},
                  {"height_mm", c.truth->height_mm}};
  return j;
}

void print_text(const std::string& dir, const Measurement& m, const Capture& c, const Pipeline& p) {
  char reasons[256];
  std::printf("capture %s\n", dir.c_str());
  std::printf("  %-10s %11s %20s %9s", "method", "volume m3", "L x W x H mm", "time ms");
  if (c.truth) std::printf("   %8s %7s %7s %7s", "vol err%", "dL mm", "dW mm", "dH mm");
  std::printf("\n");
  for (int k = 0; k < kMethodCount; ++k) {
    const auto& r = m.methods[static_cast<std::size_t>(k)];
    if (!r.computed) continue;
    char dims[64];
    std::snprintf(dims, sizeof dims, "%.0f x %.0f x %.0f", r.dims.length_m * 1000.0, r.dims.width_m * 1000.0,
                  r.dims.height_m * 1000.0);
    std::printf("  %-10s %11.4f %20s %9.2f", method_name(static_cast<VolumeMethod>(k)), r.volume_m3, dims, r.time_ms);
    if (c.truth) {
      const TruthError e = error_against(r, *c.truth);
      std::printf("   %+8.2f %+7.1f %+7.1f %+7.1f", e.volume_pct, e.length_mm, e.width_mm, e.height_mm);
    }
    std::printf("%s\n", static_cast<VolumeMethod>(k) == m.best ? "  (best)" : "");
  }
  if (c.truth)
    std::printf("  %-10s %11.4f %20s\n", "truth", c.truth->volume_m3,
                (std::to_string(static_cast<int>(std::lround(c.truth->length_mm))) + " x " +
                 std::to_string(static_cast<int>(std::lround(c.truth->width_mm))) + " x " +
                 std::to_string(static_cast<int>(std::lround(c.truth->height_mm))))
                    .c_str());
  std::printf("  quality: %s%s%s; deck %.3f m (%s); %d clusters, %d load points\n", m.valid() ? "valid" : "NOT VALID",
              m.reasons ? ", " : "", quality_text(m.reasons, reasons), m.deck_height_m, deck_source_name(m.deck_source),
              m.clusters, m.load_points);
  if (m.pallet_type >= 0)
    std::printf("  pallet: %s at (%.3f, %.3f) m, yaw %.1f deg\n",
                p.config().pallet_types[static_cast<std::size_t>(m.pallet_type)].name.c_str(),
                static_cast<double>(m.pallet_centre.x()), static_cast<double>(m.pallet_centre.y()),
                static_cast<double>(m.pallet_yaw_rad) * 180.0 / std::numbers::pi);
  else
    std::printf("  pallet: not found\n");
  std::printf("  stages ms: deproject %.2f, pallet %.2f, reflection %.2f, cluster %.2f, volume %.2f, pose %.2f, total %.2f\n",
              m.times.deproject_ms, m.times.pallet_ms, m.times.reflection_ms, m.times.cluster_ms, m.times.volume_ms,
              m.times.pose_ms, m.times.total_ms);
  for (int i = 0; i < m.camera_count; ++i) {
    const auto& s = m.cameras[static_cast<std::size_t>(i)];
    std::printf("  camera %-8s valid %7d  ground %7d  outside %7d  pallet %6d  reflection %5d  clutter %6d  load %7d\n",
                p.geometry().cameras[static_cast<std::size_t>(i)].name.c_str(), s.valid, s.ground, s.outside, s.pallet,
                s.reflection, s.clutter, s.load);
  }
  // The pose check (docs/calibration.md, "Drift"): each camera's drift as its effect on the load.
  for (int i = 0; i < m.camera_count; ++i) {
    const PoseDrift& d = m.drift[static_cast<std::size_t>(i)];
    std::printf(
        "  drift  %-8s floor %5d points %6.1f +- %4.1f mm (%.3f deg)   overlap %5d points %6.1f +- %4.1f mm   %.2f of the "
        "bound\n",
        p.geometry().cameras[static_cast<std::size_t>(i)].name.c_str(), d.floor.points, d.floor.effect_mm,
        d.floor.effect_sigma_mm, d.floor.rotation_deg.norm(), d.overlap.points, d.overlap.effect_mm, d.overlap.effect_sigma_mm,
        d.against(p.config().drift_bound_mm));
  }
}

}  // namespace

int cmd_measure(const std::vector<std::string>& argv) {
  const Args args(kMeasure, argv);
  if (auto code = args.exit_now()) return *code;
  if (args.positional().size() != 1)
    return args.usage_error(args.positional().empty() ? "no capture DIR"
                                                      : "one capture DIR, got " + std::to_string(args.positional().size()));
  auto methods = parse_methods(args.value("method").value_or("all"));
  if (!methods) return args.bad(methods.error());
  std::optional<Arch> arch;
  if (args.value("arch")) {
    auto a = arch_from(args);
    if (!a) return args.bad(a.error());
    arch = *a;
  }
  const std::string dir = args.positional()[0];
  auto capture = read_capture(dir);
  if (!capture) return args.bad(capture.error());
  if (auto f = args.value("calibration")) {
    // The commissioning result overrides the poses and floor the capture carries (docs/calibration.md).
    auto cal = calib::read_calibration(*f);
    if (!cal) return args.bad(cal.error());
    std::vector<CameraModel> models;
    for (const auto& c : capture->cameras) models.push_back(c.model);
    GroundPlane g;
    if (auto r = calib::apply(*cal, models, g); !r) return args.bad(*f + ": " + r.error().message);
    for (std::size_t i = 0; i < models.size(); ++i) capture->cameras[i].model.camera_to_world = models[i].camera_to_world;
    capture->ground_plane = g;
  }
  auto geometry = capture->geometry();
  if (!geometry) return args.bad(geometry.error());
  auto pipeline = Pipeline::create(*geometry, pipeline_config_for(arch ? &*arch : nullptr));
  if (!pipeline) return args.bad(pipeline.error());
  report::Stamp stamp;
  if (auto r = args.value("report")) {
    if (auto ok = prepare_output_dir(*r, "report"); !ok) return args.bad(ok.error());
    auto s = report::capture_stamp(dir, *capture, args.value("calibration"));
    if (!s) return args.bad(s.error());
    stamp = std::move(*s);
  }
  std::vector<FrameView> frames;
  for (const auto& cam : capture->cameras) frames.push_back(cam.view());
  Measurement m;
  pipeline->measure(frames, *methods, m);
  if (args.flag("json")) {
    std::cout << to_json(m, *capture, *pipeline).dump(2) << "\n";
  } else {
    print_text(dir, m, *capture, *pipeline);
  }
  if (auto r = args.value("report")) {
    if (auto w = report::write_measurement_report(*r, *capture, *pipeline, m, stamp); !w) return args.failed(w.error().message);
    if (!args.flag("json"))
      std::printf("  report written to %s, stamped %s\n", r->c_str(),
                  stamp.sequence ? "with palvold's sequence, time and calibration"
                                 : "with the capture's name: no sequence (not a palvold result)");
  }
  return m.valid() ? 0 : 3;
}

}  // namespace palvol::cli
