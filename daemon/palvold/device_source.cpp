#include "device_source.hpp"

#include "palvol/calibration/calibration.hpp"
#include "palvol/hal/replay/replay.hpp"
#include "palvol/hal/sim/arch.hpp"
#include "palvol/hal/usb_devices.hpp"
#include "palvol/hal/v4l2_camera.hpp"
#if PALVOL_WITH_OPENNI2_BACKEND
#include "palvol/hal/openni2/openni2_camera.hpp"
#endif
#include "palvol/platform/clock.hpp"
#include "palvol/platform/log.hpp"


#include <algorithm>

namespace palvol::daemon {

namespace {

// A calibration file written by `palvol calibrate` (JSON) overrides the poses and the floor.
Result<> apply_calibration(const calib::Calibration& cal, ArchGeometry& g) {
  return calib::apply(cal, std::span(g.cameras.data(), static_cast<std::size_t>(g.camera_count)), g.ground);
}

}  // namespace

DeviceFrameSource::~DeviceFrameSource() { stop(); }

Result<std::unique_ptr<DeviceFrameSource>> DeviceFrameSource::create(const DaemonConfig& config) {
  std::unique_ptr<DeviceFrameSource> s(new DeviceFrameSource());
  const CameraSettings& c = config.camera;
  s->capture_ = config.capture;
  s->calibration_ = CalibrationWatch(config.calibration.file);
  if (c.backend == "replay") {
    replay::ReplaySettings rs;
    rs.path = c.replay_dir;
    rs.rate_fps = c.replay_fps;
    rs.loop = c.replay_loop;
    PALVOL_TRY(arch, replay::ReplayArch::open(rs));
    s->geometry_ = arch->geometry();
    s->cameras_ = arch->cameras();
    s->replay_ = std::move(arch);
    // The recording says where its cameras were; the arch file (optional here) where the load may be.
    s->working_volume_ = PipelineConfig{}.working_volume;
    if (!c.arch_file.empty()) {
      PALVOL_TRY(a, sim::load_arch(c.arch_file));
      s->working_volume_ = a.working_volume;
    }
  } else if (c.backend == "devices") {
    PALVOL_TRY(arch, sim::load_arch(c.arch_file));
    PALVOL_TRY(g, arch.geometry());
    s->geometry_ = g;
    s->working_volume_ = arch.working_volume;
    const std::string where = config.source.string() + ": camera.device: ";
    for (const DeviceSettings& d : c.devices)
      if (std::none_of(arch.cameras.begin(), arch.cameras.end(), [&](const auto& cam) { return cam.model.name == d.role; }))
        return fail(where + "role \"" + d.role + "\": expected a camera of " + c.arch_file.string());
    for (const auto& cam : arch.cameras) {
      auto it = std::find_if(c.devices.begin(), c.devices.end(), [&](const DeviceSettings& d) { return d.role == cam.model.name; });
      if (it == c.devices.end())
        return fail(where + "expected a [[camera.device]] with role = \"" + cam.model.name + "\" (a camera of " +
                    c.arch_file.string() + ")");
      if (it->driver == "v4l2") {
        std::unique_ptr<DeviceLocator> locator;
        if (!it->node.empty()) {
          locator = std::make_unique<FixedNodeLocator>(it->node.c_str());
        } else {
          PALVOL_TRY(usb, UsbLocator::create(it->usb));
          locator = std::move(usb);
        }
        V4l2CameraSettings vs;
        vs.model = cam.model;
        // The V4L2 backend delivers depth only: the pipeline must not wait for colour or
        // amplitude it will never get (an all-zero colour image would read as a black pallet).
        vs.model.has_color = vs.model.has_intensity = false;
        const auto k = static_cast<std::size_t>(&cam - arch.cameras.data());
        if (cam.model.has_color || cam.model.has_intensity)
          log(LogLevel::Info, "palvold: camera %s: V4L2 gives depth only; its colour/intensity filters are off",
              cam.model.name.c_str());
        s->geometry_.cameras[k].has_color = s->geometry_.cameras[k].has_intensity = false;
        vs.formats = it->formats;
        vs.fps = it->fps;
        vs.buffers = it->buffers;
        vs.depth_units_mm = it->depth_units_mm;
        s->cameras_.push_back(make_v4l2_camera(vs, *locator));
        s->locators_.push_back(std::move(locator));
      } else {
#if PALVOL_WITH_OPENNI2_BACKEND
        openni2::OpenNi2Settings os;
        os.model = cam.model;
        os.model.has_intensity = false;  // OpenNI2 gives depth and, on the Pro Live, colour
        s->geometry_.cameras[static_cast<std::size_t>(&cam - arch.cameras.data())].has_intensity = false;
        os.uri = it->openni_uri;
        os.serial = it->usb.serial;
        os.fps = it->fps;
        s->cameras_.push_back(openni2::make_openni2_camera(os));
#else
        return fail(where + "role \"" + it->role +
                    "\": driver \"openni2\" is not in this build (built without libopenni2; docs/hardware.md)");
#endif
      }
    }
  } else {
    return fail(config.source.string() + ": camera.backend: expected \"devices\" or \"replay\" for real frames, got \"" +
                c.backend + "\"");
  }
  // The calibration: the file `palvol calibrate` writes (JSON: poses and floor, applied on top of
  // the arch's), or the arch file itself (its poses are then the calibration). Anything else
  // would be stamped on every record without ever being applied: refused.
  s->calibration_json_ = s->calibration_.file().extension() == ".json";
  std::error_code ec;
  // (A replay's recording carries its own poses: there any file is only the identity.)
  if (c.backend == "devices" && !s->calibration_json_ && !std::filesystem::equivalent(s->calibration_.file(), c.arch_file, ec))
    return fail(config.source.string() + ": calibration.file: expected the calibration `palvol calibrate` writes (.json) "
                "or the arch file itself, got \"" + s->calibration_.file().string() + "\"");
  s->base_geometry_ = s->geometry_;
  if (s->calibration_json_ && std::filesystem::exists(s->calibration_.file(), ec)) {
    // Validated now (a corrupt file stops the start with its reason); applied by check(). A file
    // that is missing is fault 3 until it appears (docs/config.md).
    PALVOL_TRY(cal, calib::read_calibration(s->calibration_.file()));
    ArchGeometry g = s->geometry_;
    PALVOL_CHECK(apply_calibration(cal, g));
    s->geometry_ = g;
  }
  CameraStreamSettings ss;
  ss.ring_slots = static_cast<std::size_t>(config.capture.ring_frames);
  ss.sched_fifo_priority = config.capture.stream_priority;
  ss.cpu = config.capture.stream_cpu;
  // A camera is missing when it has sent nothing for three of its frame periods, and never sooner
  // than a second.
  for (std::size_t i = 0; i < s->cameras_.size(); ++i) {
    double fps = c.backend == "replay" ? c.replay_fps : 30.0;
    if (c.backend == "devices")
      for (const DeviceSettings& d : c.devices)
        if (d.role == s->cameras_[i]->model().name) fps = d.fps;
    s->stale_ns_.push_back(std::max<std::int64_t>(1'000'000'000, static_cast<std::int64_t>(3e9 / fps)));
  }
  for (auto& cam : s->cameras_) {
    s->streams_.push_back(std::make_unique<CameraStream>(*cam, ss));
    s->stream_ptrs_.push_back(s->streams_.back().get());
    s->frames_.push_back(make_frame_buffer(cam->model()));
  }
  CaptureSyncSettings sync;
  sync.max_wait = std::chrono::milliseconds(static_cast<std::int64_t>(config.capture.max_wait_ms));
  s->sync_ = std::make_unique<CaptureSync>(std::span<CameraStream* const>(s->stream_ptrs_), sync);
  return s;
}

Result<> DeviceFrameSource::start() {
  for (std::size_t i = 0; i < streams_.size(); ++i) {
    if (auto r = streams_[i]->start(); !r) {
      for (std::size_t k = 0; k < i; ++k) streams_[k]->stop();
      return fail("camera " + cameras_[i]->model().name + ": " + r.error().message);
    }
  }
  started_ = true;
  return {};
}

void DeviceFrameSource::stop() {
  if (!started_) return;
  for (auto& s : streams_) s->stop();
  started_ = false;
}

FaultCode DeviceFrameSource::check() {
  // A camera whose newest frame is too old is not streaming (unplugged, stalled).
  const std::int64_t now = monotonic_ns();
  for (std::size_t i = 0; i < streams_.size(); ++i) {
    const auto c = streams_[i]->counters();
    if (streams_[i]->status() == CameraStatus::Disconnected || c.frames == 0 || now - c.last_timestamp_ns > stale_ns_[i])
      return FaultCode::CameraMissing;
  }
  const CalibrationWatch::State state = calibration_.poll();
  if (state == CalibrationWatch::State::Missing) return FaultCode::CalibrationMissing;
  if (state == CalibrationWatch::State::Changed) {
    // A new or changed calibration file: its poses apply from the next measurement on, and its
    // identity goes into every record from then. Parsing allocates, but only on a change.
    if (calibration_json_) {
      auto cal = calib::parse_calibration(calibration_.text(), calibration_.file().string());
      ArchGeometry g = base_geometry_;
      if (!cal || !apply_calibration(*cal, g)) {
        log(LogLevel::Error, "palvold: %s: %s; measuring waits for a valid calibration", calibration_.file().c_str(),
            cal ? "does not fit the arch's cameras" : cal.error().message.c_str());
        return FaultCode::CalibrationMissing;
      }
      geometry_ = g;
      geometry_pending_ = true;
    }
    const std::uint32_t before = calibration_.id();
    const bool again = calibration_.accepted_before();
    calibration_.accept();
    if (again && calibration_.id() != before)
      log(LogLevel::Info, "palvold: %s changed: new poses and identity %08x from the next measurement", calibration_.file().c_str(),
          calibration_.id());
  }
  return FaultCode::None;
}

bool DeviceFrameSource::take_geometry(ArchGeometry& out) {
  if (!geometry_pending_) return false;
  geometry_pending_ = false;
  out = geometry_;
  return true;
}

FaultCode DeviceFrameSource::capture(std::span<FrameView> frames, std::int64_t trigger_ns) {
  if (frames.size() != frames_.size()) return FaultCode::CaptureIncomplete;
  // (A barrier before the arch: the daemon passes its edge time plus capture.trigger_delay_ms.)
  last_sync_ = sync_->select(trigger_ns, static_cast<std::int64_t>(capture_.window_ms * 1e6), frames_);
  if (!last_sync_.complete) {
    sync_->missing_names(last_sync_.missing_mask, missing_);
    return FaultCode::CaptureIncomplete;
  }
  missing_[0] = '\0';
  for (std::size_t i = 0; i < frames.size(); ++i) frames[i] = frames_[i].view();
  return FaultCode::None;
}

Capture DeviceFrameSource::last_capture() const {
  Capture c;
  c.timestamp_ns = last_sync_.chosen_ns[0];
  c.ground_plane = geometry_.ground;
  for (std::size_t i = 0; i < frames_.size(); ++i) {
    CameraCapture cc;
    cc.model = geometry_.cameras[i];
    cc.depth = frames_[i].depth;
    cc.color = frames_[i].color;
    cc.intensity = frames_[i].intensity;
    cc.timestamp_ns = frames_[i].timestamp_ns;
    c.cameras.push_back(std::move(cc));
  }
  return c;
}

std::size_t DeviceFrameSource::ring_bytes() const {
  std::size_t n = 0;
  for (const auto& s : streams_) n += s->ring().bytes();
  return n;
}

}  // namespace palvol::daemon
