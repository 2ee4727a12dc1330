// The one place a configuration becomes objects (docs/architecture.md), like a flight
// framework's topology: the arch from its file (or the recording's), each camera from its
// backend (V4L2, OpenNI2, a recording, the simulated arch), the barrier, the frame source over
// them, and the pipeline sized for them. palvold and the `palvol` tool (record) build through
// it; nothing is opened or started here, so --check-config stops after it.
#pragma once

#include "arch_source.hpp"
#include "config.hpp"

#include "palvol/hal/device_locator.hpp"
#include "palvol/hal/trigger.hpp"
#include "palvol/pipeline/pipeline.hpp"

#include <filesystem>
#include <memory>
#include <string>
#include <vector>

namespace palvol::sim {
class SimArch;
}
namespace palvol::replay {
class ReplayArch;
}

namespace palvol::daemon {

struct Assembly {
  Assembly();
  Assembly(Assembly&&) noexcept;
  Assembly& operator=(Assembly&&) noexcept;
  ~Assembly();

  DaemonConfig config;
  std::string arch_name;  // the arch file's name, or the recording's directory
  Box3 working_volume;    // where the load may be (the arch file's; a recording's default)
  // What the cameras and the barrier borrow: declared first, so they go last.
  std::unique_ptr<sim::SimArch> sim;
  std::unique_ptr<replay::ReplayArch> replay;
  std::vector<std::unique_ptr<DeviceLocator>> locators;
  // The PLC's trigger command (on the simulated arch: its barrier, which brings the next pallet).
  std::unique_ptr<SoftwareTrigger> software;
  std::unique_ptr<Trigger> barrier;  // a light barrier on GPIO, or none
  std::unique_ptr<ArchFrameSource> source;
};

// Builds everything `config` names. Errors name the file, the field and what was expected.
[[nodiscard]] Result<Assembly> assemble(DaemonConfig config);
[[nodiscard]] Result<Assembly> assemble(const std::filesystem::path& config_file);

// The pipeline for the assembled arch: [pipeline] plus the arch's working volume.
[[nodiscard]] PipelineConfig pipeline_config(const Assembly& a);
[[nodiscard]] Result<Pipeline> make_pipeline(const Assembly& a);

}  // namespace palvol::daemon
