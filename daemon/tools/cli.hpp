// Shared pieces of the palvol command-line tool: argument parsing, the data directory, the error
// against a capture's truth. The commands parse their arguments, call the libraries (pipeline, hal,
// study, report, commissioning) and print.
#pragma once

#include "palvol/base/result.hpp"
#include "palvol/hal/arch.hpp"
#include "palvol/hal/capture.hpp"
#include "palvol/pipeline/pipeline.hpp"

#include <filesystem>
#include <map>
#include <optional>
#include <string>
#include <vector>

namespace palvol::cli {

// What a command declares: its name as the user types it ("palvol measure", "palvol calibrate
// ground"), its usage (the text --help prints to stdout and a usage error to stderr; it ends in a
// newline) and its options.
struct Command {
  const char* name;
  std::string usage;
  std::vector<std::string> value_options = {};
  std::vector<std::string> flags = {};
};

// "--name value", "--name=value" and "--flag" options plus positional arguments, by a Command's
// declaration; --help and -h anywhere; anything not declared is an error.
class Args {
 public:
  Args(const Command& command, std::vector<std::string> argv);
  // Whether the command is to stop before it runs, having printed why: 0 for --help or -h (the
  // usage to stdout), 2 for a parse error (the error and the usage to stderr); nullopt to run.
  [[nodiscard]] std::optional<int> exit_now() const;
  // A usage error the command finds (a missing argument, options that do not go together):
  // "NAME: MESSAGE" and the usage to stderr. Returns 2.
  int usage_error(const std::string& message) const;
  // Bad input (a file, a value): "NAME: MESSAGE" to stderr. Returns 2.
  int bad(const std::string& message) const;
  int bad(const Error& e) const { return bad(e.message); }
  // A failure while running (a report that cannot be written, a device that stops): "NAME:
  // MESSAGE" to stderr. Returns 1.
  int failed(const std::string& message) const;

  [[nodiscard]] const std::vector<std::string>& positional() const { return positional_; }
  [[nodiscard]] std::optional<std::string> value(const std::string& name) const;
  [[nodiscard]] bool flag(const std::string& name) const;
  // Integer option in [lo, hi]; the error names the option.
  [[nodiscard]] Result<long> integer(const std::string& name, long fallback, long lo, long hi) const;
  // Number option in [lo, hi]; the error names the option.
  [[nodiscard]] Result<double> number(const std::string& name, double fallback, double lo, double hi) const;

 private:
  const Command* command_;
  std::vector<std::string> positional_;
  std::map<std::string, std::string> values_;
  std::vector<std::string> flags_set_;
  bool help_ = false;
  std::optional<Error> error_;
};

// A command made of subcommands ("palvol calibrate ground ..."): nullopt when argv starts with
// one of `subcommands` (the caller runs it on the rest). Else prints as Args does and returns the
// exit code: for --help or -h the group's usage to stdout, 0; for none or an unknown one the
// error and the usage to stderr, 2.
[[nodiscard]] std::optional<int> no_subcommand(const Command& group, const std::vector<std::string>& argv,
                                               const std::vector<std::string>& subcommands);

// The arguments after a subcommand's name.
[[nodiscard]] inline std::vector<std::string> after_first(const std::vector<std::string>& argv) {
  return {argv.begin() + (argv.empty() ? 0 : 1), argv.end()};
}

// An output directory (--report, --out) made ready before any work: created if missing; refused,
// naming the option and the path, when it cannot be created or written.
[[nodiscard]] Result<> prepare_output_dir(const std::string& path, const std::string& option);

// An output file (--out FILE, --plot FILE): not a directory, in a directory that exists and can
// be written; refused, naming the option and the path. Checked before any work.
[[nodiscard]] Result<> check_output_file(const std::string& path, const std::string& option);

// Where shipped data lives: $PALVOL_DATA_DIR, else the source tree's etc/ (set at build time).
[[nodiscard]] std::filesystem::path data_dir();

// Parses "voxel", "planes", "heightmap" or "all".
[[nodiscard]] Result<MethodMask> parse_methods(const std::string& s);

// The arch named by --arch, else the paper's arch.
[[nodiscard]] Result<Arch> arch_from(const Args& args);

// --effects all|none (default all): true for none, the simulated sensors without their effects.
[[nodiscard]] Result<bool> effects_off(const Args& args);

// Error of a measurement against a capture's truth.
struct TruthError {
  double volume_pct = 0;                              // signed, (measured - true) / true
  double length_mm = 0, width_mm = 0, height_mm = 0;  // signed
};
[[nodiscard]] TruthError error_against(const MethodResult& r, const Truth& t);

// Pipeline configuration for a capture measured on its own: defaults plus the arch's working volume.
[[nodiscard]] PipelineConfig pipeline_config_for(const Arch* arch);

int cmd_simulate(const std::vector<std::string>& argv);
int cmd_measure(const std::vector<std::string>& argv);
int cmd_bench(const std::vector<std::string>& argv);
int cmd_demo(const std::vector<std::string>& argv);
int cmd_study(const std::vector<std::string>& argv);
int cmd_journal(const std::vector<std::string>& argv);  // journal show|export (palvold)
int cmd_calibrate(const std::vector<std::string>& argv);
int cmd_devices(const std::vector<std::string>& argv);  // USB cameras, their serials, ports, nodes, roles
int cmd_record(const std::vector<std::string>& argv);   // captures from the cameras a palvold config names

}  // namespace palvol::cli
