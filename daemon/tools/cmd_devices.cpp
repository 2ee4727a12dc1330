// palvol devices: the cameras on the USB bus with the identity a binding needs (serial, port path)
// and their V4L2 nodes; with --config, which role each is bound to and which bound role is missing.
#include "cli.hpp"

#include "config.hpp"
#include "palvol/hal/usb_devices.hpp"

#include <cstdio>
#include <filesystem>

namespace palvol::cli {

namespace {
const Command kDevices{"palvol devices",
                       "usage: palvol devices [--sysfs DIR] [--config FILE] [--all]\n"
                       "  the USB cameras attached: VID:PID, port path, serial, names, V4L2 nodes (docs/hardware.md)\n"
                       "  --config FILE  palvold's configuration: the role each camera is bound to, and the bound roles\n"
                       "                 not attached (exit 3); bindings that cannot hold are refused (exit 2)\n"
                       "  --all          every USB device, not only cameras\n"
                       "  --sysfs DIR    another sysfs tree than /sys\n",
                       {"sysfs", "config"},
                       {"all"}};
}  // namespace

int cmd_devices(const std::vector<std::string>& argv) {
  const Args args(kDevices, argv);
  if (auto code = args.exit_now()) return *code;
  if (!args.positional().empty()) return args.usage_error("unexpected argument \"" + args.positional()[0] + "\"");
  UsbEnvironment env;
  if (auto s = args.value("sysfs")) {
    std::error_code ec;
    if (!std::filesystem::is_directory(*s, ec))
      return args.bad("option --sysfs: " + *s + ": not a directory (expected a sysfs tree)");
    env.sysfs_root = *s;
  }

  std::vector<UsbBinding> bindings;
  if (auto path = args.value("config")) {
    // The bindings as palvold reads them ([[camera.device]], docs/config.md).
    auto config = daemon::load_config(*path);
    if (!config) return args.bad(config.error());
    for (const daemon::DeviceSettings& d : config->camera.devices)
      if (!d.usb.serial.empty() || !d.usb.port_path.empty()) bindings.push_back(d.usb);
  }

  auto devices = args.flag("all") ? list_usb_devices(env) : list_usb_cameras(env);
  if (!devices) return args.bad(devices.error());
  const auto where = match_bindings(bindings, *devices);

  std::printf("%-9s  %-8s  %-16s  %-40s  %-24s  %s\n", "VID:PID", "PORT", "SERIAL", "MANUFACTURER / PRODUCT", "VIDEO NODES",
              bindings.empty() ? "" : "ROLE");
  for (std::size_t i = 0; i < devices->size(); ++i) {
    const UsbDeviceInfo& d = (*devices)[i];
    std::string nodes;
    for (const auto& n : d.video_nodes) nodes += (nodes.empty() ? "" : ",") + n;
    std::string roles;
    for (std::size_t j = 0; j < bindings.size(); ++j)
      if (where[j] == i)
        roles += (roles.empty() ? "" : ",") + bindings[j].role +
                 (bindings[j].node_index ? "[" + std::to_string(bindings[j].node_index) + "]" : "");
    const std::string names = (d.manufacturer.empty() ? "-" : d.manufacturer) + " / " + (d.product.empty() ? "-" : d.product);
    char vidpid[16];
    std::snprintf(vidpid, sizeof vidpid, "%04x:%04x", d.vendor_id, d.product_id);
    std::printf("%-9s  %-8s  %-16s  %-40s  %-24s  %s\n", vidpid, d.port_path.c_str(), d.serial.empty() ? "-" : d.serial.c_str(),
                names.c_str(), nodes.empty() ? "-" : nodes.c_str(), roles.c_str());
  }
  bool unreadable = false;
  for (const auto& d : *devices) unreadable = unreadable || d.strings_from_sysfs;
  if (unreadable)
    std::printf("(some devices could not be opened: strings read from sysfs; etc/udev/70-palvol.rules gives access)\n");
  if (devices->empty()) std::printf("(no cameras found%s)\n", args.flag("all") ? "" : "; --all lists every USB device");

  int missing = 0;
  for (std::size_t j = 0; j < bindings.size(); ++j)
    if (!where[j]) {
      ++missing;
      std::printf("role %s: %s %s not attached\n", bindings[j].role.c_str(), bindings[j].serial.empty() ? "port" : "serial",
                  bindings[j].serial.empty() ? bindings[j].port_path.c_str() : bindings[j].serial.c_str());
    }
  if (auto ok = check_bindings(bindings, *devices); !ok) return args.bad(ok.error());
  return missing ? 3 : 0;
}

}  // namespace palvol::cli
