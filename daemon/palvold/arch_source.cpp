#include "arch_source.hpp"

#include "palvol/hal/calibration_file.hpp"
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

ArchFrameSource::~ArchFrameSource() { stop(); }

Result<std::unique_ptr<ArchFrameSource>> ArchFrameSource::create(std::vector<SourceCamera> cameras, const ArchGeometry& geometry,
                                                                 const CaptureSettings& capture,
                                                                 const CalibrationSettings& calibration, CalibrationUse use) {
  std::unique_ptr<ArchFrameSource> s(new ArchFrameSource());
  s->capture_ = capture;
  s->use_ = use;
  s->calibration_ = CalibrationWatch(calibration.file);
  s->geometry_ = s->base_geometry_ = geometry;
  std::error_code ec;
  if (use == CalibrationUse::Poses && std::filesystem::exists(s->calibration_.file(), ec)) {
    // Validated now; applied by check(). A file that is missing is fault 3 until it appears.
    PALVOL_TRY(cal, calib::read_calibration(s->calibration_.file()));
    ArchGeometry g = s->geometry_;
    PALVOL_CHECK(apply_calibration(cal, g));
    s->geometry_ = g;
  }
  CameraStreamSettings ss;
  ss.ring_slots = static_cast<std::size_t>(capture.ring_frames);
  ss.sched_fifo_priority = capture.stream_priority;
  ss.cpu = capture.stream_cpu;
  for (SourceCamera& c : cameras) {
    s->stale_ns_.push_back(std::max<std::int64_t>(1'000'000'000, static_cast<std::int64_t>(3e9 / c.fps)));
    s->cameras_.push_back(std::move(c.camera));
    s->streams_.push_back(std::make_unique<CameraStream>(*s->cameras_.back(), ss));
    s->stream_ptrs_.push_back(s->streams_.back().get());
    s->frames_.push_back(make_frame_buffer(s->cameras_.back()->model()));
  }
  CaptureSyncSettings sync;
  sync.max_wait = std::chrono::milliseconds(static_cast<std::int64_t>(capture.max_wait_ms));
  s->sync_ = std::make_unique<CaptureSync>(std::span<CameraStream* const>(s->stream_ptrs_), sync);
  return s;
}

Result<> ArchFrameSource::start() {
  for (std::size_t i = 0; i < streams_.size(); ++i) {
    if (auto r = streams_[i]->start(); !r) {
      for (std::size_t k = 0; k < i; ++k) streams_[k]->stop();
      return fail("camera " + cameras_[i]->model().name + ": " + r.error().message);
    }
  }
  started_ = true;
  return {};
}

void ArchFrameSource::stop() {
  if (!started_) return;
  for (auto& s : streams_) s->stop();
  started_ = false;
}

FaultCode ArchFrameSource::check() {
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
    if (use_ == CalibrationUse::Poses) {
      auto cal = calib::parse_calibration(calibration_.text(), calibration_.file().string());
      ArchGeometry g = base_geometry_;
      if (!cal || !apply_calibration(*cal, g)) {
        // The reader's message names the file already.
        if (calibration_.reject())
          log(LogCategory::Calibration, LogLevel::Error, "%s%s; measuring waits for a valid calibration",
              cal ? calibration_.file().c_str() : cal.error().message.c_str(), cal ? ": does not fit the arch's cameras" : "");
        return FaultCode::CalibrationMissing;
      }
      geometry_ = g;
      geometry_pending_ = true;
    }
    const std::uint32_t before = calibration_.id();
    const bool again = calibration_.accepted_before();
    calibration_.accept();
    if (again && calibration_.id() != before)
      log(LogCategory::Calibration, LogLevel::Info, "%s changed: new poses and identity %08x from the next measurement",
          calibration_.file().c_str(), calibration_.id());
  }
  return FaultCode::None;
}

bool ArchFrameSource::take_geometry(ArchGeometry& out) {
  if (!geometry_pending_) return false;
  geometry_pending_ = false;
  out = geometry_;
  return true;
}

FaultCode ArchFrameSource::capture(std::span<FrameView> frames, std::int64_t trigger_ns) {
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

bool ArchFrameSource::last_truth(GroundTruth& out) const {
  return !cameras_.empty() && !frames_.empty() && cameras_[0]->truth_at(frames_[0].timestamp_ns, out);
}

Capture ArchFrameSource::last_capture() const {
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
  if (GroundTruth t; last_truth(t)) c.truth = t.truth;
  return c;
}

std::size_t ArchFrameSource::ring_bytes() const {
  std::size_t n = 0;
  for (const auto& s : streams_) n += s->ring().bytes();
  return n;
}

}  // namespace palvol::daemon
