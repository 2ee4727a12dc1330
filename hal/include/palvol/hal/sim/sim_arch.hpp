// The simulated site behind the HAL, like a flight stack's software-in-the-loop: the arch's
// cameras (DepthCamera), the pallets that pass under it one after another, and the light barrier
// that reports each (Trigger). The daemon and the tools use it exactly as they use real cameras
// and a real barrier: the same streams, rings, frame choice and cycle (docs/simulator.md).
//
// A world thread keeps one pass rendered ahead: the next pallet is drawn while the current one
// stands under the arch, so it arrives the moment it is due (every pass_interval, or when the
// software trigger asks for one) and the barrier reports it `settle` later. Every camera streams
// the current pass at `fps`, each frame stamped with the monotonic clock when it is delivered.
#pragma once

#include "palvol/hal/arch.hpp"
#include "palvol/hal/depth_camera.hpp"
#include "palvol/hal/sim/renderer.hpp"
#include "palvol/hal/sim/scene.hpp"
#include "palvol/hal/trigger.hpp"

#include <array>
#include <atomic>
#include <chrono>
#include <condition_variable>
#include <cstdint>
#include <memory>
#include <mutex>
#include <string>
#include <thread>
#include <vector>

namespace palvol::sim {

struct SimSiteSettings {
  std::vector<Scene> scenes;             // the pallets that pass, in turn; at least one
  std::vector<std::string> scene_names;  // one per scene (its file), for the log and the truth
  std::uint64_t seed = 1;                // sensor noise of the first pass; +1 for each pass after it
  // A pallet arrives this long after the one before; 0: only when the software trigger asks.
  std::chrono::milliseconds pass_interval{0};
  // The barrier reports a pallet this long after it arrived (it has stopped under the arch).
  std::chrono::milliseconds settle{100};
  double fps = 30.0;  // every camera's frame rate
};

class SimTrigger;

class SimArch {
 public:
  SimArch(Arch arch, SimSiteSettings settings);
  ~SimArch();
  SimArch(const SimArch&) = delete;
  SimArch& operator=(const SimArch&) = delete;

  [[nodiscard]] const Arch& arch() const { return renderer_.arch(); }
  // One DepthCamera per camera of the arch, in its order, and the barrier; they borrow this
  // SimArch. The world runs while any of them is started.
  [[nodiscard]] std::vector<std::unique_ptr<DepthCamera>> cameras();
  [[nodiscard]] std::unique_ptr<SimTrigger> trigger();

  // The pass a frame stamped `timestamp_ns` shows: its scene's truth and name. False before the
  // first pallet (the empty arch).
  [[nodiscard]] bool truth_at(std::int64_t timestamp_ns, GroundTruth& out) const;
  // Pallets that have arrived so far.
  [[nodiscard]] std::uint64_t passes() const;

 private:
  friend class SimDepthCamera;
  friend class SimTrigger;
  struct Pass {
    std::int64_t arrival_ns = 0;
    std::size_t scene = 0;
  };

  void user_started();
  void user_stopped();
  void request_pass();
  void run();
  void render_pass(std::uint64_t pass, Capture& out);
  [[nodiscard]] CameraStatus grab(int index, FrameBuffer& out, std::int64_t& next_ns, std::chrono::milliseconds timeout);

  ArchRenderer renderer_;
  SimSiteSettings s_;
  SimTrigger* trigger_ = nullptr;  // the barrier the world reports arrivals to (none: not made)

  mutable std::mutex mutex_;  // guards everything below
  std::condition_variable wake_;
  int users_ = 0;
  bool stop_ = false;
  bool requested_ = false;
  std::thread world_;
  Capture front_;                   // what the cameras see now
  std::uint64_t arrived_ = 0;       // pallets that have arrived (0: the empty arch)
  std::array<Pass, 16> history_{};  // the latest arrivals, by arrived_ % size
};

class SimDepthCamera final : public DepthCamera {
 public:
  SimDepthCamera(SimArch& arch, int index);
  ~SimDepthCamera() override { stop(); }
  [[nodiscard]] const CameraModel& model() const override;
  [[nodiscard]] Result<> start() override;
  void stop() override;
  // The current pass's frame, once per frame period: waits for the next period's start (at most
  // `timeout`, else Timeout).
  [[nodiscard]] CameraStatus grab(FrameBuffer& out, std::chrono::milliseconds timeout) override;
  [[nodiscard]] bool truth_at(std::int64_t timestamp_ns, GroundTruth& out) const override {
    return arch_.truth_at(timestamp_ns, out);
  }

 private:
  SimArch& arch_;
  int index_;
  bool started_ = false;
  std::int64_t next_ns_ = 0;  // when the next frame is due
};

// The simulated light barrier. Its events are the world's arrivals (PalletPresent, stamped when
// the pallet has settled). A software trigger (fire: the PLC's command, `palvol record`) brings
// the next pallet at once instead of reporting one that is not there: the simulated operator
// answers the PLC; the event follows when that pallet is in place.
class SimTrigger final : public SoftwareTrigger {
 public:
  explicit SimTrigger(SimArch& arch) : arch_(arch) {}
  ~SimTrigger() override;
  Result<> start() override;
  void stop() override;
  using SoftwareTrigger::fire;
  bool fire(TriggerEvent::Kind kind, std::int64_t timestamp_ns) override;

 private:
  friend class SimArch;
  void report(std::int64_t timestamp_ns) { (void)SoftwareTrigger::fire(TriggerEvent::Kind::PalletPresent, timestamp_ns); }
  SimArch& arch_;
  bool started_ = false;
};

}  // namespace palvol::sim
