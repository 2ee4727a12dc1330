#include "palvol/hal/sim/sim_arch.hpp"

#include "palvol/platform/clock.hpp"

#include <algorithm>
#include <cstdio>

namespace palvol::sim {

namespace {

std::int64_t ns(std::chrono::milliseconds d) { return std::chrono::nanoseconds(d).count(); }

// The scene under the arch before the first pallet: the floor alone.
Scene empty_arch() {
  Scene s;
  s.name = "empty";
  return s;
}

}  // namespace

SimArch::SimArch(Arch arch, SimSiteSettings settings) : renderer_(std::move(arch)), s_(std::move(settings)) {
  if (s_.scenes.empty()) s_.scenes.push_back(empty_arch());
  s_.scene_names.resize(s_.scenes.size());
  s_.fps = std::clamp(s_.fps, 1.0, 120.0);
}

SimArch::~SimArch() {
  {
    std::lock_guard lock(mutex_);
    stop_ = true;
  }
  wake_.notify_all();
  if (world_.joinable()) world_.join();
}

std::vector<std::unique_ptr<DepthCamera>> SimArch::cameras() {
  std::vector<std::unique_ptr<DepthCamera>> out;
  for (std::size_t i = 0; i < arch().cameras.size(); ++i)
    out.push_back(std::make_unique<SimDepthCamera>(*this, static_cast<int>(i)));
  return out;
}

std::unique_ptr<SimTrigger> SimArch::trigger() {
  auto t = std::make_unique<SimTrigger>(*this);
  trigger_ = t.get();
  return t;
}

void SimArch::user_started() {
  std::unique_lock lock(mutex_);
  if (users_++ > 0) return;
  // The empty arch is there before the world's thread starts, so the first grab has a frame.
  lock.unlock();
  Capture empty;
  renderer_.render(empty_arch(), s_.seed, empty);
  lock.lock();
  front_ = std::move(empty);
  stop_ = false;
  world_ = std::thread([this] { run(); });
}

void SimArch::user_stopped() {
  std::unique_lock lock(mutex_);
  if (users_ == 0 || --users_ > 0) return;
  stop_ = true;
  lock.unlock();
  wake_.notify_all();
  if (world_.joinable()) world_.join();
}

void SimArch::request_pass() {
  {
    std::lock_guard lock(mutex_);
    requested_ = true;
  }
  wake_.notify_all();
}

void SimArch::render_pass(std::uint64_t pass, Capture& out) {
  // Pass 1 is the first pallet: scene 0 with the configured seed.
  renderer_.render(s_.scenes[(pass - 1) % s_.scenes.size()], s_.seed + pass - 1, out);
}

void SimArch::run() {
  Capture next;
  std::unique_lock lock(mutex_);
  std::int64_t due = s_.pass_interval.count() > 0 ? monotonic_ns() + ns(s_.pass_interval) : 0;
  while (!stop_) {
    const std::uint64_t pass = arrived_ + 1;
    // Drawn ahead while the current pallet stands: it arrives without a rendering delay.
    lock.unlock();
    render_pass(pass, next);
    lock.lock();
    for (;;) {
      if (stop_) return;
      if (requested_ || (due != 0 && monotonic_ns() >= due)) break;
      if (due == 0)
        wake_.wait(lock);
      else
        wake_.wait_for(lock, std::chrono::nanoseconds(std::max<std::int64_t>(0, due - monotonic_ns())));
    }
    requested_ = false;
    const std::int64_t arrival = monotonic_ns();
    std::swap(front_, next);
    arrived_ = pass;
    history_[pass % history_.size()] = Pass{arrival, (pass - 1) % s_.scenes.size()};
    if (s_.pass_interval.count() > 0) due = arrival + ns(s_.pass_interval);
    // The barrier reports the pallet once it has stopped under the arch.
    const std::int64_t report_at = arrival + ns(s_.settle);
    while (!stop_ && monotonic_ns() < report_at) wake_.wait_for(lock, std::chrono::nanoseconds(report_at - monotonic_ns()));
    if (stop_) return;
    if (trigger_) trigger_->report(report_at);
  }
}

CameraStatus SimArch::grab(int index, FrameBuffer& out, std::int64_t& next_ns, std::chrono::milliseconds timeout) {
  const std::int64_t now = monotonic_ns();
  if (next_ns > now) {
    const std::int64_t wait = next_ns - now;
    if (wait > ns(timeout)) {
      std::this_thread::sleep_for(timeout);
      return CameraStatus::Timeout;
    }
    std::this_thread::sleep_for(std::chrono::nanoseconds(wait));
  }
  std::lock_guard lock(mutex_);
  if (front_.cameras.size() <= static_cast<std::size_t>(index)) return CameraStatus::Error;
  const CameraCapture& c = front_.cameras[static_cast<std::size_t>(index)];
  if (out.depth.size() != c.depth.size() || (!out.color.empty() && out.color.size() != c.color.size()) ||
      (!out.intensity.empty() && out.intensity.size() != c.intensity.size()))
    return CameraStatus::Error;
  std::copy(c.depth.begin(), c.depth.end(), out.depth.begin());
  if (!out.color.empty()) std::copy(c.color.begin(), c.color.end(), out.color.begin());
  if (!out.intensity.empty()) std::copy(c.intensity.begin(), c.intensity.end(), out.intensity.begin());
  out.timestamp_ns = monotonic_ns();
  const auto period = static_cast<std::int64_t>(1e9 / s_.fps);
  // The next one a period on; after a stall (or the first frame), a period from now.
  next_ns = next_ns == 0 || next_ns + period < out.timestamp_ns ? out.timestamp_ns + period : next_ns + period;
  return CameraStatus::Ok;
}

bool SimArch::truth_at(std::int64_t timestamp_ns, GroundTruth& out) const {
  std::lock_guard lock(mutex_);
  const std::uint64_t oldest = arrived_ > history_.size() ? arrived_ - history_.size() + 1 : 1;
  for (std::uint64_t p = arrived_; p >= oldest && p > 0; --p) {
    const Pass& h = history_[p % history_.size()];
    if (h.arrival_ns > timestamp_ns) continue;
    const Scene& s = s_.scenes[h.scene];
    out.truth = s.truth;
    std::snprintf(out.scene, sizeof out.scene, "%s",
                  s_.scene_names[h.scene].empty() ? s.name.c_str() : s_.scene_names[h.scene].c_str());
    return true;
  }
  return false;
}

std::uint64_t SimArch::passes() const {
  std::lock_guard lock(mutex_);
  return arrived_;
}

SimDepthCamera::SimDepthCamera(SimArch& arch, int index) : arch_(arch), index_(index) {}

const CameraModel& SimDepthCamera::model() const { return arch_.arch().cameras[static_cast<std::size_t>(index_)].model; }

Result<> SimDepthCamera::start() {
  if (index_ < 0 || static_cast<std::size_t>(index_) >= arch_.arch().cameras.size())
    return fail("sim camera " + std::to_string(index_) + ": the arch has no such camera");
  if (started_) return {};
  started_ = true;
  next_ns_ = 0;
  arch_.user_started();
  return {};
}

void SimDepthCamera::stop() {
  if (!started_) return;
  started_ = false;
  arch_.user_stopped();
}

CameraStatus SimDepthCamera::grab(FrameBuffer& out, std::chrono::milliseconds timeout) {
  if (!started_) return CameraStatus::Error;
  const CameraModel& m = model();
  if (out.width != m.intrinsics.width || out.height != m.intrinsics.height) return CameraStatus::Error;
  return arch_.grab(index_, out, next_ns_, timeout);
}

SimTrigger::~SimTrigger() {
  stop();
  std::lock_guard lock(arch_.mutex_);
  if (arch_.trigger_ == this) arch_.trigger_ = nullptr;
}

Result<> SimTrigger::start() {
  PALVOL_CHECK(SoftwareTrigger::start());
  if (!started_) {
    started_ = true;
    arch_.user_started();
  }
  return {};
}

void SimTrigger::stop() {
  SoftwareTrigger::stop();
  if (!started_) return;
  started_ = false;
  arch_.user_stopped();
}

bool SimTrigger::fire(TriggerEvent::Kind kind, std::int64_t /*timestamp_ns*/) {
  if (poll_fd() < 0) return false;  // not started
  if (kind == TriggerEvent::Kind::PalletPresent) arch_.request_pass();
  return true;
}

}  // namespace palvol::sim
