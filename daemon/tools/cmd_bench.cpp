// palvol bench accuracy (the paper's Table 2 on the simulated arch) and palvol demo.
#include "cli.hpp"
#include "progress.hpp"
#include "random_bench.hpp"
#if PALVOL_WITH_CALIBRATION
#include "palvol/commissioning/commissioning.hpp"
#endif

#include "palvol/base/numeric.hpp"
#include "palvol/hal/sim/renderer.hpp"
#include "palvol/hal/sim/scene.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <iostream>
#include <numeric>

namespace palvol::cli {

namespace {

Result<std::vector<std::filesystem::path>> scene_files(const Args& args) {
  const std::filesystem::path dir = args.value("scenes").value_or((data_dir() / "scenes").string());
  std::error_code ec;
  if (!std::filesystem::exists(dir, ec)) return fail("option --scenes: " + dir.string() + ": no such directory");
  if (!std::filesystem::is_directory(dir, ec))
    return fail("option --scenes: " + dir.string() + ": not a directory (expected a directory of *.json scene files)");
  std::vector<std::filesystem::path> files;
  for (const auto& e : std::filesystem::directory_iterator(dir, ec))
    if (e.path().extension() == ".json") files.push_back(e.path());
  std::sort(files.begin(), files.end());
  if (files.empty()) return fail("option --scenes: " + dir.string() + ": no *.json scene files in it");
  return files;
}

struct Sample {
  double volume_pct[kMethodCount] = {};
  double dl[kMethodCount] = {}, dw[kMethodCount] = {}, dh[kMethodCount] = {};
  double time_ms[kMethodCount] = {};
  double total_ms = 0;
};

const Command kBench{"palvol bench",
                     "usage: palvol bench accuracy [--scenes DIR] [--seeds N] [--arch FILE] [--effects all|none]\n"
                     "                             [--calibration true|manual|auto|all]\n"
                     "       palvol bench accuracy --random N [--seed S] [--json] [--knock] [--effects all|none]\n"};
const Command kAccuracy{"palvol bench accuracy",
                        "usage: palvol bench accuracy [--scenes DIR] [--seeds N] [--arch FILE] [--effects all|none]\n"
                        "                             [--calibration true|manual|auto|all]\n"
                        "       palvol bench accuracy --random N [--seed S] [--json] [--knock] [--effects all|none]\n"
                        "  the shipped scenes (or DIR's *.json) rendered on the simulated arch with seeds 1..N (3) and measured\n"
                        "  with all three methods: per case and summed up, the error against the truth (the paper's Table 2)\n"
                        "  --calibration  also with the poses a simulated commissioning (manual, auto or all) recovered\n"
                        "  --random N     N random scenes and arches from seed S (1) on, in two threads (docs/simulator.md);\n"
                        "                 --json the summary as JSON, --knock a camera knocked in some (the pose check)\n",
                        {"scenes", "seeds", "arch", "effects", "calibration", "random", "seed"},
                        {"json", "knock"}};
const Command kDemo{"palvol demo",
                    "usage: palvol demo [--count N] [--scenes DIR] [--arch FILE]\n"
                    "  N (5) simulated pallet passes measured in-process (no daemon), each against its truth\n",
                    {"scenes", "arch", "count"}};

// One pipeline for every frame set the simulated arch renders.
Result<Pipeline> sim_pipeline(const Arch& arch) {
  PALVOL_TRY(geometry, arch.geometry());
  return Pipeline::create(geometry, pipeline_config_for(&arch));
}

}  // namespace

int cmd_bench(const std::vector<std::string>& argv) {
  if (auto code = no_subcommand(kBench, argv, {"accuracy"})) return *code;
  const Args args(kAccuracy, after_first(argv));
  if (auto code = args.exit_now()) return *code;
  if (!args.positional().empty()) return args.usage_error("unexpected argument \"" + args.positional()[0] + "\"");
  if (args.value("random")) return bench_random(args);  // random scenes and arches (random_bench.cpp)
  if (args.value("seed") || args.flag("json") || args.flag("knock"))
    return args.usage_error("--seed, --json and --knock go with --random N");
  auto seeds = args.integer("seeds", 3, 1, 1000);
  auto arch = arch_from(args);
  auto files = scene_files(args);
  auto off = effects_off(args);
  for (const Error* e : {seeds ? nullptr : &seeds.error(), arch ? nullptr : &arch.error(), files ? nullptr : &files.error(),
                         off ? nullptr : &off.error()})
    if (e) return args.bad(*e);
  if (*off) arch->effects = SensorEffects::none();
  const std::string cal_opt = args.value("calibration").value_or("true");
  if (cal_opt != "true" && cal_opt != "manual" && cal_opt != "auto" && cal_opt != "all")
    return args.bad("option --calibration: expected true, manual, auto or all, got \"" + cal_opt + "\"");

  sim::ArchRenderer renderer(*arch);
  auto pipeline = sim_pipeline(*arch);
  if (!pipeline) return args.bad(pipeline.error());
  std::printf("palvol bench accuracy: arch %s, %zu scenes x %ld seeds, effects %s\n\n", arch->name.c_str(), files->size(), *seeds,
              args.value("effects").value_or("all").c_str());
  // --calibration: the same measurements with the poses and floor a commissioning run recovered
  // (simulated commissioning scene, poses perturbed by 30 mm / 2 deg), against the true poses.
  struct Calibrated {
    std::string method;
    Pipeline pipeline;
    std::vector<double> abs_err[2], diff[2];
    double row = 0;
  };
  std::vector<Calibrated> calibrated;
#if PALVOL_WITH_CALIBRATION
  for (const char* method : {"manual", "auto"}) {
    if (cal_opt != "all" && cal_opt != method) continue;
    auto sc = commissioning::simulated_calibration(*arch, method, 1);
    if (!sc) {
      std::cerr << "palvol bench accuracy: " << method << " calibration refused: " << sc.error().message << "\n";
      return 3;
    }
    auto base = arch->geometry();
    if (!base) return args.bad(base.error());
    ArchGeometry g = *base;
    std::vector<CameraModel> models(g.cameras.begin(), g.cameras.begin() + g.camera_count);
    if (auto r = calib::apply(sc->calibration, models, g.ground); !r) return args.bad(r.error());
    for (std::size_t i = 0; i < models.size(); ++i) g.cameras[i] = models[i];
    auto p = Pipeline::create(g, pipeline_config_for(&*arch));
    if (!p) return args.bad(p.error());
    std::printf("calibration %s: worst camera pose error %.2f mm, %.3f deg against the true poses\n", method, sc->max_mm,
                sc->max_deg);
    calibrated.push_back({method, std::move(*p), {}, {}, 0});
  }
#else
  if (cal_opt != "true")
    return args.bad("option --calibration: this build has no commissioning (PCL is host-only, docs/building.md)");
#endif
  if (!calibrated.empty()) std::printf("\n");
  std::printf("%-18s %9s | %8s %7s | %8s %7s | %8s %7s %6s %6s %6s | %7s", "case", "true dm3", "voxel %", "ms", "planes %", "ms",
              "hmap %", "ms", "dL mm", "dW mm", "dH mm", "total ms");
  for (const auto& c : calibrated) std::printf(" | %9s", ("hmap% " + c.method.substr(0, 3)).c_str());
  std::printf("\n");
  struct Group {
    std::vector<double> abs_err[kMethodCount], err[kMethodCount], time[kMethodCount];
    std::vector<double> dl[kMethodCount], dw[kMethodCount], dh[kMethodCount], total;
    int invalid = 0;
  } paper, hard;
  Capture capture;
  std::vector<FrameView> frames;
  Progress progress("palvol bench accuracy", files->size() * static_cast<std::size_t>(*seeds), "measurements");
  for (const auto& file : *files) {
    auto scene = sim::load_scene(file);
    if (!scene) return args.bad(scene.error());
    Group& grp = file.filename().string().rfind("case", 0) == 0 ? paper : hard;
    Sample mean;
    for (auto& c : calibrated) c.row = 0;
    for (long s = 1; s <= *seeds; ++s) {
      renderer.render(*scene, static_cast<std::uint64_t>(s), capture);
      frames.clear();
      for (const auto& c : capture.cameras) frames.push_back(c.view());
      Measurement m;
      pipeline->measure(frames, kAllMethods, m);
      if (!m.valid()) ++grp.invalid;
      for (int k = 0; k < kMethodCount; ++k) {
        const auto& r = m.methods[static_cast<std::size_t>(k)];
        const TruthError e = error_against(r, scene->truth);
        mean.volume_pct[k] += e.volume_pct / static_cast<double>(*seeds);
        mean.time_ms[k] += r.time_ms / static_cast<double>(*seeds);
        mean.dl[k] += e.length_mm / static_cast<double>(*seeds);
        mean.dw[k] += e.width_mm / static_cast<double>(*seeds);
        mean.dh[k] += e.height_mm / static_cast<double>(*seeds);
        grp.abs_err[k].push_back(std::abs(e.volume_pct));
        grp.err[k].push_back(e.volume_pct);
        grp.time[k].push_back(r.time_ms);
        grp.dl[k].push_back(std::abs(e.length_mm));
        grp.dw[k].push_back(std::abs(e.width_mm));
        grp.dh[k].push_back(std::abs(e.height_mm));
      }
      grp.total.push_back(m.times.total_ms);
      const double true_err = error_against(m.result(VolumeMethod::HeightMap), scene->truth).volume_pct;
      for (auto& c : calibrated) {
        Measurement mc;
        c.pipeline.measure(frames, method_bit(VolumeMethod::HeightMap), mc);
        const double e = error_against(mc.result(VolumeMethod::HeightMap), scene->truth).volume_pct;
        const int gi = &grp == &paper ? 0 : 1;
        c.abs_err[gi].push_back(std::abs(e));
        c.diff[gi].push_back(std::abs(e - true_err));
        c.row += e / static_cast<double>(*seeds);
      }
      mean.total_ms += m.times.total_ms / static_cast<double>(*seeds);
      progress.step();
    }
    std::printf("%-18s %9.1f | %+8.2f %7.2f | %+8.2f %7.2f | %+8.2f %7.2f %+6.1f %+6.1f %+6.1f | %7.2f",
                file.stem().string().c_str(), scene->truth.volume_m3 * 1000.0, mean.volume_pct[0], mean.time_ms[0],
                mean.volume_pct[1], mean.time_ms[1], mean.volume_pct[2], mean.time_ms[2], mean.dl[2], mean.dw[2], mean.dh[2],
                mean.total_ms);
    for (const auto& c : calibrated) std::printf(" | %+9.2f", c.row);
    std::printf("\n");
  }
  auto summary = [&](const char* name, const Group& g) {
    if (g.total.empty()) return;
    std::printf("\n%s (%zu measurements, %d flagged invalid)\n", name, g.total.size(), g.invalid);
    std::printf("  %-10s %8s %10s %10s %10s | %9s %9s %9s | %9s %9s %9s\n", "method", "mean e%", "mean|e|%", "median|e|%",
                "max|e|%", "mean|dL|", "mean|dW|", "mean|dH|", "max|dL|", "max|dW|", "max|dH|");
    for (int k = 0; k < kMethodCount; ++k) {
      const auto mean_of = [](const std::vector<double>& v) {
        return std::accumulate(v.begin(), v.end(), 0.0) / static_cast<double>(v.size());
      };
      const auto max_of = [](const std::vector<double>& v) { return *std::max_element(v.begin(), v.end()); };
      std::printf("  %-10s %+8.2f %10.2f %10.2f %10.2f | %9.1f %9.1f %9.1f | %9.1f %9.1f %9.1f   (mm)\n",
                  method_name(static_cast<VolumeMethod>(k)), mean_of(g.err[k]), mean_of(g.abs_err[k]), median(g.abs_err[k]),
                  max_of(g.abs_err[k]), mean_of(g.dl[k]), mean_of(g.dw[k]), mean_of(g.dh[k]), max_of(g.dl[k]), max_of(g.dw[k]),
                  max_of(g.dh[k]));
    }
    std::printf("  pipeline time per measurement (all three methods): median %.2f ms, max %.2f ms\n", median(g.total),
                *std::max_element(g.total.begin(), g.total.end()));
  };
  summary("The paper's 15 cases (paper: voxel 7.41 %, planes 4.16 % mean |error|)", paper);
  summary("Harder cases (EUR wood, overhang, operator, rack, lean, gap, skew, low lift)", hard);
  for (const auto& c : calibrated)
    for (int gi = 0; gi < 2; ++gi) {
      if (c.abs_err[gi].empty()) continue;
      const auto mean_of = [](const std::vector<double>& v) {
        return std::accumulate(v.begin(), v.end(), 0.0) / static_cast<double>(v.size());
      };
      std::printf(
          "%s heightmap with the %s calibration: mean |e| %.2f %%, median |e| %.2f %%; |e - e(true poses)| mean %.2f, max %.2f "
          "points\n",
          gi == 0 ? "\nPaper cases," : "Harder cases,", c.method.c_str(), mean_of(c.abs_err[gi]), median(c.abs_err[gi]),
          mean_of(c.diff[gi]), *std::max_element(c.diff[gi].begin(), c.diff[gi].end()));
    }
  return 0;
}

int cmd_demo(const std::vector<std::string>& argv) {
  const Args args(kDemo, argv);
  if (auto code = args.exit_now()) return *code;
  if (!args.positional().empty()) return args.usage_error("unexpected argument \"" + args.positional()[0] + "\"");
  auto arch = arch_from(args);
  auto files = scene_files(args);
  auto count = args.integer("count", 5, 1, 1000);
  for (const Error* e : {arch ? nullptr : &arch.error(), files ? nullptr : &files.error(), count ? nullptr : &count.error()})
    if (e) return args.bad(*e);
  sim::ArchRenderer renderer(*arch);
  auto pipeline = sim_pipeline(*arch);
  if (!pipeline) return args.bad(pipeline.error());
  std::printf("palvol demo: %ld simulated pallet passes under arch \"%s\" (heightmap method)\n\n", *count, arch->name.c_str());
  std::printf("%-4s %-18s %10s %22s | %10s %22s | %8s %7s %7s %7s | %s\n", "pass", "scene", "volume m3", "L x W x H mm",
              "true m3", "true L x W x H mm", "vol err%", "dL mm", "dW mm", "dH mm", "quality");
  Capture capture;
  std::vector<FrameView> frames;
  Progress progress("palvol demo", static_cast<std::size_t>(*count), "passes");
  const std::size_t stride = std::max<std::size_t>(1, files->size() / static_cast<std::size_t>(*count));
  for (long pass = 0; pass < *count; ++pass) {
    const auto& file = (*files)[(static_cast<std::size_t>(pass) * stride) % files->size()];
    auto scene = sim::load_scene(file);
    if (!scene) return args.bad(scene.error());
    renderer.render(*scene, static_cast<std::uint64_t>(pass + 1), capture);
    frames.clear();
    for (const auto& c : capture.cameras) frames.push_back(c.view());
    Measurement m;
    pipeline->measure(frames, kAllMethods, m);
    const MethodResult& r = m.result(m.best);
    const TruthError e = error_against(r, scene->truth);
    char dims[64], tdims[64], reasons[256];
    std::snprintf(dims, sizeof dims, "%.0f x %.0f x %.0f", r.dims.length_m * 1e3, r.dims.width_m * 1e3, r.dims.height_m * 1e3);
    std::snprintf(tdims, sizeof tdims, "%.0f x %.0f x %.0f", scene->truth.length_mm, scene->truth.width_mm,
                  scene->truth.height_mm);
    std::printf("%-4ld %-18s %10.4f %22s | %10.4f %22s | %+8.2f %+7.1f %+7.1f %+7.1f | %s%s%s (%.1f ms)\n", pass + 1,
                file.stem().string().c_str(), r.volume_m3, dims, scene->truth.volume_m3, tdims, e.volume_pct, e.length_mm,
                e.width_mm, e.height_mm, m.valid() ? "valid" : "NOT VALID", m.reasons ? ": " : "",
                quality_text(m.reasons, reasons), m.times.total_ms);
    progress.step();
  }
  return 0;
}

}  // namespace palvol::cli
