#include "cli.hpp"

#include <algorithm>
#include <cstdlib>
#include <filesystem>
#include <system_error>

#ifndef PALVOL_DEFAULT_DATA_DIR
#define PALVOL_DEFAULT_DATA_DIR "/usr/share/palvol"
#endif

namespace palvol::cli {

Args::Args(std::vector<std::string> argv, std::vector<std::string> value_options, std::vector<std::string> flags) {
  for (std::size_t i = 0; i < argv.size(); ++i) {
    const std::string& a = argv[i];
    if (a.rfind("--", 0) != 0) {
      positional_.push_back(a);
      continue;
    }
    std::string name = a.substr(2), val;
    const bool has_eq = name.find('=') != std::string::npos;
    if (has_eq) {
      val = name.substr(name.find('=') + 1);
      name = name.substr(0, name.find('='));
    }
    if (std::find(flags.begin(), flags.end(), name) != flags.end()) {
      if (has_eq) {
        error_ = Error{"option --" + name + " takes no value"};
        return;
      }
      flags_set_.push_back(name);
    } else if (std::find(value_options.begin(), value_options.end(), name) != value_options.end()) {
      if (!has_eq) {
        if (i + 1 >= argv.size()) {
          error_ = Error{"option --" + name + " needs a value"};
          return;
        }
        val = argv[++i];
      }
      values_[name] = val;
    } else {
      std::string known;
      for (const auto& o : value_options) known += " --" + o;
      for (const auto& o : flags) known += " --" + o;
      error_ = Error{"unknown option " + a + " (known:" + known + ")"};
      return;
    }
  }
}

std::optional<std::string> Args::value(const std::string& name) const {
  auto it = values_.find(name);
  if (it == values_.end()) return std::nullopt;
  return it->second;
}

bool Args::flag(const std::string& name) const {
  return std::find(flags_set_.begin(), flags_set_.end(), name) != flags_set_.end();
}

Result<long> Args::integer(const std::string& name, long fallback, long lo, long hi) const {
  auto v = value(name);
  if (!v) return fallback;
  char* end = nullptr;
  const long n = std::strtol(v->c_str(), &end, 10);
  if (v->empty() || *end != '\0' || n < lo || n > hi)
    return fail("option --" + name + ": expected an integer in [" + std::to_string(lo) + ", " + std::to_string(hi) + "], got \"" +
                *v + "\"");
  return n;
}

std::filesystem::path data_dir() {
  if (const char* e = std::getenv("PALVOL_DATA_DIR"); e && *e) return e;
  // A build runs from its source tree's etc/; the Debian package installs the same files to
  // /etc/palvol, where a binary built elsewhere and copied to the box finds them.
  std::error_code ec;
  if (std::filesystem::is_directory(PALVOL_DEFAULT_DATA_DIR, ec)) return PALVOL_DEFAULT_DATA_DIR;
  return "/etc/palvol";
}

Result<MethodMask> parse_methods(const std::string& s) {
  if (s == "voxel") return method_bit(VolumeMethod::Voxel);
  if (s == "planes") return method_bit(VolumeMethod::Planes);
  if (s == "heightmap") return method_bit(VolumeMethod::HeightMap);
  if (s == "all") return kAllMethods;
  return fail("option --method: expected voxel, planes, heightmap or all, got \"" + s + "\"");
}

Result<Arch> arch_from(const Args& args) {
  if (auto a = args.value("arch")) return load_arch(*a);
  return paper_arch();
}

TruthError error_against(const MethodResult& r, const Truth& t) {
  TruthError e;
  e.volume_pct = t.volume_m3 > 0 ? (r.volume_m3 - t.volume_m3) / t.volume_m3 * 100.0 : 0.0;
  e.length_mm = r.dims.length_m * 1000.0 - t.length_mm;
  e.width_mm = r.dims.width_m * 1000.0 - t.width_mm;
  e.height_mm = r.dims.height_m * 1000.0 - t.height_mm;
  return e;
}

PipelineConfig pipeline_config_for(const Arch* arch) {
  PipelineConfig c;
  if (arch) c.working_volume = arch->working_volume;
  return c;
}

}  // namespace palvol::cli
