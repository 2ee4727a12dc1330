#include "cli.hpp"

#include "palvol/base/numeric.hpp"

#include <unistd.h>

#include <algorithm>
#include <cctype>
#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <system_error>

#ifndef PALVOL_DEFAULT_DATA_DIR
#define PALVOL_DEFAULT_DATA_DIR "/usr/share/palvol"
#endif

namespace palvol::cli {

namespace {

// An option's name, or nullopt for a positional argument: "--name" (and "--name=value"), and "-x"
// for a short one (only -h is known); "-" alone and "-1.5" are positional.
std::optional<std::string> option_name(const std::string& a) {
  if (a.size() > 2 && a.rfind("--", 0) == 0)
    return a.substr(2, a.find('=') == std::string::npos ? std::string::npos : a.find('=') - 2);
  if (a.size() >= 2 && a[0] == '-' && std::isalpha(static_cast<unsigned char>(a[1]))) return a;
  return std::nullopt;
}

bool contains(const std::vector<std::string>& v, const std::string& s) { return std::find(v.begin(), v.end(), s) != v.end(); }

}  // namespace

Args::Args(const Command& command, std::vector<std::string> argv) : command_(&command) {
  const auto error = [&](std::string message) {
    if (!error_) error_ = Error{std::move(message)};
  };
  for (std::size_t i = 0; i < argv.size(); ++i) {
    const std::string& a = argv[i];
    const auto name = option_name(a);
    if (!name) {
      positional_.push_back(a);
      continue;
    }
    const bool has_eq = a.rfind("--", 0) == 0 && a.find('=') != std::string::npos;
    if (*name == "help" || *name == "-h") {
      help_ = true;
    } else if (contains(command.flags, *name)) {
      if (has_eq) error("option --" + *name + " takes no value");
      flags_set_.push_back(*name);
    } else if (contains(command.value_options, *name)) {
      if (has_eq) {
        values_[*name] = a.substr(a.find('=') + 1);
      } else if (i + 1 >= argv.size()) {
        error("option --" + *name + " needs a value");
      } else {
        values_[*name] = argv[++i];
      }
    } else {
      std::string known;
      for (const auto& o : command.value_options) known += " --" + o;
      for (const auto& o : command.flags) known += " --" + o;
      error("unknown option " + a.substr(0, a.find('=')) + (known.empty() ? " (it takes none)" : " (known:" + known + ")"));
    }
  }
}

std::optional<int> Args::exit_now() const {
  if (help_) {
    std::fputs(command_->usage.c_str(), stdout);
    return 0;
  }
  if (error_) return usage_error(error_->message);
  return std::nullopt;
}

int Args::usage_error(const std::string& message) const {
  std::fprintf(stderr, "%s: %s\n%s", command_->name, message.c_str(), command_->usage.c_str());
  return 2;
}

int Args::bad(const std::string& message) const {
  std::fprintf(stderr, "%s: %s\n", command_->name, message.c_str());
  return 2;
}

int Args::failed(const std::string& message) const {
  std::fprintf(stderr, "%s: %s\n", command_->name, message.c_str());
  return 1;
}

std::optional<std::string> Args::value(const std::string& name) const {
  auto it = values_.find(name);
  if (it == values_.end()) return std::nullopt;
  return it->second;
}

bool Args::flag(const std::string& name) const { return contains(flags_set_, name); }

Result<long> Args::integer(const std::string& name, long fallback, long lo, long hi) const {
  auto v = value(name);
  if (!v) return fallback;
  char* end = nullptr;
  errno = 0;
  const long n = std::strtol(v->c_str(), &end, 10);
  if (v->empty() || *end != '\0' || errno == ERANGE || n < lo || n > hi)
    return fail("option --" + name + ": expected an integer in [" + std::to_string(lo) + ", " + std::to_string(hi) + "], got \"" +
                *v + "\"");
  return n;
}

Result<double> Args::number(const std::string& name, double fallback, double lo, double hi) const {
  auto v = value(name);
  if (!v) return fallback;
  char* end = nullptr;
  const double x = std::strtod(v->c_str(), &end);
  if (v->empty() || *end != '\0' || !std::isfinite(x) || x < lo || x > hi)
    return fail("option --" + name + ": expected a number in [" + format_number(lo) + ", " + format_number(hi) + "], got \"" +
                *v + "\"");
  return x;
}

std::optional<int> no_subcommand(const Command& group, const std::vector<std::string>& argv,
                                 const std::vector<std::string>& subcommands) {
  if (!argv.empty() && contains(subcommands, argv[0])) return std::nullopt;
  const Args args(group, argv);
  if (auto code = args.exit_now()) return code;
  std::string known;
  for (const auto& s : subcommands) known += (known.empty() ? "" : ", ") + s;
  const char* kind = std::strchr(group.name, ' ') ? "subcommand" : "command";
  if (argv.empty()) return args.usage_error(std::string("no ") + kind + " (" + known + ")");
  return args.usage_error(std::string("unknown ") + kind + " \"" + argv[0] + "\" (known: " + known + ")");
}

Result<> prepare_output_dir(const std::string& path, const std::string& option) {
  std::error_code ec;
  if (std::filesystem::exists(path, ec) && !std::filesystem::is_directory(path, ec))
    return fail("option --" + option + ": " + path + ": exists and is not a directory");
  std::filesystem::create_directories(path, ec);
  if (ec) return fail("option --" + option + ": " + path + ": cannot create the directory: " + ec.message());
  if (::access(path.c_str(), W_OK | X_OK) != 0)
    return fail("option --" + option + ": " + path + ": cannot write there: " + std::strerror(errno));
  return {};
}

Result<> check_output_file(const std::string& path, const std::string& option) {
  std::error_code ec;
  if (std::filesystem::is_directory(path, ec))
    return fail("option --" + option + ": " + path + ": is a directory (expected a file name)");
  std::filesystem::path dir = std::filesystem::path(path).parent_path();
  if (dir.empty()) dir = ".";
  if (!std::filesystem::is_directory(dir, ec)) return fail("option --" + option + ": " + path + ": no directory " + dir.string());
  if (::access(dir.c_str(), W_OK | X_OK) != 0)
    return fail("option --" + option + ": " + path + ": cannot write in " + dir.string() + ": " + std::strerror(errno));
  return {};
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

Result<bool> effects_off(const Args& args) {
  const std::string e = args.value("effects").value_or("all");
  if (e != "all" && e != "none") return fail("option --effects: expected all or none, got \"" + e + "\"");
  return e == "none";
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
