// Where a camera's device node is *now*. Cameras are bound to their role by USB serial number or
// port path (hal/usb), never by /dev/videoN order, which changes on every boot and every re-plug;
// a backend asks its locator for the node each time it (re)opens the device.
#pragma once

#include <cstddef>
#include <cstdint>
#include <span>

namespace palvol {

class DeviceLocator {
 public:
  virtual ~DeviceLocator() = default;
  // Writes the node (e.g. "/dev/video3", NUL-terminated) into `node`; false when the camera is not
  // attached now. Called at start and when a backend reopens after a disconnect (rate-limited by
  // the backend), not per frame: it may enumerate the bus.
  [[nodiscard]] virtual bool find(std::span<char> node) = 0;
  // Resets the device (USB port reset) after repeated stalls; false when that is not possible.
  virtual bool reset() = 0;
  // For logs and `palvol devices`: "serial 0123 / port 1-1.2", or the fixed node.
  [[nodiscard]] virtual const char* describe() const = 0;
};

// A fixed node (bench set-ups and tests; a real arch binds by serial or port).
class FixedNodeLocator final : public DeviceLocator {
 public:
  explicit FixedNodeLocator(const char* node);
  bool find(std::span<char> node) override;
  bool reset() override { return false; }
  const char* describe() const override { return node_; }

 private:
  char node_[128]{};
};

// What DepthCamera::health() reports. A disconnect is a status from grab(), one log line and a
// count here; the simulated camera keeps none (all zero).
struct CameraHealth {
  std::uint32_t frames = 0;
  std::uint32_t timeouts = 0;     // grab() found no frame within its timeout
  std::uint32_t disconnects = 0;  // the device went away (ENODEV, unplugged)
  std::uint32_t reconnects = 0;   // ... and was opened again
  std::uint32_t resets = 0;       // USB resets after repeated stalls
  std::uint32_t errors = 0;
};

}  // namespace palvol
