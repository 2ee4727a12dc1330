#include "assembly.hpp"

#include "palvol/hal/arch.hpp"
#include "palvol/hal/gpiod_trigger.hpp"
#include "palvol/hal/replay/replay.hpp"
#include "palvol/hal/sim/sim_arch.hpp"
#include "palvol/hal/usb_devices.hpp"
#include "palvol/hal/v4l2_camera.hpp"
#if PALVOL_WITH_OPENNI2_BACKEND
#include "palvol/hal/openni2/openni2_camera.hpp"
#endif
#include "palvol/platform/log.hpp"

#include <algorithm>
#include <chrono>

namespace palvol::daemon {

Assembly::Assembly() = default;
Assembly::Assembly(Assembly&&) noexcept = default;
Assembly& Assembly::operator=(Assembly&&) noexcept = default;
Assembly::~Assembly() = default;  // members in reverse: the source first, the backends last

namespace {

struct Cameras {
  std::vector<SourceCamera> cameras;
  ArchGeometry geometry;
};

// The simulated arch: the arch file (or the paper's), the scenes that pass, its barrier.
Result<Cameras> simulated_arch(Assembly& a) {
  const CameraSettings& c = a.config.camera;
  Arch arch = paper_arch();
  if (!c.arch_file.empty()) {
    PALVOL_TRY(loaded, load_arch(c.arch_file));
    arch = std::move(loaded);
  }
  if (!c.sensor_effects) arch.effects = SensorEffects::none();
  std::vector<std::string> names = c.scenes;
  if (names.empty()) {
    std::error_code ec;
    for (const auto& e : std::filesystem::directory_iterator(c.scenes_dir, ec))
      if (e.path().extension() == ".json") names.push_back(e.path().filename().string());
    std::sort(names.begin(), names.end());
  }
  if (names.empty()) return fail(c.scenes_dir.string() + ": no scene files (*.json) to pass under the simulated arch");
  sim::SimSiteSettings site;
  for (const auto& n : names) {
    PALVOL_TRY(s, sim::load_scene(c.scenes_dir / n));
    site.scenes.push_back(std::move(s));
    site.scene_names.push_back((c.scenes_dir / n).string());
  }
  site.seed = c.seed;
  site.pass_interval = std::chrono::milliseconds(static_cast<std::int64_t>(c.pass_interval_s * 1000.0));
  PALVOL_TRY(geometry, arch.geometry());
  a.arch_name = arch.name;
  a.working_volume = arch.working_volume;
  a.sim = std::make_unique<sim::SimArch>(std::move(arch), std::move(site));
  a.software = a.sim->trigger();
  Cameras out{{}, geometry};
  for (auto& cam : a.sim->cameras()) out.cameras.push_back({std::move(cam), 30.0});
  return out;
}

// A recording played back: its own cameras and poses; the arch file (optional) says where the
// load may be.
Result<Cameras> recorded_arch(Assembly& a) {
  const CameraSettings& c = a.config.camera;
  replay::ReplaySettings rs;
  rs.path = c.replay_dir;
  rs.rate_fps = c.replay_fps;
  rs.loop = c.replay_loop;
  PALVOL_TRY(rec, replay::ReplayArch::open(rs));
  a.arch_name = c.replay_dir.string();
  a.working_volume = PipelineConfig{}.working_volume;
  if (!c.arch_file.empty()) {
    PALVOL_TRY(arch, load_arch(c.arch_file));
    a.working_volume = arch.working_volume;
  }
  Cameras out{{}, rec->geometry()};
  for (auto& cam : rec->cameras()) out.cameras.push_back({std::move(cam), c.replay_fps});
  a.replay = std::move(rec);
  return out;
}

// One V4L2 camera: found by its USB binding (or a fixed node), depth only.
Result<std::unique_ptr<DepthCamera>> v4l2_camera(Assembly& a, const DeviceSettings& d, CameraModel& model) {
  std::unique_ptr<DeviceLocator> locator;
  if (!d.node.empty()) {
    locator = std::make_unique<FixedNodeLocator>(d.node.c_str());
  } else {
    PALVOL_TRY(usb, UsbLocator::create(d.usb));
    locator = std::move(usb);
  }
  // The V4L2 backend delivers depth only: the pipeline must not wait for colour or amplitude it
  // will never get (an all-zero colour image would read as a black pallet).
  if (model.has_color || model.has_intensity)
    log(LogCategory::Camera, LogLevel::Info, "%s: V4L2 gives depth only; its colour/intensity filters are off",
        model.name.c_str());
  model.has_color = model.has_intensity = false;
  V4l2CameraSettings vs;
  vs.model = model;
  vs.formats = d.formats;
  vs.fps = d.fps;
  vs.buffers = d.buffers;
  vs.depth_units_mm = d.depth_units_mm;
  auto cam = make_v4l2_camera(vs, *locator);
  a.locators.push_back(std::move(locator));
  return cam;
}

// One Xtion through OpenNI2: depth and, on the Pro Live, colour.
Result<std::unique_ptr<DepthCamera>> openni2_camera(const std::string& where, const DeviceSettings& d, CameraModel& model) {
#if PALVOL_WITH_OPENNI2_BACKEND
  (void)where;
  model.has_intensity = false;
  openni2::OpenNi2Settings os;
  os.model = model;
  os.uri = d.openni_uri;
  os.serial = d.usb.serial;
  os.fps = d.fps;
  return openni2::make_openni2_camera(os);
#else
  (void)model;
  return fail(where + "role \"" + d.role +
              "\": driver \"openni2\" is not in this build (built without libopenni2; docs/hardware.md)");
#endif
}

// Real cameras: the arch file's cameras, each bound to its [[camera.device]].
Result<Cameras> device_arch(Assembly& a) {
  const CameraSettings& c = a.config.camera;
  PALVOL_TRY(arch, load_arch(c.arch_file));
  PALVOL_TRY(geometry, arch.geometry());
  a.arch_name = c.arch_file.string();
  a.working_volume = arch.working_volume;
  const std::string where = a.config.source.string() + ": camera.device: ";
  for (const DeviceSettings& d : c.devices)
    if (std::none_of(arch.cameras.begin(), arch.cameras.end(), [&](const auto& cam) { return cam.model.name == d.role; }))
      return fail(where + "role \"" + d.role + "\": expected a camera of " + c.arch_file.string());
  Cameras out{{}, geometry};
  for (std::size_t k = 0; k < arch.cameras.size(); ++k) {
    const std::string& role = arch.cameras[k].model.name;
    auto it = std::find_if(c.devices.begin(), c.devices.end(), [&](const DeviceSettings& d) { return d.role == role; });
    if (it == c.devices.end())
      return fail(where + "expected a [[camera.device]] with role = \"" + role + "\" (a camera of " + c.arch_file.string() + ")");
    CameraModel& model = out.geometry.cameras[k];
    Result<std::unique_ptr<DepthCamera>> cam = fail("");
    switch (it->driver) {
      case CameraDriver::V4l2: cam = v4l2_camera(a, *it, model); break;
      case CameraDriver::OpenNi2: cam = openni2_camera(where, *it, model); break;
    }
    if (!cam) return std::unexpected(cam.error());
    out.cameras.push_back({std::move(*cam), static_cast<double>(it->fps)});
  }
  return out;
}

// What the calibration file is to this arch: `palvol calibrate`'s JSON is applied; otherwise a
// real arch's must be its arch file (anything else would be stamped on every record without ever
// being applied), and a simulated or recorded arch's is only an identity.
Result<CalibrationUse> calibration_use(const DaemonConfig& c) {
  if (c.calibration.file.extension() == ".json") return CalibrationUse::Poses;
  std::error_code ec;
  if (c.camera.backend == CameraBackend::Devices && !std::filesystem::equivalent(c.calibration.file, c.camera.arch_file, ec))
    return fail(c.source.string() +
                ": calibration.file: expected the calibration `palvol calibrate` writes (.json) "
                "or the arch file itself, got \"" +
                c.calibration.file.string() + "\"");
  return CalibrationUse::Identity;
}

}  // namespace

Result<Assembly> assemble(DaemonConfig config) {
  Assembly a;
  a.config = std::move(config);
  Result<Cameras> cams = fail("");
  switch (a.config.camera.backend) {
    case CameraBackend::Sim: cams = simulated_arch(a); break;
    case CameraBackend::Replay: cams = recorded_arch(a); break;
    case CameraBackend::Devices: cams = device_arch(a); break;
  }
  if (!cams) return std::unexpected(cams.error());
  PALVOL_CHECK(check_legal_fits(a.config.legal, a.working_volume, a.config.source.string()));
  switch (a.config.trigger.backend) {
    case TriggerBackend::Gpiod: a.barrier = make_gpiod_trigger(a.config.trigger.gpiod); break;
    case TriggerBackend::Sim:  // the simulated arch made it: it is the software trigger as well
    case TriggerBackend::None: break;
  }
  if (!a.software) a.software = std::make_unique<SoftwareTrigger>();
  PALVOL_TRY(use, calibration_use(a.config));
  PALVOL_TRY(source,
             ArchFrameSource::create(std::move(cams->cameras), cams->geometry, a.config.capture, a.config.calibration, use));
  a.source = std::move(source);
  return a;
}

Result<Assembly> assemble(const std::filesystem::path& config_file) {
  PALVOL_TRY(config, load_config(config_file));
  return assemble(std::move(config));
}

PipelineConfig pipeline_config(const Assembly& a) {
  PipelineConfig p = a.config.pipeline;
  p.working_volume = a.working_volume;
  return p;
}

Result<Pipeline> make_pipeline(const Assembly& a) { return Pipeline::create(a.source->geometry(), pipeline_config(a)); }

}  // namespace palvol::daemon
