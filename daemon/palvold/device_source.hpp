// Real cameras (or a replayed recording) as the daemon's frame source (docs/hardware.md,
// docs/config.md [camera] backend = "devices" / "replay"). Every camera streams continuously into
// its ring on its own thread; a trigger takes, per camera, the frame nearest to the trigger time.
#pragma once

#include "calibration_watch.hpp"
#include "config.hpp"
#include "cycle.hpp"

#include "palvol/hal/capture.hpp"
#include "palvol/hal/depth_camera.hpp"
#include "palvol/hal/device_locator.hpp"
#include "palvol/hal/sync/camera_stream.hpp"
#include "palvol/hal/sync/capture_sync.hpp"

#include <memory>
#include <string>
#include <vector>

namespace palvol::replay {
class ReplayArch;
}

namespace palvol::daemon {

class DeviceFrameSource final : public FrameSource {
 public:
  // Builds every camera the configuration names (nothing is opened yet): the arch file's cameras
  // bound to their devices, or the recording's. Errors name the field and what was expected.
  [[nodiscard]] static Result<std::unique_ptr<DeviceFrameSource>> create(const DaemonConfig& config);
  ~DeviceFrameSource() override;

  // Opens the devices and starts streaming. A camera that is absent at start is an error here
  // (`palvol devices` shows what is attached); one that goes away later is a fault that clears
  // when it comes back.
  [[nodiscard]] Result<> start();
  void stop();

  // Cameras first (a camera without a frame for max(1 s, 3 frame periods) is missing), then the
  // calibration: a new or changed file is read and its poses applied (take_geometry()); one
  // that cannot be read is "calibration missing" until it can.
  FaultCode check() override;
  FaultCode capture(std::span<FrameView> frames, std::int64_t trigger_ns) override;
  // The geometry of a calibration check() has just applied; the daemon hands it to the
  // pipeline before the next measurement. True once per change.
  [[nodiscard]] bool take_geometry(ArchGeometry& out);
  std::uint32_t calibration_id() const override { return calibration_.id(); }

  [[nodiscard]] const ArchGeometry& geometry() const { return geometry_; }
  [[nodiscard]] const Box3& working_volume() const { return working_volume_; }
  [[nodiscard]] int camera_count() const { return geometry_.camera_count; }
  [[nodiscard]] const CameraStream& stream(int i) const { return *streams_[static_cast<std::size_t>(i)]; }
  // Of the last capture: what the cameras' frames were chosen against, and who was missing.
  [[nodiscard]] const SyncResult& last_sync() const { return last_sync_; }
  [[nodiscard]] const char* last_missing() const { return missing_; }
  // The last frame set as a capture (evidence pictures; allocates, after publishing only).
  [[nodiscard]] Capture last_capture() const;
  // Bytes the rings hold (all cameras).
  [[nodiscard]] std::size_t ring_bytes() const;

 private:
  DeviceFrameSource() = default;

  CaptureSettings capture_;
  bool calibration_json_ = false;  // a palvol-calibration file (else the arch file is its own)
  ArchGeometry base_geometry_;     // the arch's (or recording's), before any calibration
  bool geometry_pending_ = false;
  std::vector<std::int64_t> stale_ns_;  // per camera: no frame for this long = missing
  CalibrationWatch calibration_{""};
  ArchGeometry geometry_;
  Box3 working_volume_;
  std::unique_ptr<replay::ReplayArch> replay_;
  std::vector<std::unique_ptr<DeviceLocator>> locators_;
  std::vector<std::unique_ptr<DepthCamera>> cameras_;
  std::vector<std::unique_ptr<CameraStream>> streams_;
  std::vector<CameraStream*> stream_ptrs_;
  std::unique_ptr<CaptureSync> sync_;
  std::vector<FrameBuffer> frames_;  // the chosen frame set, sized at create()
  SyncResult last_sync_;
  char missing_[128]{};
  bool started_ = false;
};

}  // namespace palvol::daemon
