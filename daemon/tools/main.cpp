// palvol: the command-line tool (measure captures, simulate the arch, benchmark accuracy).
#include "cli.hpp"

#include "palvol/base/version.hpp"

#include <cstdio>
#include <cstring>
#include <string>
#include <vector>

namespace {
void usage(std::FILE* to) {
  std::fputs(
      "usage: palvol COMMAND [ARGS]\n"
      "  measure DIR [--method voxel|planes|heightmap|all] [--json] [--report OUTDIR] [--arch FILE] [--calibration FILE]\n"
      "  simulate --scene FILE [--seed N] [--arch FILE] [--effects all|none] --out DIR\n"
      "  bench accuracy [--scenes DIR] [--seeds N] [--arch FILE] [--effects all|none] [--calibration true|manual|auto|all]\n"
      "  calibrate ground|extrinsics|auto|check|demo ...  (palvol calibrate for details)\n"
      "  demo [--count N] [--scenes DIR] [--arch FILE]\n"
      "  study precision|interference|sweep ...   (camera precision, accuracy, interference: paper §2)\n"
      "  journal show FILE | journal export --csv FILE   (palvold's measurement journal)\n"
      "  devices [--sysfs DIR] [--config FILE] [--all]   (USB cameras: serial, port, video nodes, bound role)\n"
      "  record --config FILE --out DIR [--count N] [--interval-ms MS]   (captures from palvold's cameras)\n"
      "  --version   print the version and build\n",
      to);
}
}  // namespace

int main(int argc, char** argv) {
  if (argc < 2) {
    usage(stderr);
    return 2;
  }
  if (!std::strcmp(argv[1], "--help") || !std::strcmp(argv[1], "-h")) {
    usage(stdout);
    return 0;
  }
  if (!std::strcmp(argv[1], "--version")) {
    std::printf("palvol %s (commit %s, %s, %s)\n", palvol::kVersion, palvol::kBuildCommit, palvol::kBuildType,
                palvol::kTargetArch);
    return 0;
  }
  const std::string cmd = argv[1];
  const std::vector<std::string> rest(argv + 2, argv + argc);
  using namespace palvol::cli;
  if (cmd == "measure") return cmd_measure(rest);
  if (cmd == "simulate") return cmd_simulate(rest);
  if (cmd == "bench") return cmd_bench(rest);
  if (cmd == "demo") return cmd_demo(rest);
  if (cmd == "study") return cmd_study(rest);
  if (cmd == "journal") return cmd_journal(rest);
  if (cmd == "devices") return cmd_devices(rest);
  if (cmd == "record") return cmd_record(rest);
#if PALVOL_WITH_CALIBRATION
  if (cmd == "calibrate") return cmd_calibrate(rest);
#else
  if (cmd == "calibrate") {
    std::fputs(
        "palvol calibrate: this build has no commissioning (it needs PCL, which only the host build has; docs/building.md)\n",
        stderr);
    return 2;
  }
#endif
  std::fprintf(stderr, "palvol: unknown command \"%s\"\n", cmd.c_str());
  usage(stderr);
  return 2;
}
