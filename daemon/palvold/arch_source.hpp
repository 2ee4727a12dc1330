// The daemon's frame source over an arch's cameras, whichever backend they come from (real
// cameras, a recording, the simulated arch): every camera streams continuously into its ring on
// its own thread; a trigger takes, per camera, the frame nearest to the trigger time; the
// calibration file is watched and applied between pallets (docs/hardware.md, docs/config.md).
#pragma once

#include "calibration_watch.hpp"
#include "config.hpp"
#include "cycle.hpp"

#include "palvol/hal/capture.hpp"
#include "palvol/hal/depth_camera.hpp"
#include "palvol/hal/sync/camera_stream.hpp"
#include "palvol/hal/sync/capture_sync.hpp"

#include <memory>
#include <vector>

namespace palvol::daemon {

// What the calibration file is to this arch.
enum class CalibrationUse : std::uint8_t {
  Poses,     // a palvol-calibration file (JSON): its poses and floor are applied over the arch's
  Identity,  // the arch file itself, or a recording's own poses: only its identity is recorded
};

struct SourceCamera {
  std::unique_ptr<DepthCamera> camera;
  double fps = 30.0;  // what it delivers: a camera silent for 3 of its periods (at least 1 s) is missing
};

class ArchFrameSource final : public FrameSource {
 public:
  // Streams, rings and the frame set, sized now for `cameras` (nothing is opened yet).
  // `geometry` is the arch's (or the recording's) before any calibration; a calibration file
  // that exists is read and validated now (a corrupt one stops the start with its reason).
  [[nodiscard]] static Result<std::unique_ptr<ArchFrameSource>> create(std::vector<SourceCamera> cameras,
                                                                       const ArchGeometry& geometry,
                                                                       const CaptureSettings& capture,
                                                                       const CalibrationSettings& calibration,
                                                                       CalibrationUse use);
  ~ArchFrameSource() override;

  // Starts every camera and its stream. A camera that is absent at start is an error here
  // (`palvol devices` shows what is attached); one that goes away later is a fault that clears
  // when it comes back.
  [[nodiscard]] Result<> start();
  void stop();

  // Cameras first (a camera without a frame for its stale limit is missing), then the
  // calibration: a new or changed file is read and its poses applied (take_geometry()); one
  // that cannot be read is "calibration missing" until it can.
  FaultCode check() override;
  FaultCode capture(std::span<FrameView> frames, std::int64_t trigger_ns) override;
  // The geometry of a calibration check() has just applied; the daemon hands it to the
  // pipeline before the next measurement. True once per change.
  [[nodiscard]] bool take_geometry(ArchGeometry& out);
  std::uint32_t calibration_id() const override { return calibration_.id(); }

  [[nodiscard]] const ArchGeometry& geometry() const { return geometry_; }
  [[nodiscard]] int camera_count() const { return geometry_.camera_count; }
  [[nodiscard]] const CameraStream& stream(int i) const { return *streams_[static_cast<std::size_t>(i)]; }
  // Of the last capture: what the cameras' frames were chosen against, and who was missing.
  [[nodiscard]] const SyncResult& last_sync() const { return last_sync_; }
  [[nodiscard]] const char* last_missing() const { return missing_; }
  // What stood under the arch at the last capture, where the cameras know it (the simulator).
  [[nodiscard]] bool last_truth(GroundTruth& out) const;
  // The last frame set as a capture, with its truth where known (evidence; allocates, after
  // publishing only).
  [[nodiscard]] Capture last_capture() const;
  // Bytes the rings hold (all cameras).
  [[nodiscard]] std::size_t ring_bytes() const;

 private:
  ArchFrameSource() = default;

  CaptureSettings capture_;
  CalibrationUse use_ = CalibrationUse::Identity;
  ArchGeometry base_geometry_;  // the arch's (or recording's), before any calibration
  bool geometry_pending_ = false;
  std::vector<std::int64_t> stale_ns_;  // per camera: no frame for this long = missing
  CalibrationWatch calibration_{""};
  ArchGeometry geometry_;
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
