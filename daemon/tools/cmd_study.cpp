// palvol study precision | interference | sweep: the paper's §2 camera study (Figs. 4-11).
#include "cli.hpp"
#include "progress.hpp"

#include "palvol/report/study_pictures.hpp"
#include "palvol/study/study.hpp"

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <iostream>

namespace palvol::cli {

namespace {

// Each command's synopsis, shown in its own usage and in the group's.
const std::string kPrecisionSynopsis =
    "palvol study precision CAPTURES... [--camera NAME] [--target-distance M | --target-plane a,b,c,d]\n"
    "                              [--target-tolerance PCT] [--report OUTDIR]\n";
const std::string kInterferenceSynopsis =
    "palvol study interference --alone CAPTURES... --together CAPTURES... [--camera NAME]\n"
    "                              [--target-distance M | --target-plane a,b,c,d] [--report OUTDIR]\n";
const std::string kSweepSynopsis = "palvol study sweep [--frames N] [--distances M,M,...] [--plot FILE.svg]\n";

const Command kStudy{"palvol study",
                     "usage: palvol study precision|interference|sweep ...   (the paper's §2; docs/sensors.md)\n"
                     "       " +
                         kPrecisionSynopsis + "       " + kInterferenceSynopsis + "       " + kSweepSynopsis};
const Command kPrecision{
    "palvol study precision",
    "usage: " + kPrecisionSynopsis +
        "  one camera's per-pixel σ of depth over 2 or more captures of a static scene, its dropout and, with a\n"
        "  flat target at a known distance or plane, its error (the paper's Figs. 4-7)\n",
    {"camera", "target-distance", "target-plane", "target-tolerance", "report"}};
const Command kInterference{
    "palvol study interference",
    "usage: " + kInterferenceSynopsis +
        "  the same camera alone and with a second device running: σ, dropout and depth change, and where\n"
        "  in the image it is affected (the paper's Figs. 8-11)\n",
    {"camera", "target-distance", "target-plane", "target-tolerance", "report"}};
const Command kSweep{"palvol study sweep",
                     "usage: " + kSweepSynopsis +
                         "  a flat target facing one simulated camera of each technology, four materials, at each\n"
                         "  distance (0.8 ... 4 m): σ and error against the sensor model (the paper's Figs. 4 and 6)\n",
                     {"frames", "distances", "plot"}};

const char* tech_name(Technology t) { return t == Technology::StructuredLight ? "structured light" : "ToF"; }

Result<std::optional<study::Target>> target_from(const Args& args) {
  const bool dist = args.value("target-distance").has_value(), plane = args.value("target-plane").has_value();
  if (dist && plane) return fail("give either --target-distance or --target-plane, not both");
  if (!dist && !plane) {
    if (args.value("target-tolerance")) return fail("option --target-tolerance needs a target");
    return std::optional<study::Target>{};
  }
  study::Target t;
  if (dist) {
    PALVOL_TRY(d, args.number("target-distance", 0, 0.01, 100.0));
    t.distance_m = d;
  } else {
    PALVOL_TRY(p, study::parse_plane(*args.value("target-plane")));
    t.world_plane = p;
  }
  if (args.value("target-tolerance")) {
    PALVOL_TRY(tol, args.number("target-tolerance", 0, 0.1, 100.0));
    t.tolerance = tol / 100.0;
  }
  return std::optional<study::Target>{t};
}

void print_precision(const study::Precision& p) {
  std::printf("camera \"%s\" (%s, %dx%d), %d frames%s\n", p.camera.c_str(), tech_name(p.technology), p.width, p.height, p.frames,
              p.has_target ? ", pixels on the target" : ", every pixel with data");
  std::printf("  %-28s %8s %11s %13s\n", "region", "pixels", "mean σ mm", "median σ mm");
  const std::pair<const char*, const study::RegionStats*> rows[] = {{"all", &p.all},
                                                                    {"image centre (middle third)", &p.centre},
                                                                    {"image border (outer 10 %)", &p.border},
                                                                    {"interior (off contours)", &p.interior},
                                                                    {"contours (within 2 px)", &p.contours}};
  for (const auto& [name, r] : rows)
    std::printf("  %-28s %8d %11.2f %13.2f\n", name, r->pixels, r->mean_sigma_mm, r->median_sigma_mm);
  std::printf("  dropout: %.2f %% of these pixels lack data in at least one frame\n", p.dropout_pct);
  if (p.has_target)
    std::printf("  accuracy: target depth %.1f mm, mean error %+.2f mm (%+.3f %%), RMS error %.2f mm\n", p.target_depth_mm,
                p.mean_error_mm, 100.0 * p.mean_error_mm / p.target_depth_mm, p.rms_error_mm);
  if (!p.amplitude.empty()) std::printf("  mean ToF amplitude: %.0f counts\n", p.mean_amplitude);
}

int cmd_precision(const std::vector<std::string>& argv) {
  const Args args(kPrecision, argv);
  if (auto code = args.exit_now()) return *code;
  if (args.positional().size() < 2)
    return args.usage_error("needs at least 2 captures of a static scene, got " + std::to_string(args.positional().size()));
  auto target = target_from(args);
  if (!target) return args.bad(target.error());
  if (auto dir = args.value("report")) {
    if (auto ok = prepare_output_dir(*dir, "report"); !ok) return args.bad(ok.error());
  }
  auto p = study::precision_of(args.positional(), args.value("camera").value_or(""), *target);
  if (!p) return args.bad(p.error());
  print_precision(*p);
  if (auto dir = args.value("report")) {
    if (auto w = report::write_precision_maps(*dir, *p); !w) return args.failed(w.error().message);
    std::printf("  maps: %s/%s.{depth,sigma%s}.png\n", dir->c_str(), p->camera.c_str(), p->has_target ? ",error" : "");
  }
  return 0;
}

int cmd_interference(const std::vector<std::string>& argv) {
  // --alone and --together each take every capture up to the next option.
  std::vector<std::string> alone, together, rest;
  std::vector<std::string>* list = nullptr;
  for (std::size_t i = 0; i < argv.size(); ++i) {
    const std::string& a = argv[i];
    if (a == "--alone" || a == "--together") {
      list = a == "--alone" ? &alone : &together;
    } else if (a == "--help" || a == "-h") {
      rest.push_back(a);
    } else if (a.rfind("--", 0) == 0) {
      list = nullptr;
      rest.push_back(a);
      if (a.find('=') == std::string::npos && i + 1 < argv.size()) rest.push_back(argv[++i]);
    } else if (list) {
      list->push_back(a);
    } else {
      rest.push_back(a);
    }
  }
  const Args args(kInterference, rest);
  if (auto code = args.exit_now()) return *code;
  if (!args.positional().empty()) return args.usage_error("unexpected argument \"" + args.positional()[0] + "\"");
  for (const auto& [name, l] : {std::pair{"--alone", &alone}, std::pair{"--together", &together}})
    if (l->size() < 2)
      return args.usage_error(std::string(name) + " needs at least 2 captures, got " + std::to_string(l->size()));
  auto target = target_from(args);
  if (!target) return args.bad(target.error());
  if (auto dir = args.value("report")) {
    if (auto ok = prepare_output_dir(*dir, "report"); !ok) return args.bad(ok.error());
  }
  const std::string camera = args.value("camera").value_or("");
  auto a = study::precision_of(alone, camera, *target);
  if (!a) return args.bad("--alone: " + a.error().message);
  auto t = study::precision_of(together, camera, *target);
  if (!t) return args.bad("--together: " + t.error().message);
  auto r = study::compare(std::move(*a), std::move(*t));
  if (!r) return args.bad(r.error());
  std::printf("alone:    ");
  print_precision(r->alone);
  std::printf("together: ");
  print_precision(r->together);
  std::printf("\ninterference (camera \"%s\", %d interior pixels seen in both):\n", r->alone.camera.c_str(), r->common_pixels);
  std::printf("  mean σ %.2f mm alone, %.2f mm together: %+.1f %%\n", r->sigma_alone_mm, r->sigma_together_mm,
              r->sigma_change_pct);
  std::printf("  dropout %.2f %% alone, %.2f %% together\n", r->dropout_alone_pct, r->dropout_together_pct);
  std::printf("  accuracy: mean depth changes by %+.2f mm", r->mean_depth_change_mm);
  if (r->alone.has_target)
    std::printf(" (mean error %+.2f mm alone, %+.2f mm together)", r->alone.mean_error_mm, r->together.mean_error_mm);
  std::printf("\n");
  if (r->found)
    std::printf("  FOUND: %.1f %% of the image is affected, columns %d-%d, rows %d-%d\n", r->affected_pct, r->affected_u0,
                r->affected_u1, r->affected_v0, r->affected_v1);
  else
    std::printf("  none found: no block's σ rose by more than 10 %% nor its holes by 5 points beyond chance\n");
  if (auto dir = args.value("report")) {
    if (auto w = report::write_interference_maps(*dir, *r); !w) return args.failed(w.error().message);
    std::printf("  maps: %s/sigma-{alone,together,change}.png\n", dir->c_str());
  }
  return 0;
}

int cmd_sweep(const std::vector<std::string>& argv) {
  const Args args(kSweep, argv);
  if (auto code = args.exit_now()) return *code;
  if (!args.positional().empty()) return args.usage_error("unexpected argument \"" + args.positional()[0] + "\"");
  auto frames = args.integer("frames", 20, 2, 1000);
  if (!frames) return args.bad(frames.error());
  if (auto plot = args.value("plot")) {
    if (auto ok = check_output_file(*plot, "plot"); !ok) return args.bad(ok.error());
  }
  std::vector<double> distances = {0.8, 1.0, 1.5, 2.0, 2.5, 3.0, 3.5, 4.0};
  if (auto d = args.value("distances")) {
    distances.clear();
    std::size_t pos = 0;
    while (pos <= d->size()) {
      const std::size_t end = std::min(d->find(',', pos), d->size());
      const std::string item = d->substr(pos, end - pos);
      char* stop = nullptr;
      const double x = std::strtod(item.c_str(), &stop);
      if (item.empty() || *stop != '\0' || !(x >= 0.3 && x <= 10))
        return args.bad("option --distances: expected numbers in [0.3, 10] m separated by commas, got \"" + *d + "\"");
      distances.push_back(x);
      pos = end + 1;
    }
  }
  const sim::MaterialId materials[] = {sim::MaterialId::Cardboard, sim::MaterialId::WhitePlastic, sim::MaterialId::BlackPlastic,
                                       sim::MaterialId::Paper};
  std::vector<study::SweepPoint> points;
  Progress progress("palvol study sweep", 2 * std::size(materials) * distances.size(), "points");
  std::printf("palvol study sweep: a flat target facing one simulated camera, %ld frames per point (paper: 100)\n", *frames);
  std::printf("  %-16s %-13s %6s %7s %9s %9s %9s %9s %6s %9s %7s\n", "technology", "material", "dist m", "pixels", "σ mm",
              "median", "interior", "model σ", "ratio", "error mm", "drop %");
  for (const Technology tech : {Technology::StructuredLight, Technology::TimeOfFlight})
    for (const auto mat : materials)
      for (const double d : distances) {
        // Each point its own seeds: independent noise, as separate recordings would have.
        const auto first_seed = 1 + 1000 * static_cast<std::uint64_t>(points.size());
        points.push_back(study::sweep_point(tech, mat, d, static_cast<int>(*frames), first_seed));
        const auto& p = points.back();
        progress.step();
        if (!p.seen) {
          std::printf("  %-16s %-13s %6.2f %7s   no data: out of range or too dark\n", tech_name(tech), sim::material(mat).name,
                      d, "0");
          continue;
        }
        std::printf("  %-16s %-13s %6.2f %7d %9.2f %9.2f %9.2f %9.2f %6.3f %+9.2f %7.2f\n", tech_name(tech),
                    sim::material(mat).name, d, p.pixels, p.sigma_mm, p.median_sigma_mm, p.interior_sigma_mm, p.model_sigma_mm,
                    p.interior_sigma_mm / p.model_sigma_mm, p.mean_error_mm, p.dropout_pct);
      }
  // The curves of Figs. 4 and 6: one column per technology and material.
  for (int fig = 0; fig < 2; ++fig) {
    std::printf("\n%s\n  %6s",
                fig == 0 ? "Fig. 4 - precision, mean per-pixel σ (mm):" : "Fig. 6 - accuracy, mean error (mm):", "dist m");
    for (const Technology tech : {Technology::StructuredLight, Technology::TimeOfFlight})
      for (const auto mat : materials)
        std::printf(" %14s",
                    (std::string(tech == Technology::StructuredLight ? "SL " : "ToF ") + sim::material(mat).name).c_str());
    std::printf("\n");
    for (const double d : distances) {
      std::printf("  %6.2f", d);
      for (const auto& p : points)
        if (p.distance_m == d) {
          if (!p.seen)
            std::printf(" %14s", "-");
          else
            std::printf(fig == 0 ? " %14.2f" : " %+14.2f", fig == 0 ? p.sigma_mm : p.mean_error_mm);
        }
      std::printf("\n");
    }
  }
  if (auto plot = args.value("plot")) {
    if (auto w = report::write_sweep_svg(*plot, points); !w) return args.failed(w.error().message);
    std::printf("\nplot: %s\n", plot->c_str());
  }
  return 0;
}

}  // namespace

int cmd_study(const std::vector<std::string>& argv) {
  if (auto code = no_subcommand(kStudy, argv, {"precision", "interference", "sweep"})) return *code;
  const std::vector<std::string> rest = after_first(argv);
  if (argv[0] == "precision") return cmd_precision(rest);
  if (argv[0] == "interference") return cmd_interference(rest);
  return cmd_sweep(rest);
}

}  // namespace palvol::cli
