// palvol: the command-line tool (measure captures, simulate the arch, benchmark accuracy,
// commission an arch, read palvold's journal). Commands and exit codes: docs/cli.md.
#include "cli.hpp"

#include "palvol/base/version.hpp"

#include <cstdio>
#include <string>
#include <vector>

namespace {

const palvol::cli::Command kPalvol{
    "palvol",
    "usage: palvol COMMAND [ARGS]      (palvol COMMAND --help: the command's options; docs/cli.md)\n"
    "       palvol --help | --version\n"
    "  measure DIR [--method voxel|planes|heightmap|all] [--json] [--report OUTDIR] [--arch FILE] [--calibration FILE]\n"
    "  simulate --scene FILE [--seed N] [--arch FILE] [--effects all|none] --out DIR\n"
    "  simulate --random SEED [--effects all|none] --out DIR\n"
    "  bench accuracy [--scenes DIR] [--seeds N] [--arch FILE] [--effects all|none] [--calibration true|manual|auto|all]\n"
    "  bench accuracy --random N [--seed S] [--json] [--knock] [--effects all|none]\n"
    "  demo [--count N] [--scenes DIR] [--arch FILE]\n"
    "  calibrate ground|extrinsics|auto|check|relevel|demo ...   (commissioning an arch)\n"
    "  study precision|interference|sweep ...   (camera precision, accuracy, interference: paper §2)\n"
    "  journal show FILE | journal export --csv FILE   (palvold's measurement journal)\n"
    "  devices [--sysfs DIR] [--config FILE] [--all]   (USB cameras: serial, port, video nodes, bound role)\n"
    "  record --config FILE --out DIR [--count N] [--interval-ms MS]   (captures from palvold's cameras)\n"
    "exit status: 0 done, 1 failed while running, 2 bad usage or input (the message names the file or\n"
    "option), 3 a refusal: a result not valid, a calibration refused, drift, a damaged journal record\n"};

#if !PALVOL_WITH_CALIBRATION
constexpr const char* kNoCalibration =
    "palvol calibrate: this build has no commissioning (it needs PCL, which only the host build has; docs/building.md)\n";
#endif

}  // namespace

int main(int argc, char** argv) {
  using namespace palvol::cli;
  const std::vector<std::string> all(argv + 1, argv + argc);
  if (all.size() == 1 && all[0] == "--version") {
    std::printf("%s\n", palvol::version_line("palvol").c_str());
    return 0;
  }
  if (auto code = no_subcommand(kPalvol, all,
                                {"measure", "simulate", "bench", "demo", "study", "journal", "devices", "record", "calibrate"}))
    return *code;
  const std::string& cmd = all[0];
  const std::vector<std::string> rest = after_first(all);
  if (cmd == "measure") return cmd_measure(rest);
  if (cmd == "simulate") return cmd_simulate(rest);
  if (cmd == "bench") return cmd_bench(rest);
  if (cmd == "demo") return cmd_demo(rest);
  if (cmd == "study") return cmd_study(rest);
  if (cmd == "journal") return cmd_journal(rest);
  if (cmd == "devices") return cmd_devices(rest);
  if (cmd == "record") return cmd_record(rest);
#if PALVOL_WITH_CALIBRATION
  return cmd_calibrate(rest);
#else
  // Asked for its usage, it says why there is none here, as an answer; run, it is refused.
  const bool help = rest.size() == 1 && (rest[0] == "--help" || rest[0] == "-h");
  std::fputs(kNoCalibration, help ? stdout : stderr);
  return help ? 0 : 2;
#endif
}
