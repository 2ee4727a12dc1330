// palvol calibrate ground | extrinsics | auto | check | relevel | demo: commissioning an arch
// (docs/calibration.md; paper §3.1 and §4). Exit codes: 0 done, 2 bad input, 3 refused / drift.
#include "cli.hpp"

#include "palvol/commissioning/commissioning.hpp"
#include "palvol/hal/sim/renderer.hpp"
#include "palvol/platform/clock.hpp"
#include "palvol/report/fused_views.hpp"
#include "palvol/report/measurement_report.hpp"

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <iostream>

namespace palvol::cli {

namespace {

// Each subcommand's synopsis: its usage, and a line of the group's.
const std::string kGroundSynopsis =
    "palvol calibrate ground EMPTY_CAPTURE [--out FILE] [--reference CAMERA] [--min-inlier-ratio R]\n";
const std::string kExtrinsicsSynopsis =
    "palvol calibrate extrinsics CAPTURE --points FILE [--out FILE] [--ground FILE] [--reference CAMERA]\n"
    "                                   [--max-residual-mm X] [--max-icp-change-mm X] [--max-icp-change-deg X] [--no-icp]\n";
const std::string kAutoSynopsis =
    "palvol calibrate auto CAPTURE --target FILE [--out FILE] [--ground FILE] [--reference CAMERA]\n"
    "                             [--max-icp-change-mm X] [--max-icp-change-deg X] [--no-icp]\n";
const std::string kCheckSynopsis =
    "palvol calibrate check CAPTURE [--calibration FILE] [--max-residual-mm X] [--report OUTDIR]\n";
const std::string kRelevelSynopsis = "palvol calibrate relevel CAPTURE --calibration FILE [--arch FILE] [--out FILE]\n";
const std::string kDemoSynopsis = "palvol calibrate demo [--effects all|none] [--seed N] [--out DIR] [--no-icp] [--arch FILE]\n";

const Command kCalibrate{"palvol calibrate",
                         "usage: " + kGroundSynopsis + "       " + kExtrinsicsSynopsis + "       " + kAutoSynopsis + "       " +
                             kCheckSynopsis + "       " + kRelevelSynopsis + "       " + kDemoSynopsis +
                             "  commissioning an arch (docs/calibration.md); exit 0 done, 2 bad input, 3 refused or drift\n"};
const Command kGround{"palvol calibrate ground",
                      "usage: " + kGroundSynopsis +
                          "  the floor per camera (RANSAC) in a capture of the empty arch; --out: a calibration with\n"
                          "  the capture's poses and the reference camera's floor\n",
                      {"out", "reference", "min-inlier-ratio"}};
const Command kExtrinsics{"palvol calibrate extrinsics",
                          "usage: " + kExtrinsicsSynopsis +
                              "  each camera's pose from keypoints (ID CAMERA U V lines) marked in the capture: Arun's SVD,\n"
                              "  then ICP on the overlap; --ground: the floor from `calibrate ground --out`\n",
                          {"points", "out", "ground", "reference", "max-residual-mm", "max-icp-change-mm", "max-icp-change-deg"},
                          {"no-icp"}};
const Command kAuto{"palvol calibrate auto",
                    "usage: " + kAutoSynopsis +
                        "  each camera's pose from one reference box of known size (the TOML target: size_m = [L, W, H])\n"
                        "  standing in the arch, then ICP on the overlap\n",
                    {"target", "out", "ground", "reference", "max-icp-change-mm", "max-icp-change-deg"},
                    {"no-icp"}};
const Command kCheck{"palvol calibrate check",
                     "usage: " + kCheckSynopsis +
                         "  how far the cameras disagree where they overlap, through the capture's poses or FILE's;\n"
                         "  a median above X mm (6) is drift: exit 3\n",
                     {"calibration", "max-residual-mm", "report"}};
const Command kRelevel{"palvol calibrate relevel",
                       "usage: " + kRelevelSynopsis +
                           "  a knocked camera's tilt and height put right from the floor it sees in CAPTURE (best empty);\n"
                           "  --out: the new calibration\n",
                       {"calibration", "arch", "out"}};
const Command kDemo{"palvol calibrate demo",
                    "usage: " + kDemoSynopsis +
                        "  commissioning in the simulator: poses perturbed by 30 mm and 2 deg, both methods, each camera's\n"
                        "  pose error; --out DIR writes the inputs (empty/capture, manual/capture, manual/keypoints.txt,\n"
                        "  auto/capture, auto/target.toml) for the commands above\n",
                    {"effects", "seed", "out", "arch"},
                    {"no-icp"}};

Result<double> number(const Args& a, const std::string& name, double fallback) {
  auto v = a.value(name);
  if (!v) return fallback;
  char* end = nullptr;
  const double x = std::strtod(v->c_str(), &end);
  if (end == v->c_str() || *end || !std::isfinite(x) || x <= 0)
    return fail("option --" + name + ": expected a positive number, got \"" + *v + "\"");
  return x;
}

Result<int> reference_of(const Args& a, const std::vector<calib::CameraView>& views) {
  auto r = a.value("reference");
  if (!r) return calib::default_reference(views);
  for (std::size_t i = 0; i < views.size(); ++i)
    if (views[i].model.name == *r) return static_cast<int>(i);
  return fail("option --reference: no camera \"" + *r + "\" in the capture");
}

void print_calibration(const calib::Calibration& c) {
  std::printf("  %-8s %9s %12s %13s %14s %14s\n", "camera", "points", "residual mm", "ICP fit mm", "ICP change mm",
              "ICP change deg");
  for (const auto& k : c.cameras) {
    if (k.reference) {
      std::printf("  %-8s   (reference: its pose defines the world frame)\n", k.name.c_str());
      continue;
    }
    std::printf("  %-8s %9d %12.2f", k.name.c_str(), k.keypoints, k.residual_rms_mm);
    if (k.icp_run)
      std::printf(" %13.2f %14.2f %14.3f  (ICP onto %s)\n", k.icp_fitness_mm, k.icp_change_mm, k.icp_change_deg,
                  k.icp_partner.c_str());
    else
      std::printf(" %13s %14s %14s\n", "-", "-", "-");
  }
  const auto& g = c.ground.coeffs;
  std::printf("  ground plane %.5f %.5f %.5f %.4f\n", g[0], g[1], g[2], g[3]);
}

// The calibration, stamped now with its sources, to --out when given.
int write_out(const Args& a, calib::Calibration c, std::vector<std::string> sources, const char* note = "") {
  c.sources = std::move(sources);
  c.created = utc_now_iso8601();
  if (auto out = a.value("out")) {
    if (auto w = calib::write_calibration(*out, c); !w) {
      std::cerr << "palvol calibrate: " << w.error().message << "\n";
      return 1;
    }
    std::printf("  written to %s%s\n", out->c_str(), note);
  }
  return 0;
}

int finish(const Args& a, const calib::Calibration& c, const std::string& source) {
  print_calibration(c);
  return write_out(a, c, {source});
}

Result<calib::ExtrinsicsOptions> options(const Args& a, const std::vector<calib::CameraView>& views) {
  calib::ExtrinsicsOptions o;
  PALVOL_TRY(ref, reference_of(a, views));
  o.reference = ref;
  PALVOL_TRY(res, number(a, "max-residual-mm", o.max_residual_mm));
  PALVOL_TRY(cm, number(a, "max-icp-change-mm", o.icp.max_change_mm));
  PALVOL_TRY(cd, number(a, "max-icp-change-deg", o.icp.max_change_deg));
  o.max_residual_mm = res;
  o.icp.max_change_mm = cm;
  o.icp.max_change_deg = cd;
  o.icp.enabled = !a.flag("no-icp");
  return o;
}

// The fused cloud of the capture's cameras through `poses` (fused-top.png, fused-side.png).
Result<> write_check_report(const std::filesystem::path& dir, const std::vector<calib::CameraView>& views,
                            const std::vector<Pose>& poses, const report::Stamp& stamp) {
  std::vector<report::CameraCloud> clouds;
  for (std::size_t c = 0; c < views.size(); ++c) clouds.push_back({views[c].model.name, poses[c], calib::deproject(views[c], 1)});
  return report::write_fused_views(dir, clouds, stamp);
}

// palvol calibrate relevel: the calibration's cameras re-levelled from their floor in CAPTURE.
int cmd_relevel(const Args& a, const std::string& dir, const std::vector<calib::CameraView>& views) {
  const std::string file = *a.value("calibration");  // required: checked before the capture is read
  auto cal = calib::read_calibration(file);
  if (!cal) return a.bad(cal.error().message);
  calib::RelevelOptions o;
  if (auto arch_file = a.value("arch")) {
    auto arch = load_arch(*arch_file);
    if (!arch) return a.bad(arch.error().message);
    o.pipeline = pipeline_config_for(&*arch);
  }
  auto r = calib::relevel(views, *cal, o);
  if (!r) {
    std::cerr << "palvol calibrate relevel: refused: " << r.error().message << "\n";
    return 3;
  }
  std::printf("re-levelled from the floor, capture %s, calibration %s\n", dir.c_str(), file.c_str());
  std::printf("  %-8s %8s %10s %10s %12s %11s\n", "camera", "floor", "tilt deg", "height mm", "before mm", "after mm");
  for (const auto& c : r->cameras)
    std::printf("  %-8s %8d %10.3f %10.1f %12.1f %11.1f\n", c.name.c_str(), c.floor_points, c.tilt_deg, c.height_mm, c.before_mm,
                c.after_mm);
  return write_out(a, r->calibration, {dir, file}, " (a new calibration: palvold records its id with every result)");
}

int cmd_demo_calibration(const Args& a) {
  auto arch = arch_from(a);
  if (!arch) return a.bad(arch.error().message);
  auto off = effects_off(a);
  if (!off) return a.bad(off.error().message);
  if (*off) arch->effects = SensorEffects::none();
  auto seed = a.integer("seed", 1, 0, 1'000'000);
  if (!seed) return a.bad(seed.error().message);
  std::printf("palvol calibrate demo: arch %s, effects %s, poses perturbed by 30 mm and 2 deg (reference keeps its pose)\n",
              arch->name.c_str(), a.value("effects").value_or("all").c_str());
  {
    // The empty arch (§3.1): the floor per camera through the true poses.
    const Capture empty = sim::simulate(*arch, sim::Scene{}, static_cast<std::uint64_t>(*seed));
    auto g = calib::calibrate_ground(commissioning::views_of(empty));
    if (g) {
      std::printf("\nground (empty arch, true poses)\n");
      for (const auto& c : g->cameras)
        std::printf("  %-8s inliers %5.1f %%, RMS %5.2f mm, tilt %.3f deg, height %+.2f mm%s\n", c.name.c_str(),
                    100 * c.inlier_ratio, c.rms_mm, c.tilt_deg, 1000 * c.height_m, c.refusal.empty() ? "" : "  REFUSED");
    }
    if (auto out = a.value("out")) {
      const std::filesystem::path dir = std::filesystem::path(*out) / "empty" / "capture";
      if (auto w = write_capture(empty, dir); !w) return a.failed(w.error().message);
      std::printf("  empty arch written to %s\n", dir.c_str());
    }
  }
  for (const char* method : {"manual", "auto"}) {
    calib::ExtrinsicsOptions o;
    o.icp.enabled = !a.flag("no-icp");
    auto in = commissioning::simulated_inputs(*arch, method, static_cast<std::uint64_t>(*seed));
    if (!in) return a.bad(in.error().message);
    auto r = commissioning::calibrate(*in, o);
    if (!r) {
      std::printf("\n%s: refused: %s\n", method, r.error().message.c_str());
      continue;
    }
    std::printf("\n%s (%s)\n", method,
                method == std::string("manual") ? "keypoints, Arun's SVD, ICP" : "reference box planes, ICP");
    print_calibration(r->calibration);
    for (std::size_t i = 0; i < r->truth.size(); ++i)
      std::printf("  %-8s pose error %.2f mm, %.3f deg\n", r->calibration.cameras[i].name.c_str(),
                  calib::translation_mm(r->calibration.cameras[i].camera_to_world, r->truth[i]),
                  calib::rotation_deg(r->calibration.cameras[i].camera_to_world, r->truth[i]));
    if (auto out = a.value("out")) {
      // The inputs, so the real commands can be run on them.
      const std::filesystem::path dir = std::filesystem::path(*out) / method;
      if (auto w = commissioning::write_inputs(*in, dir); !w) return a.failed(w.error().message);
      std::printf("  inputs written to %s\n", dir.c_str());
    }
  }
  return 0;
}

}  // namespace

int cmd_calibrate(const std::vector<std::string>& argv) {
  if (auto code = no_subcommand(kCalibrate, argv, {"ground", "extrinsics", "auto", "check", "relevel", "demo"})) return *code;
  const std::string sub = argv[0];
  const Command& command = sub == "ground"       ? kGround
                           : sub == "extrinsics" ? kExtrinsics
                           : sub == "auto"       ? kAuto
                           : sub == "check"      ? kCheck
                           : sub == "relevel"    ? kRelevel
                                                 : kDemo;
  const Args a(command, after_first(argv));
  if (auto code = a.exit_now()) return *code;
  if (sub == "demo") {
    if (!a.positional().empty()) return a.usage_error("unexpected argument \"" + a.positional()[0] + "\"");
    if (auto out = a.value("out")) {
      if (auto ok = prepare_output_dir(*out, "out"); !ok) return a.bad(ok.error());
    }
    return cmd_demo_calibration(a);
  }
  if (a.positional().size() != 1)
    return a.usage_error(a.positional().empty() ? "no CAPTURE" : "one CAPTURE, got " + std::to_string(a.positional().size()));
  const char* required = sub == "extrinsics" ? "points" : sub == "auto" ? "target" : sub == "relevel" ? "calibration" : nullptr;
  if (required && !a.value(required)) return a.usage_error(std::string("needs --") + required + " FILE (docs/calibration.md)");
  if (auto out = a.value("out")) {
    if (auto ok = check_output_file(*out, "out"); !ok) return a.bad(ok.error());
  }
  if (auto report = a.value("report")) {
    if (auto ok = prepare_output_dir(*report, "report"); !ok) return a.bad(ok.error());
  }
  const std::string dir = a.positional()[0];
  auto capture = read_capture(dir);
  if (!capture) return a.bad(capture.error().message);
  const auto views = commissioning::views_of(*capture);

  if (sub == "relevel") return cmd_relevel(a, dir, views);

  if (sub == "ground") {
    calib::GroundOptions o;
    auto ref = reference_of(a, views);
    auto ratio = number(a, "min-inlier-ratio", o.min_inlier_ratio);
    if (!ref) return a.bad(ref.error().message);
    if (!ratio) return a.bad(ratio.error().message);
    o.reference = *ref;
    o.min_inlier_ratio = *ratio;
    auto g = calib::calibrate_ground(views, o);
    if (!g) return a.bad(g.error().message);
    std::printf("ground plane (RANSAC, inliers within max(%.0f mm, 2.5 sigma of the depth noise)), capture %s\n",
                o.distance_m * 1000, dir.c_str());
    std::printf("  %-8s %8s %8s %8s %9s %9s\n", "camera", "points", "inliers", "RMS mm", "tilt deg", "height m");
    for (const auto& c : g->cameras)
      std::printf("  %-8s %8d %7.1f%% %8.2f %9.2f %9.3f%s\n", c.name.c_str(), c.points, 100 * c.inlier_ratio, c.rms_mm,
                  c.tilt_deg, c.height_m, c.refusal.empty() ? "" : "  REFUSED");
    if (!g->ok()) {
      for (const auto& c : g->cameras)
        if (!c.refusal.empty()) std::cerr << "palvol calibrate ground: refused: " << c.refusal << "\n";
      return 3;
    }
    calib::Calibration cal;
    cal.created = utc_now_iso8601();
    cal.method = "ground";
    cal.reference = views[static_cast<std::size_t>(g->reference)].model.name;
    cal.ground = g->ground;
    for (std::size_t i = 0; i < views.size(); ++i)
      cal.cameras.push_back(
          {views[i].model.name, views[i].model.camera_to_world, static_cast<int>(i) == g->reference, 0, 0, false, "", 0, 0, 0});
    return finish(a, cal, dir);
  }

  if (sub == "extrinsics" || sub == "auto") {
    auto o = options(a, views);
    if (!o) return a.bad(o.error().message);
    Result<calib::Calibration> cal = fail("");
    if (sub == "extrinsics") {
      const std::string file = *a.value("points");  // required: checked before the capture is read
      auto kp = calib::read_keypoints(file);
      if (!kp) return a.bad(kp.error().message);
      cal = calib::calibrate_extrinsics(views, *kp, *o);
    } else {
      const std::string file = *a.value("target");  // required: checked before the capture is read
      auto t = calib::read_target(file);
      if (!t) return a.bad(t.error().message);
      cal = calib::calibrate_auto(views, *t, *o);
    }
    if (!cal) {
      std::cerr << "palvol calibrate " << sub << ": refused: " << cal.error().message << "\n";
      return 3;
    }
    std::printf("%s calibration, capture %s\n", sub == "auto" ? "automatic (reference box)" : "manual (keypoints)", dir.c_str());
    if (auto gf = a.value("ground")) {
      // The floor from `calibrate ground` on the empty arch (§3.1: the floor is calibrated with
      // nothing else in view), instead of the reference camera's floor in this capture.
      auto g = calib::read_calibration(*gf);
      if (!g) return a.bad(g.error().message);
      if (g->reference != cal->reference)
        return a.bad(*gf + ": reference_camera: \"" + g->reference + "\", but this calibration's reference is \"" +
                     cal->reference + "\"");
      cal->ground = g->ground;
      print_calibration(*cal);
      return write_out(a, *cal, {dir, *gf});
    }
    return finish(a, *cal, dir);
  }

  // check
  std::vector<Pose> poses;
  for (const auto& v : views) poses.push_back(v.model.camera_to_world);
  if (auto f = a.value("calibration")) {
    auto cal = calib::read_calibration(*f);
    if (!cal) return a.bad(cal.error().message);
    std::vector<CameraModel> models;
    for (const auto& v : views) models.push_back(v.model);
    GroundPlane g;
    if (auto r = calib::apply(*cal, models, g); !r) return a.bad(*f + ": " + r.error().message);
    for (std::size_t i = 0; i < models.size(); ++i) poses[i] = models[i].camera_to_world;
  }
  auto bound = number(a, "max-residual-mm", 6.0);
  if (!bound) return a.bad(bound.error().message);
  auto stamp = report::capture_stamp(dir, *capture, a.value("calibration"));
  if (!stamp) return a.bad(stamp.error().message);
  const auto pairs = calib::overlap_residuals(views, poses);
  std::printf("overlap residuals (point to plane, 1 cm voxels), capture %s\n", dir.c_str());
  std::printf("  %-16s %9s %10s %8s  %s\n", "pair", "overlap", "median mm", "RMS mm", "verdict");
  int checked = 0, drifted = 0;
  for (const auto& p : pairs) {
    const std::string name =
        views[static_cast<std::size_t>(p.a)].model.name + "-" + views[static_cast<std::size_t>(p.b)].model.name;
    char verdict[96];
    if (p.overlap_points == 0)
      std::snprintf(verdict, sizeof verdict, "not checked (no overlap)");
    else
      std::snprintf(verdict, sizeof verdict, "median %.1f mm (threshold %.1f mm): %s", p.median_mm, *bound,
                    p.median_mm > *bound ? "DRIFT" : "OK");
    checked += p.overlap_points > 0;
    drifted += p.overlap_points > 0 && p.median_mm > *bound;
    std::printf("  %-16s %9d %10.2f %8.2f  %s\n", name.c_str(), p.overlap_points, p.median_mm, p.rms_mm, verdict);
  }
  if (auto r = a.value("report")) {
    if (auto w = write_check_report(*r, views, poses, *stamp); !w) return a.failed(w.error().message);
    std::printf("  report written to %s (fused-top.png, fused-side.png)\n", r->c_str());
  }
  // PASS (exit 0) only when some pair overlaps and none is above the threshold.
  if (checked == 0) {
    std::printf("calibration check: FAIL (no two cameras overlap: nothing to compare)\n");
    return 3;
  }
  if (drifted > 0) {
    std::printf("calibration check: FAIL (%d of %d pairs above %.1f mm)\n", drifted, checked, *bound);
    std::cerr << "palvol calibrate check: the cameras disagree by more than " << *bound
              << " mm (median): a camera has moved; recalibrate\n";
    return 3;
  }
  std::printf("calibration check: PASS (%d pairs within %.1f mm)\n", checked, *bound);
  return 0;
}

}  // namespace palvol::cli
