// The paper's structured-light cameras (Asus Xtion Pro, Xtion Pro Live) through OpenNI2, Debian's
// libopenni2 (docs/hardware.md "OpenNI2 (Asus Xtion)"). Depth in 1 mm units at the model's size;
// on a model with colour (the Pro Live) the colour stream too, registered to depth by the device.
// Device timestamps (µs since the device started) are mapped onto the monotonic clock.
#pragma once

#include "palvol/base/result.hpp"
#include "palvol/hal/depth_camera.hpp"
#include "palvol/hal/sync/clock_mapper.hpp"

#include <atomic>
#include <memory>
#include <string>
#include <vector>

namespace palvol::openni2 {

struct OpenNi2Settings {
  // Name, intrinsics (width × height selects the video mode, e.g. 640 × 480), pose; has_color
  // asks for the colour stream (Xtion Pro Live). has_intensity is not supported.
  CameraModel model;
  std::string uri;     // an OpenNI device URI ("1d27/0601@2/5"); empty: by serial, or any device
  std::string serial;  // the device's serial number; empty: any (only with a single device)
  int fps = 30;
  ClockMapperSettings clock{DeviceClock::Device, 1'000'000'000, 32, true, 0};
};

struct OpenNi2DeviceInfo {
  std::string uri, name, vendor, serial;
  int usb_vendor_id = 0, usb_product_id = 0;
};

// The attached OpenNI devices (start-up and `palvol devices`: opens each to read its serial).
// Empty when none is attached; an error only when OpenNI itself cannot initialise.
[[nodiscard]] Result<std::vector<OpenNi2DeviceInfo>> list_devices();

class OpenNi2Camera final : public DepthCamera {
 public:
  explicit OpenNi2Camera(OpenNi2Settings settings);
  ~OpenNi2Camera() override;
  [[nodiscard]] const CameraModel& model() const override { return s_.model; }
  // Initialises OpenNI, opens the device (uri, serial or any), creates and starts the streams at
  // the model's size. The error names the camera, the step and OpenNI's extended error text.
  [[nodiscard]] Result<> start() override;
  void stop() override;
  // Waits (OpenNI::waitForAnyStream, at most `timeout`) for a depth frame and, with colour, a
  // colour frame; copies them and maps the device timestamp onto the monotonic clock.
  [[nodiscard]] CameraStatus grab(FrameBuffer& out, std::chrono::milliseconds timeout) override;
  [[nodiscard]] CameraHealth health() const override;

 private:
  struct Impl;
  OpenNi2Settings s_;
  std::unique_ptr<Impl> impl_;
  std::atomic<std::uint32_t> frames_{0}, timeouts_{0}, errors_{0};
};

[[nodiscard]] std::unique_ptr<DepthCamera> make_openni2_camera(OpenNi2Settings settings);

}  // namespace palvol::openni2
