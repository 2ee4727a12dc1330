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

// "--name value" and "--flag" options plus positional arguments; anything not declared is an error.
class Args {
 public:
  Args(std::vector<std::string> argv, std::vector<std::string> value_options, std::vector<std::string> flags);
  [[nodiscard]] const std::optional<Error>& error() const { return error_; }
  [[nodiscard]] const std::vector<std::string>& positional() const { return positional_; }
  [[nodiscard]] std::optional<std::string> value(const std::string& name) const;
  [[nodiscard]] bool flag(const std::string& name) const;
  // Integer option in [lo, hi]; the error names the option.
  [[nodiscard]] Result<long> integer(const std::string& name, long fallback, long lo, long hi) const;

 private:
  std::vector<std::string> positional_;
  std::map<std::string, std::string> values_;
  std::vector<std::string> flags_set_;
  std::optional<Error> error_;
};

// Where shipped data lives: $PALVOL_DATA_DIR, else the source tree's etc/ (set at build time).
[[nodiscard]] std::filesystem::path data_dir();

// Parses "voxel", "planes", "heightmap" or "all".
[[nodiscard]] Result<MethodMask> parse_methods(const std::string& s);

// The arch named by --arch, else the paper's arch.
[[nodiscard]] Result<Arch> arch_from(const Args& args);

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
