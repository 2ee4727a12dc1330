#include "palvol/hal/replay/replay.hpp"

#include "palvol/platform/clock.hpp"
#include "palvol/platform/log.hpp"

#include <algorithm>
#include <cmath>
#include <system_error>

namespace palvol::replay {

namespace fs = std::filesystem;

namespace {

constexpr const char* kManifest = "capture.json";

std::size_t bytes_of(const FrameBuffer& f) {
  return f.depth.size() * sizeof(std::uint16_t) + f.color.size() * sizeof(Rgb8) + f.intensity.size() * sizeof(std::uint16_t);
}

std::string size_text(const CameraModel& m) {
  return std::to_string(m.intrinsics.width) + "x" + std::to_string(m.intrinsics.height);
}

std::string images_text(const CameraModel& m) {
  std::string s = "depth";
  if (m.has_color) s += " + color";
  if (m.has_intensity) s += " + intensity";
  return s;
}

std::string names_text(const std::vector<CameraModel>& models) {
  std::string s;
  for (const auto& m : models) s += (s.empty() ? "" : ", ") + m.name;
  return s;
}

// The capture directories under `path`, sorted by name; `path` itself when it is one.
Result<std::vector<fs::path>> list_captures(const fs::path& path) {
  std::error_code ec;
  if (path.empty()) return fail("replay: no capture directory given");
  if (!fs::is_directory(path, ec)) return fail("replay: " + path.string() + ": no such directory");
  if (fs::exists(path / kManifest, ec)) return std::vector<fs::path>{path};
  std::vector<fs::path> dirs;
  for (fs::directory_iterator it(path, ec), end; !ec && it != end; it.increment(ec)) {
    std::error_code ec2;
    if (it->is_directory(ec2) && fs::exists(it->path() / kManifest, ec2)) dirs.push_back(it->path());
  }
  if (ec) return fail("replay: " + path.string() + ": cannot list: " + ec.message());
  if (dirs.empty())
    return fail("replay: " + path.string() + ": no captures (no " + kManifest + " in it or in a directory inside it)");
  std::sort(dirs.begin(), dirs.end(), [](const fs::path& a, const fs::path& b) { return a.filename() < b.filename(); });
  return dirs;
}

// The same cameras, by name, with the same sizes and images as the first capture.
Result<> check_same_cameras(const Capture& c, const fs::path& dir, const std::vector<CameraModel>& first,
                            const fs::path& first_dir) {
  const std::string file = (dir / kManifest).string();
  for (const auto& want : first) {
    const auto it =
        std::find_if(c.cameras.begin(), c.cameras.end(), [&](const CameraCapture& cc) { return cc.model.name == want.name; });
    if (it == c.cameras.end())
      return fail(file + ": no camera '" + want.name + "' (the first capture, " + first_dir.string() + ", has " +
                  names_text(first) + ")");
    if (it->model.intrinsics.width != want.intrinsics.width || it->model.intrinsics.height != want.intrinsics.height)
      return fail(file + ": camera '" + want.name + "' is " + size_text(it->model) + ", expected " + size_text(want) +
                  " as in the first capture, " + first_dir.string());
    if (it->model.has_color != want.has_color || it->model.has_intensity != want.has_intensity)
      return fail(file + ": camera '" + want.name + "' has " + images_text(it->model) + ", expected " + images_text(want) +
                  " as in the first capture, " + first_dir.string());
  }
  if (c.cameras.size() != first.size()) {
    for (const auto& cc : c.cameras) {
      if (std::none_of(first.begin(), first.end(), [&](const CameraModel& m) { return m.name == cc.model.name; }))
        return fail(file + ": camera '" + cc.model.name + "' is not in the first capture, " + first_dir.string() + " (" +
                    names_text(first) + ")");
    }
  }
  return {};
}

}  // namespace

ReplayArch::ReplayArch(const ReplaySettings& s) : s_(s) {}

ReplayArch::~ReplayArch() {
  {
    std::lock_guard lock(m_);
    quit_ = true;
  }
  cv_.notify_all();
  if (loader_.joinable()) loader_.join();
}

Result<std::unique_ptr<ReplayArch>> ReplayArch::open(const ReplaySettings& settings) {
  if (!std::isfinite(settings.rate_fps) || settings.rate_fps < 0 || settings.rate_fps > 1000)
    return fail("replay: rate " + std::to_string(settings.rate_fps) + " fps: expected 0 (as fast as grabbed) ... 1000");
  std::unique_ptr<ReplayArch> a(new ReplayArch(settings));
  PALVOL_TRY(dirs, list_captures(settings.path));
  a->dirs_ = std::move(dirs);
  a->period_ns_ = settings.rate_fps > 0 ? static_cast<std::int64_t>(std::llround(1e9 / settings.rate_fps)) : 0;

  // The first capture whole: its models and geometry; then only the others' manifests (a day of
  // captures is checked in seconds; their images are validated when they are decoded).
  PALVOL_TRY(first, read_capture(a->dirs_.front()));
  for (const auto& cc : first.cameras) a->models_.push_back(cc.model);
  auto geometry = first.geometry();
  if (!geometry) return fail("replay: " + a->dirs_.front().string() + ": " + geometry.error().message);
  a->geometry_ = *geometry;
  for (std::size_t i = 1; i < a->dirs_.size(); ++i) {
    PALVOL_TRY(manifest, read_capture_manifest(a->dirs_[i]));
    PALVOL_CHECK(check_same_cameras(manifest, a->dirs_[i], a->models_, a->dirs_.front()));
  }

  Set proto;
  for (const auto& m : a->models_) proto.frames.push_back(make_frame_buffer(m));
  proto.offset_ns.assign(a->models_.size(), 0);
  std::size_t per_set = 0;
  for (const auto& f : proto.frames) per_set += bytes_of(f);
  a->preloaded_ = per_set * a->dirs_.size() <= settings.preload_limit_bytes;
  a->next_.assign(a->models_.size(), 0);
  a->started_.assign(a->models_.size(), false);
  if (a->preloaded_) {
    a->sets_.assign(a->dirs_.size(), proto);
    for (std::size_t i = 0; i < a->dirs_.size(); ++i) PALVOL_CHECK(a->fill(a->sets_[i], i));
  } else {
    a->sets_.assign(2, proto);
    a->loader_ = std::thread([p = a.get()] { p->loader(); });
  }
  return a;
}

std::size_t ReplayArch::frame_bytes() const {
  std::size_t n = 0;
  for (const auto& s : sets_)
    for (const auto& f : s.frames) n += bytes_of(f);
  return n;
}

std::vector<std::unique_ptr<DepthCamera>> ReplayArch::cameras() {
  std::vector<std::unique_ptr<DepthCamera>> out;
  for (std::size_t i = 0; i < models_.size(); ++i) out.push_back(std::make_unique<ReplayCamera>(*this, static_cast<int>(i)));
  return out;
}

// Decodes capture `capture_index` into `set` (start-up or the loader thread: allocates).
Result<> ReplayArch::fill(Set& set, std::size_t capture_index) {
  PALVOL_TRY(c, read_capture(dirs_[capture_index]));
  // The manifest was checked at open; the images now, and the manifest again in case the
  // directory changed since.
  PALVOL_CHECK(check_same_cameras(c, dirs_[capture_index], models_, dirs_.front()));
  for (std::size_t i = 0; i < models_.size(); ++i) {
    const auto it = std::find_if(c.cameras.begin(), c.cameras.end(),
                                 [&](const CameraCapture& cc) { return cc.model.name == models_[i].name; });
    FrameBuffer& f = set.frames[i];
    std::copy(it->depth.begin(), it->depth.end(), f.depth.begin());
    std::copy(it->color.begin(), it->color.end(), f.color.begin());
    std::copy(it->intensity.begin(), it->intensity.end(), f.intensity.begin());
    // Keep the recorded skew between the cameras, not the recorded wall-clock time.
    set.offset_ns[i] = it->timestamp_ns.value_or(c.timestamp_ns) - c.timestamp_ns;
  }
  return {};
}

std::uint64_t ReplayArch::min_next_locked() const {
  std::uint64_t lo = kNone;
  for (std::size_t i = 0; i < next_.size(); ++i)
    if (started_[i]) lo = std::min(lo, next_[i]);
  return lo == kNone ? 0 : lo;
}

std::uint64_t ReplayArch::time_slot(std::int64_t now_ns) const {
  if (period_ns_ <= 0 || !clock_started_ || now_ns < t0_ns_) return 0;
  return static_cast<std::uint64_t>((now_ns - t0_ns_) / period_ns_);
}

ReplayArch::Set* ReplayArch::find_locked(std::uint64_t slot) {
  if (preloaded_) return &sets_[slot % dirs_.size()];
  for (auto& s : sets_)
    if (s.slot == slot) return &s;
  return nullptr;
}

// Keeps the slot the slowest camera (or the clock) is at and the one after it decoded.
void ReplayArch::loader() {
  std::unique_lock lock(m_);
  while (!quit_) {
    std::uint64_t want = min_next_locked();
    if (period_ns_ > 0) want = std::max(want, time_slot(monotonic_ns()));
    const std::uint64_t keep[2] = {want, want + 1};
    std::uint64_t todo = kNone;
    for (const std::uint64_t k : keep)
      if (todo == kNone && !past_end(k) && find_locked(k) == nullptr) todo = k;
    Set* free_set = nullptr;
    for (auto& s : sets_)
      if (free_set == nullptr && s.slot != keep[0] && s.slot != keep[1]) free_set = &s;
    if (todo != kNone && free_set != nullptr) {
      free_set->slot = kNone;  // invisible to the cameras while it is being filled
      lock.unlock();
      const std::size_t index = static_cast<std::size_t>(todo % dirs_.size());
      auto r = fill(*free_set, index);
      if (!r) log(LogCategory::Replay, LogLevel::Error, "%s", r.error().message.c_str());
      lock.lock();
      free_set->failed = !r;
      free_set->stamped_slot = kNone;
      free_set->slot = todo;
      cv_.notify_all();
      continue;
    }
    // Woken by a camera moving on, or at the next slot boundary when the clock drives.
    if (period_ns_ > 0 && clock_started_) {
      const std::int64_t next_boundary = t0_ns_ + static_cast<std::int64_t>(time_slot(monotonic_ns()) + 1) * period_ns_;
      cv_.wait_until(lock, std::chrono::steady_clock::time_point(std::chrono::nanoseconds(next_boundary)));
    } else {
      cv_.wait_for(lock, std::chrono::milliseconds(100));
    }
  }
}

void ReplayArch::camera_started(int index) {
  std::lock_guard lock(m_);
  const auto i = static_cast<std::size_t>(index);
  if (!clock_started_) {
    clock_started_ = true;
    t0_ns_ = monotonic_ns();
  }
  started_[i] = true;
  // A camera joining late starts where the others are, so the cameras stay together.
  std::uint64_t lo = kNone;
  for (std::size_t k = 0; k < next_.size(); ++k)
    if (started_[k] && k != i) lo = std::min(lo, next_[k]);
  next_[i] = lo == kNone ? next_[i] : lo;
  cv_.notify_all();
}

void ReplayArch::camera_stopped(int index) {
  std::lock_guard lock(m_);
  started_[static_cast<std::size_t>(index)] = false;
  cv_.notify_all();
}

bool ReplayArch::finished() const {
  if (s_.loop) return false;
  std::lock_guard lock(m_);
  const std::uint64_t now_slot = time_slot(monotonic_ns());
  bool any = false;
  for (std::size_t i = 0; i < next_.size(); ++i) {
    if (!started_[i]) continue;
    any = true;
    if (!past_end(std::max(next_[i], now_slot))) return false;
  }
  return any;
}

CameraStatus ReplayArch::grab(int index, FrameBuffer& out, std::chrono::milliseconds timeout) {
  const auto i = static_cast<std::size_t>(index);
  const CameraModel& m = models_[i];
  if (out.width != m.intrinsics.width || out.height != m.intrinsics.height ||
      out.depth.size() != sets_[0].frames[i].depth.size() || out.color.size() != sets_[0].frames[i].color.size() ||
      out.intensity.size() != sets_[0].frames[i].intensity.size())
    return CameraStatus::Error;
  const std::int64_t deadline_ns = monotonic_ns() + std::chrono::nanoseconds(timeout).count();
  const auto deadline = std::chrono::steady_clock::time_point(std::chrono::nanoseconds(deadline_ns));
  std::unique_lock lock(m_);
  for (;;) {
    const std::int64_t now = monotonic_ns();
    std::uint64_t target = next_[i];
    std::int64_t slot_start = 0;
    bool ready = true;
    if (period_ns_ > 0) {
      target = std::max(target, time_slot(now));  // a camera that fell behind skips to the current slot
      slot_start = t0_ns_ + static_cast<std::int64_t>(target) * period_ns_;
      ready = slot_start <= now;
    } else {
      ready = target <= min_next_locked() + 1;  // at most one capture ahead of the slowest camera
    }
    Set* set = ready && !past_end(target) ? find_locked(target) : nullptr;
    if (set != nullptr) {
      next_[i] = target + 1;
      cv_.notify_all();  // the loader may move on
      if (set->failed) return CameraStatus::Error;
      const FrameBuffer& f = set->frames[i];
      std::copy(f.depth.begin(), f.depth.end(), out.depth.begin());
      std::copy(f.color.begin(), f.color.end(), out.color.begin());
      std::copy(f.intensity.begin(), f.intensity.end(), out.intensity.begin());
      if (period_ns_ == 0 && set->stamped_slot != target) {
        // Rate 0: the slot's time is when its first frame is grabbed, the same for every camera.
        set->stamped_slot = target;
        set->base_ns = std::max(now, last_base_ns_ + 1);
        last_base_ns_ = set->base_ns;
      }
      out.timestamp_ns = (period_ns_ > 0 ? slot_start : set->base_ns) + set->offset_ns[i];
      return CameraStatus::Ok;
    }
    if (now >= deadline_ns) return CameraStatus::Timeout;
    // Wait for the slot's start, the loader, or the other cameras; never past the deadline.
    auto until = deadline;
    if (period_ns_ > 0 && !ready && slot_start < deadline_ns)
      until = std::chrono::steady_clock::time_point(std::chrono::nanoseconds(slot_start));
    cv_.wait_until(lock, until);
  }
}

Result<> ReplayCamera::start() {
  if (started_) return {};
  arch_.camera_started(index_);
  started_ = true;
  return {};
}

void ReplayCamera::stop() {
  if (!started_) return;
  arch_.camera_stopped(index_);
  started_ = false;
}

CameraStatus ReplayCamera::grab(FrameBuffer& out, std::chrono::milliseconds timeout) {
  if (!started_) return CameraStatus::Error;
  const CameraStatus st = arch_.grab(index_, out, timeout);
  if (st == CameraStatus::Ok)
    frames_.fetch_add(1, std::memory_order_relaxed);
  else if (st == CameraStatus::Timeout)
    timeouts_.fetch_add(1, std::memory_order_relaxed);
  else
    errors_.fetch_add(1, std::memory_order_relaxed);
  return st;
}

CameraHealth ReplayCamera::health() const {
  CameraHealth h;
  h.frames = frames_.load(std::memory_order_relaxed);
  h.timeouts = timeouts_.load(std::memory_order_relaxed);
  h.errors = errors_.load(std::memory_order_relaxed);
  return h;
}

}  // namespace palvol::replay
