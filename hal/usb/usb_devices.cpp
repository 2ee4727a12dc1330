// USB identity of the cameras: libusb for the device list, descriptors and resets; sysfs for the
// map from a USB device to its V4L2 nodes and for the strings libusb cannot read without access.
#include "palvol/hal/usb_devices.hpp"

#include "palvol/platform/clock.hpp"
#include "palvol/platform/log.hpp"

#include <libusb.h>

#include <algorithm>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <functional>
#include <system_error>
#include <thread>
#include <tuple>

namespace palvol {

namespace fs = std::filesystem;

namespace {

std::string usb_error(const char* what, int code) { return std::string(what) + " failed: " + libusb_error_name(code); }

// Owns a libusb context for one listing.
struct ContextGuard {
  libusb_context* ctx = nullptr;
  ~ContextGuard() {
    if (ctx) libusb_exit(ctx);
  }
};

Result<libusb_context*> open_context() {
  libusb_context* ctx = nullptr;
  if (const int rc = libusb_init(&ctx); rc != 0) return fail(usb_error("libusb_init", rc) + " (is usbfs available?)");
  return ctx;
}

// A sysfs attribute without its trailing newline; empty when missing or unreadable.
std::string read_attribute(const fs::path& p) {
  std::ifstream in(p);
  std::string s;
  if (!in || !std::getline(in, s)) return {};
  while (!s.empty() && (s.back() == '\n' || s.back() == '\r' || s.back() == ' ')) s.pop_back();
  return s;
}

// "video12" -> 12; -1 for anything else.
int video_number(const std::string& name) {
  if (name.rfind("video", 0) != 0 || name.size() == 5) return -1;
  int n = 0;
  for (std::size_t i = 5; i < name.size(); ++i) {
    if (name[i] < '0' || name[i] > '9') return -1;
    n = n * 10 + (name[i] - '0');
  }
  return n;
}

// "1-1.2:1.3" -> (1, 3): configuration and interface number, the order the kernel probes them in.
std::pair<int, int> interface_key(const std::string& interface_dir) {
  int config = 0, number = 0;
  const auto colon = interface_dir.rfind(':');
  if (colon != std::string::npos) std::sscanf(interface_dir.c_str() + colon + 1, "%d.%d", &config, &number);
  return {config, number};
}

// A real kernel has /sys/bus/usb/devices/1-1.2 -> ../../../devices/.../1-1.2, whose interface
// directories 1-1.2:1.0, 1-1.2:1.1 ... hold video4linux/videoN for each V4L2 node the driver made.
std::vector<std::string> video_nodes_of(const UsbEnvironment& env, const std::string& port_path) {
  using Entry = std::tuple<int, int, int>;  // configuration, interface, node number
  std::vector<Entry> found;
  std::error_code ec;
  const fs::path device_dir = env.sysfs_root / "bus/usb/devices" / port_path;
  const std::string interface_prefix = port_path + ":";
  for (const auto& itf : fs::directory_iterator(device_dir, ec)) {
    const std::string name = itf.path().filename().string();
    if (name.rfind(interface_prefix, 0) != 0) continue;
    std::error_code ec2;
    for (const auto& v : fs::directory_iterator(itf.path() / "video4linux", ec2)) {
      const int n = video_number(v.path().filename().string());
      if (n >= 0) found.emplace_back(interface_key(name).first, interface_key(name).second, n);
    }
  }
  // Fallback: /sys/class/video4linux/videoN/device links to the interface directory.
  if (found.empty()) {
    for (const auto& v : fs::directory_iterator(env.sysfs_root / "class/video4linux", ec)) {
      const int n = video_number(v.path().filename().string());
      if (n < 0) continue;
      std::error_code ec2;
      const fs::path itf = fs::canonical(v.path() / "device", ec2);
      if (ec2) continue;
      const std::string name = itf.filename().string();
      if (name.rfind(interface_prefix, 0) == 0) found.emplace_back(interface_key(name).first, interface_key(name).second, n);
    }
  }
  std::sort(found.begin(), found.end());
  found.erase(std::unique(found.begin(), found.end()), found.end());
  std::vector<std::string> nodes;
  for (const auto& [c, i, n] : found) nodes.push_back((env.dev_root / ("video" + std::to_string(n))).string());
  return nodes;
}

std::string port_path_of(libusb_device* dev, std::uint8_t bus) {
  std::uint8_t ports[8];
  const int n = libusb_get_port_numbers(dev, ports, static_cast<int>(sizeof ports));
  if (n <= 0) return "usb" + std::to_string(bus);  // a root hub, as sysfs names it
  std::string s = std::to_string(bus) + "-";
  for (int i = 0; i < n; ++i) {
    if (i) s += '.';
    s += std::to_string(ports[i]);
  }
  return s;
}

std::string string_descriptor(libusb_device_handle* h, std::uint8_t index) {
  if (!h || index == 0) return {};
  unsigned char buf[256];
  const int n = libusb_get_string_descriptor_ascii(h, index, buf, static_cast<int>(sizeof buf));
  if (n <= 0) return {};
  return std::string(reinterpret_cast<const char*>(buf), static_cast<std::size_t>(n));
}

// Visits every device with its identity; the visitor may use the libusb_device until it returns
// true (stop) or the walk ends.
using Visitor = std::function<bool(libusb_device*, const UsbDeviceInfo&)>;

Result<std::vector<UsbDeviceInfo>> enumerate(libusb_context* ctx, const UsbEnvironment& env, const Visitor& visit = {}) {
  libusb_device** list = nullptr;
  const ssize_t count = libusb_get_device_list(ctx, &list);
  if (count < 0) return fail(usb_error("libusb_get_device_list", static_cast<int>(count)));
  std::vector<UsbDeviceInfo> out;
  for (ssize_t i = 0; i < count; ++i) {
    libusb_device* dev = list[i];
    libusb_device_descriptor desc{};
    if (libusb_get_device_descriptor(dev, &desc) != 0) continue;
    UsbDeviceInfo d;
    d.vendor_id = desc.idVendor;
    d.product_id = desc.idProduct;
    d.bus = libusb_get_bus_number(dev);
    d.address = libusb_get_device_address(dev);
    d.port_path = port_path_of(dev, d.bus);
    libusb_device_handle* h = nullptr;
    // Opening needs write access to /dev/bus/usb/BBB/DDD (the udev rule gives it to group palvol);
    // without it sysfs still has the strings, readable by anyone.
    if (libusb_open(dev, &h) != 0) h = nullptr;
    d.manufacturer = string_descriptor(h, desc.iManufacturer);
    d.product = string_descriptor(h, desc.iProduct);
    d.serial = string_descriptor(h, desc.iSerialNumber);
    if (h) libusb_close(h);
    const fs::path sys = env.sysfs_root / "bus/usb/devices" / d.port_path;
    if (d.manufacturer.empty() && desc.iManufacturer) d.manufacturer = read_attribute(sys / "manufacturer");
    if (d.product.empty() && desc.iProduct) d.product = read_attribute(sys / "product");
    if (d.serial.empty() && desc.iSerialNumber) d.serial = read_attribute(sys / "serial");
    d.strings_from_sysfs = h == nullptr;
    d.video_nodes = video_nodes_of(env, d.port_path);
    const bool stop = visit && visit(dev, d);
    out.push_back(std::move(d));
    if (stop) break;
  }
  libusb_free_device_list(list, 1);
  return out;
}

bool port_path_well_formed(const std::string& p) {
  // bus "-" port ("." port)*, all decimal: "1-1", "2-1.4.3".
  const auto dash = p.find('-');
  if (dash == 0 || dash == std::string::npos || dash + 1 == p.size()) return false;
  for (std::size_t i = 0; i < p.size(); ++i) {
    const char c = p[i];
    if (i == dash) continue;
    if (c == '.') {
      if (i < dash || p[i - 1] == '.' || p[i - 1] == '-' || i + 1 == p.size()) return false;
    } else if (c < '0' || c > '9') {
      return false;
    }
  }
  return true;
}

std::string identity(const UsbBinding& b) { return b.serial.empty() ? "port " + b.port_path : "serial " + b.serial; }

}  // namespace

bool is_depth_camera_vendor(std::uint16_t vendor_id) {
  switch (vendor_id) {
    case 0x8086:  // Intel RealSense
    case 0x1d27:  // ASUS / PrimeSense (Xtion)
    case 0x2bc5:  // Orbbec
    case 0x1ad2:  // MESA Imaging (SwissRanger, the paper's time-of-flight camera: libusb, no V4L2)
      return true;
    default: return false;
  }
}

Result<std::vector<UsbDeviceInfo>> list_usb_devices(const UsbEnvironment& env) {
  PALVOL_TRY(ctx, open_context());
  ContextGuard guard{ctx};
  return enumerate(ctx, env);
}

Result<std::vector<UsbDeviceInfo>> list_usb_cameras(const UsbEnvironment& env) {
  PALVOL_TRY(all, list_usb_devices(env));
  std::erase_if(all, [](const UsbDeviceInfo& d) { return d.video_nodes.empty() && !is_depth_camera_vendor(d.vendor_id); });
  return all;
}

Result<> validate(const UsbBinding& b) {
  const std::string who = "camera binding '" + b.role + "': ";
  if (b.role.empty()) return fail("camera binding without a role (expected role = \"left\", \"right\", \"top\" ...)");
  if (b.serial.empty() == b.port_path.empty())
    return fail(who + (b.serial.empty() ? "neither usb_serial nor usb_port given" : "both usb_serial and usb_port given") +
                " (expected exactly one)");
  if (!b.port_path.empty() && !port_path_well_formed(b.port_path))
    return fail(who + "usb_port \"" + b.port_path +
                "\" is not a port path like \"1-1.2\" (bus-port.port, as in /sys/bus/usb/devices)");
  if (b.node_index < 0 || b.node_index > 63)
    return fail(who + "usb_node " + std::to_string(b.node_index) + " is outside [0, 63]");
  return {};
}

bool matches(const UsbBinding& b, const UsbDeviceInfo& d) {
  if (!b.serial.empty()) return d.serial == b.serial;
  return !b.port_path.empty() && d.port_path == b.port_path;
}

std::vector<std::optional<std::size_t>> match_bindings(const std::vector<UsbBinding>& bindings,
                                                       const std::vector<UsbDeviceInfo>& devices) {
  std::vector<std::optional<std::size_t>> out;
  for (const auto& b : bindings) {
    std::optional<std::size_t> hit;
    int hits = 0;
    for (std::size_t i = 0; i < devices.size(); ++i)
      if (matches(b, devices[i])) {
        hit = i;
        ++hits;
      }
    out.push_back(hits == 1 ? hit : std::nullopt);
  }
  return out;
}

Result<> check_bindings(const std::vector<UsbBinding>& bindings, const std::vector<UsbDeviceInfo>& devices) {
  for (const auto& b : bindings) PALVOL_CHECK(validate(b));
  const auto where = match_bindings(bindings, devices);
  for (std::size_t i = 0; i < bindings.size(); ++i) {
    const UsbBinding& a = bindings[i];
    for (std::size_t j = i + 1; j < bindings.size(); ++j) {
      const UsbBinding& b = bindings[j];
      const std::string pair = "camera roles '" + a.role + "' and '" + b.role + "'";
      if (a.role == b.role) return fail("camera role '" + a.role + "' is bound twice (" + identity(a) + ", " + identity(b) + ")");
      if (!a.serial.empty() && a.serial == b.serial) return fail(pair + " are both bound to serial " + a.serial);
      if (!a.port_path.empty() && a.port_path == b.port_path) return fail(pair + " are both bound to port " + a.port_path);
      if (where[i] && where[i] == where[j])
        return fail(pair + " name the same camera (" + identity(a) + ", " + identity(b) + " is serial " +
                    devices[*where[i]].serial + " at port " + devices[*where[i]].port_path + ")");
    }
    if (!a.serial.empty()) {
      std::string ports;
      int n = 0;
      for (const auto& d : devices)
        if (d.serial == a.serial) ports += (n++ ? ", " : "") + d.port_path;
      if (n > 1)
        return fail("camera role '" + a.role + "': serial " + a.serial + " is carried by " + std::to_string(n) +
                    " attached devices (ports " + ports + "): bind it by usb_port instead");
    }
    if (!where[i])
      log(LogCategory::Usb, LogLevel::Warning, "camera '%s' (%s) is not attached; it is bound when it comes", a.role.c_str(),
          identity(a).c_str());
    else if (static_cast<std::size_t>(a.node_index) >= devices[*where[i]].video_nodes.size() &&
             !devices[*where[i]].video_nodes.empty())
      return fail("camera role '" + a.role + "': usb_node " + std::to_string(a.node_index) + " but the camera at port " +
                  devices[*where[i]].port_path + " has " + std::to_string(devices[*where[i]].video_nodes.size()) +
                  " video nodes");
  }
  return {};
}

// --- UsbLocator ---------------------------------------------------------------------------------

Result<std::unique_ptr<UsbLocator>> UsbLocator::create(UsbBinding binding, UsbEnvironment env) {
  PALVOL_CHECK(validate(binding));
  auto ctx = open_context();
  if (!ctx) return fail("camera '" + binding.role + "': " + ctx.error().message);
  return std::unique_ptr<UsbLocator>(new UsbLocator(std::move(binding), std::move(env), *ctx));
}

UsbLocator::UsbLocator(UsbBinding binding, UsbEnvironment env, libusb_context* ctx)
    : binding_(std::move(binding)), env_(std::move(env)), ctx_(ctx) {
  describe_as(nullptr);
}

UsbLocator::~UsbLocator() {
  if (ctx_) libusb_exit(ctx_);
}

void UsbLocator::describe_as(const UsbDeviceInfo* found) {
  const char* role = binding_.role.c_str();
  if (!binding_.serial.empty())
    std::snprintf(description_, sizeof description_, "%s: serial %s (%s%s)", role, binding_.serial.c_str(),
                  found ? "port " : "absent", found ? found->port_path.c_str() : "");
  else
    std::snprintf(description_, sizeof description_, "%s: port %s (%s)", role, binding_.port_path.c_str(),
                  found ? (found->serial.empty() ? "no serial" : found->serial.c_str()) : "absent");
}

bool UsbLocator::find(std::span<char> node) {
  auto devices = enumerate(ctx_, env_);
  if (!devices) {
    log(LogCategory::Usb, LogLevel::Error, "%s: %s", binding_.role.c_str(), devices.error().message.c_str());
    return false;
  }
  int hits = 0;
  const UsbDeviceInfo* found = nullptr;
  for (const auto& d : *devices)
    if (matches(binding_, d)) {
      found = &d;
      ++hits;
    }
  if (hits > 1) {
    log(LogCategory::Usb, LogLevel::Error, "%s: %d attached devices carry serial %s; bind this camera by port",
        binding_.role.c_str(), hits, binding_.serial.c_str());
    found = nullptr;
  }
  describe_as(found);
  const bool has_node = found && static_cast<std::size_t>(binding_.node_index) < found->video_nodes.size();
  if (!has_node) {
    if (!reported_absent_) {  // once per departure, not on every reopen attempt
      if (found)
        log(LogCategory::Usb, LogLevel::Warning, "%s: attached, but without video node %d (it has %zu)", description_,
            binding_.node_index, found->video_nodes.size());
      else
        log(LogCategory::Usb, LogLevel::Warning, "%s: not attached", description_);
      reported_absent_ = true;
    }
    last_node_[0] = '\0';
    return false;
  }
  reported_absent_ = false;
  const std::string& path = found->video_nodes[static_cast<std::size_t>(binding_.node_index)];
  if (path != last_node_) {
    log(LogCategory::Usb, LogLevel::Info, "%s: %s", description_, path.c_str());
    std::snprintf(last_node_, sizeof last_node_, "%s", path.c_str());
  }
  if (node.empty() || path.size() >= node.size()) return false;
  std::memcpy(node.data(), path.c_str(), path.size() + 1);
  return true;
}

bool UsbLocator::reset() {
  int rc = LIBUSB_ERROR_NOT_FOUND;
  bool attached = false;
  auto walked = enumerate(ctx_, env_, [&](libusb_device* dev, const UsbDeviceInfo& d) {
    if (!matches(binding_, d)) return false;
    attached = true;
    libusb_device_handle* h = nullptr;
    rc = libusb_open(dev, &h);
    if (rc != 0) return true;
    rc = libusb_reset_device(h);
    libusb_close(h);
    return true;
  });
  if (!walked || !attached) {
    log(LogCategory::Usb, LogLevel::Warning, "%s: reset: not attached", description_);
    return false;
  }
  // NOT_FOUND after a reset means the device re-enumerated: the reset happened, the handle is gone.
  if (rc != 0 && rc != LIBUSB_ERROR_NOT_FOUND) {
    log(LogCategory::Usb, LogLevel::Error, "%s: reset failed: %s", description_, libusb_error_name(rc));
    return false;
  }
  log(LogCategory::Usb, LogLevel::Warning, "%s: USB reset", description_);
  return true;
}

// --- HotplugMonitor -----------------------------------------------------------------------------

struct HotplugAccess {
  static int LIBUSB_CALL on_event(libusb_context*, libusb_device*, libusb_hotplug_event, void* user) {
    static_cast<HotplugMonitor*>(user)->event_pending_ = true;
    return 0;  // stay registered
  }
};

Result<std::unique_ptr<HotplugMonitor>> HotplugMonitor::create(std::vector<UsbBinding> bindings, UsbEnvironment env,
                                                               std::chrono::milliseconds period) {
  // Duplicates are check_bindings()' job, at start-up, with the devices in hand.
  for (const auto& b : bindings) PALVOL_CHECK(validate(b));
  PALVOL_TRY(ctx, open_context());
  std::unique_ptr<HotplugMonitor> m(new HotplugMonitor(std::move(bindings), std::move(env), period, ctx));
  if (libusb_has_capability(LIBUSB_CAP_HAS_HOTPLUG)) {
    const int rc =
        libusb_hotplug_register_callback(ctx, LIBUSB_HOTPLUG_EVENT_DEVICE_ARRIVED | LIBUSB_HOTPLUG_EVENT_DEVICE_LEFT,
                                         LIBUSB_HOTPLUG_NO_FLAGS, LIBUSB_HOTPLUG_MATCH_ANY, LIBUSB_HOTPLUG_MATCH_ANY,
                                         LIBUSB_HOTPLUG_MATCH_ANY, &HotplugAccess::on_event, m.get(), &m->hotplug_handle_);
    if (rc == 0)
      m->hotplug_registered_ = true;
    else
      log(LogCategory::Usb, LogLevel::Warning, "hot-plug events unavailable (%s): re-enumerating every %lld ms",
          libusb_error_name(rc), static_cast<long long>(period.count()));
  }
  // The initial state is not an arrival: count only changes from here on.
  auto devices = enumerate(ctx, m->env_);
  if (!devices) return std::unexpected(devices.error());
  const auto where = match_bindings(m->bindings_, *devices);
  for (std::size_t i = 0; i < m->roles_.size(); ++i) {
    m->roles_[i].present = where[i].has_value();
    log(LogCategory::Usb, m->roles_[i].present ? LogLevel::Info : LogLevel::Warning, "camera '%s' (%s) %s",
        m->roles_[i].role.c_str(), identity(m->bindings_[i]).c_str(),
        m->roles_[i].present ? ("attached at port " + (*devices)[*where[i]].port_path).c_str() : "not attached");
  }
  m->event_pending_ = false;
  m->next_scan_ns_ = monotonic_ns() + std::chrono::nanoseconds(period).count();
  return m;
}

HotplugMonitor::HotplugMonitor(std::vector<UsbBinding> bindings, UsbEnvironment env, std::chrono::milliseconds period,
                               libusb_context* ctx)
    : bindings_(std::move(bindings)), env_(std::move(env)), period_(period), ctx_(ctx) {
  for (const auto& b : bindings_) roles_.push_back({b.role, false, 0, 0});
}

HotplugMonitor::~HotplugMonitor() {
  if (hotplug_registered_) libusb_hotplug_deregister_callback(ctx_, hotplug_handle_);
  if (ctx_) libusb_exit(ctx_);
}

int HotplugMonitor::poll(std::chrono::milliseconds timeout) {
  const std::int64_t now = monotonic_ns();
  const std::int64_t wait_ns = std::clamp<std::int64_t>(next_scan_ns_ - now, 0, std::chrono::nanoseconds(timeout).count());
  if (hotplug_registered_) {
    timeval tv{static_cast<time_t>(wait_ns / 1'000'000'000), static_cast<suseconds_t>((wait_ns % 1'000'000'000) / 1000)};
    const int rc = libusb_handle_events_timeout_completed(ctx_, &tv, nullptr);
    if (rc != 0 && rc != LIBUSB_ERROR_INTERRUPTED)
      log(LogCategory::Usb, LogLevel::Error, "hot-plug events: %s", libusb_error_name(rc));
  } else if (!event_pending_ && wait_ns > 0) {
    std::this_thread::sleep_for(std::chrono::nanoseconds(wait_ns));
  }
  // A scan also after an event: the kernel makes the video nodes after the USB arrival, and the
  // periodic scan catches a change an event missed.
  if (!event_pending_ && monotonic_ns() < next_scan_ns_) return 0;
  event_pending_ = false;
  next_scan_ns_ = monotonic_ns() + std::chrono::nanoseconds(period_).count();
  return rescan();
}

int HotplugMonitor::rescan() {
  auto devices = enumerate(ctx_, env_);
  if (!devices) {
    log(LogCategory::Usb, LogLevel::Error, "%s", devices.error().message.c_str());
    return 0;
  }
  const auto where = match_bindings(bindings_, *devices);
  int changed = 0;
  for (std::size_t i = 0; i < roles_.size(); ++i) {
    RoleState& r = roles_[i];
    const bool now_present = where[i].has_value();
    if (now_present == r.present) continue;
    ++changed;
    r.present = now_present;
    if (now_present) {
      ++r.arrivals;
      log(LogCategory::Usb, LogLevel::Info, "camera '%s' (%s) arrived at port %s (arrival %u)", r.role.c_str(),
          identity(bindings_[i]).c_str(), (*devices)[*where[i]].port_path.c_str(), r.arrivals);
    } else {
      ++r.departures;
      log(LogCategory::Usb, LogLevel::Warning, "camera '%s' (%s) went away (departure %u)", r.role.c_str(),
          identity(bindings_[i]).c_str(), r.departures);
    }
  }
  return changed;
}

}  // namespace palvol
