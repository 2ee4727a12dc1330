// USB identity of the arch's cameras: which physical camera is which role, found by USB serial
// number or by the port it is plugged into, never by /dev/videoN order (that changes on every boot
// and re-plug). Enumeration goes through libusb; the map from a USB device to its V4L2 nodes comes
// from sysfs. Everything here is start-up or reconnect code: it allocates and may take milliseconds.
// docs/hardware.md, "USB identity and hot-plug".
#pragma once

#include "palvol/base/result.hpp"
#include "palvol/hal/device_locator.hpp"

#include <chrono>
#include <cstdint>
#include <filesystem>
#include <memory>
#include <optional>
#include <string>
#include <vector>

struct libusb_context;

namespace palvol {

// Where sysfs and the device nodes are; tests point these at a tree they build.
struct UsbEnvironment {
  std::filesystem::path sysfs_root = "/sys";
  std::filesystem::path dev_root = "/dev";
};

struct UsbDeviceInfo {
  std::uint16_t vendor_id = 0, product_id = 0;
  std::string manufacturer, product, serial;  // empty when the device has none
  std::string port_path;                      // sysfs name: "1-1.2" = bus 1, port 1, then port 2; "usb1" for a root hub
  std::uint8_t bus = 0, address = 0;
  // The device's V4L2 nodes ("/dev/video2", ...), in interface order, then node number: a UVC camera
  // has one or more per streaming interface (RealSense: depth, infrared, colour, each with metadata).
  std::vector<std::string> video_nodes;
  bool strings_from_sysfs = false;  // libusb could not open the device (permissions): strings read from sysfs
};

// Every USB device on the bus.
[[nodiscard]] Result<std::vector<UsbDeviceInfo>> list_usb_devices(const UsbEnvironment& env = {});
// Those that are cameras: a V4L2 node, or a depth-camera vendor (Intel RealSense 8086, Asus/PrimeSense
// 1d27, Orbbec 2bc5, MESA Imaging 1ad2) whose camera is driven by libusb rather than V4L2.
[[nodiscard]] Result<std::vector<UsbDeviceInfo>> list_usb_cameras(const UsbEnvironment& env = {});
[[nodiscard]] bool is_depth_camera_vendor(std::uint16_t vendor_id);

// One role bound to one camera: by serial number (the camera may move between ports) or by port
// path (for cameras without a unique serial; then the cable must stay in its port). Exactly one.
struct UsbBinding {
  std::string role;  // "left", "right", "top"
  std::string serial;
  std::string port_path;  // "1-1.2"
  int node_index = 0;     // which of the device's video nodes the backend opens
};

// Role named, exactly one of serial / port path, a port path shaped like "1-1.2", node_index in [0, 63].
[[nodiscard]] Result<> validate(const UsbBinding& b);
[[nodiscard]] bool matches(const UsbBinding& b, const UsbDeviceInfo& d);

// For each binding, the index in `devices` of its camera; nullopt when absent (or, bound by serial,
// when two devices share that serial: check_bindings() refuses that).
[[nodiscard]] std::vector<std::optional<std::size_t>> match_bindings(const std::vector<UsbBinding>& bindings,
                                                                     const std::vector<UsbDeviceInfo>& devices);

// Refuses invalid bindings, a role bound twice, two roles on one serial, port or attached device,
// and a serial carried by two attached devices. A camera that is absent is not an error: it is
// logged (the daemon starts, reports the camera missing, and binds it when it comes).
[[nodiscard]] Result<> check_bindings(const std::vector<UsbBinding>& bindings, const std::vector<UsbDeviceInfo>& devices);

// The locator of a camera bound by USB identity: each find() enumerates the bus again.
// Not thread-safe: find(), reset() and describe() are called by the camera backend's thread.
class UsbLocator final : public DeviceLocator {
 public:
  // Validates the binding and opens a libusb context; the error names the role and the problem.
  [[nodiscard]] static Result<std::unique_ptr<UsbLocator>> create(UsbBinding binding, UsbEnvironment env = {});
  ~UsbLocator() override;
  UsbLocator(const UsbLocator&) = delete;
  UsbLocator& operator=(const UsbLocator&) = delete;

  bool find(std::span<char> node) override;
  // libusb_reset_device on the bound camera: false when absent or the reset failed.
  bool reset() override;
  // "left: serial 8271030 (port 1-1.2)", "left: serial 8271030 (absent)", "top: port 1-1.3 (8271044)".
  const char* describe() const override { return description_; }

  [[nodiscard]] const UsbBinding& binding() const { return binding_; }

 private:
  UsbLocator(UsbBinding binding, UsbEnvironment env, libusb_context* ctx);
  void describe_as(const UsbDeviceInfo* found);

  UsbBinding binding_;
  UsbEnvironment env_;
  libusb_context* ctx_ = nullptr;
  char description_[160]{};
  char last_node_[128]{};  // the node last found, to log a change once
  bool reported_absent_ = false;
};

// Arrivals and departures of the bound cameras, for the log and the counters (the camera backends
// reopen through their locators on their own). Uses libusb's hot-plug events where the platform has
// them, else re-enumerates every `period`. Runs on the caller's thread: poll() returns within its timeout.
class HotplugMonitor {
 public:
  struct RoleState {
    std::string role;
    bool present = false;
    std::uint32_t arrivals = 0, departures = 0;
  };

  [[nodiscard]] static Result<std::unique_ptr<HotplugMonitor>> create(std::vector<UsbBinding> bindings, UsbEnvironment env = {},
                                                                      std::chrono::milliseconds period = std::chrono::seconds(2));
  ~HotplugMonitor();
  HotplugMonitor(const HotplugMonitor&) = delete;
  HotplugMonitor& operator=(const HotplugMonitor&) = delete;

  // Waits at most `timeout` for a USB event (or until the re-enumeration period is due), then
  // compares the bound roles with what is attached. Returns how many roles changed state.
  int poll(std::chrono::milliseconds timeout);
  [[nodiscard]] const std::vector<RoleState>& roles() const { return roles_; }
  [[nodiscard]] bool uses_hotplug_events() const { return hotplug_registered_; }

 private:
  HotplugMonitor(std::vector<UsbBinding> bindings, UsbEnvironment env, std::chrono::milliseconds period, libusb_context* ctx);
  int rescan();
  friend struct HotplugAccess;

  std::vector<UsbBinding> bindings_;
  UsbEnvironment env_;
  std::chrono::milliseconds period_;
  libusb_context* ctx_ = nullptr;
  int hotplug_handle_ = 0;
  bool hotplug_registered_ = false;
  bool event_pending_ = true;  // first poll() takes the initial state
  std::int64_t next_scan_ns_ = 0;
  std::vector<RoleState> roles_;
};

}  // namespace palvol
