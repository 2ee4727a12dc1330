#include "palvol/hal/v4l2_camera.hpp"

#include "palvol/platform/clock.hpp"
#include "palvol/platform/log.hpp"

#include <fcntl.h>
#include <linux/videodev2.h>
#include <poll.h>
#include <sys/ioctl.h>
#include <sys/mman.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <cstdarg>
#include <cstdio>
#include <cstring>
#include <ctime>
#include <span>
#include <utility>

namespace palvol {
namespace {

constexpr std::int64_t kNsPerMs = 1'000'000;

// strerror() may format into a buffer it allocates; the description table does not.
const char* errno_text(int err) {
  const char* s = strerrordesc_np(err);
  return s != nullptr ? s : "unknown error";
}

int xioctl(int fd, unsigned long request, void* arg) {
  int r = 0;
  do {
    r = ::ioctl(fd, request, arg);
  } while (r < 0 && errno == EINTR);
  return r;
}

// "Z16", "YUYV", "GREY": the FourCC with its padding spaces dropped; hex if it is not printable.
struct FourccName {
  char text[12];
};
FourccName fourcc_name(std::uint32_t code) {
  FourccName n{};
  int len = 0;
  for (int i = 0; i < 4; ++i) {
    const char c = static_cast<char>((code >> (8 * i)) & 0xff);
    if (c < 0x20 || c > 0x7e) {
      std::snprintf(n.text, sizeof n.text, "0x%08x", code);
      return n;
    }
    n.text[len++] = c;
  }
  while (len > 0 && n.text[len - 1] == ' ') --len;
  n.text[len] = '\0';
  return n;
}

// Appends to a fixed message buffer (start-up and reopen messages; no allocation).
void append(char* buf, std::size_t size, const char* fmt, ...) __attribute__((format(printf, 3, 4)));
void append(char* buf, std::size_t size, const char* fmt, ...) {
  const std::size_t used = std::strlen(buf);
  if (used + 1 >= size) return;
  va_list args;
  va_start(args, fmt);
  std::vsnprintf(buf + used, size - used, fmt, args);
  va_end(args);
}

void sleep_until_ns(std::int64_t when_ns) {
  timespec ts{};
  ts.tv_sec = static_cast<time_t>(when_ns / 1'000'000'000);
  ts.tv_nsec = static_cast<long>(when_ns % 1'000'000'000);
  while (clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME, &ts, nullptr) == EINTR) {}
}

}  // namespace

std::uint32_t v4l2_depth_format(const std::string& name) {
  if (name == "Z16" || name == "Z16 ") return V4L2_PIX_FMT_Z16;
  if (name == "Y16" || name == "Y16 ") return V4L2_PIX_FMT_Y16;
  return 0;
}

V4l2DepthCamera::V4l2DepthCamera(V4l2CameraSettings settings, DeviceLocator& locator)
    : settings_(std::move(settings)), locator_(locator) {}

V4l2DepthCamera::~V4l2DepthCamera() { stop(); }

std::unique_ptr<DepthCamera> make_v4l2_camera(V4l2CameraSettings settings, DeviceLocator& locator) {
  return std::make_unique<V4l2DepthCamera>(std::move(settings), locator);
}

Result<> V4l2DepthCamera::start() {
  stop();
  const std::string who = "camera " + settings_.model.name + ": ";
  const Intrinsics& in = settings_.model.intrinsics;
  if (in.width <= 0 || in.height <= 0)
    return fail(who + "the camera model has no image size (intrinsics width x height come from the arch config)");
  if (settings_.formats.empty() || settings_.formats.size() > wanted_.size())
    return fail(who + "formats: expected 1 to " + std::to_string(wanted_.size()) + " names (Z16, Y16), found " +
                std::to_string(settings_.formats.size()));
  wanted_count_ = 0;
  for (const std::string& name : settings_.formats) {
    const std::uint32_t code = v4l2_depth_format(name);
    if (code == 0) return fail(who + "formats: '" + name + "' is not a depth format this backend reads (Z16, Y16)");
    wanted_[static_cast<std::size_t>(wanted_count_++)] = code;
  }
  if (settings_.buffers < 1 || settings_.buffers > kV4l2MaxBuffers)
    return fail(who + "buffers: expected 1 to " + std::to_string(kV4l2MaxBuffers) + ", found " +
                std::to_string(settings_.buffers));
  if (settings_.fps <= 0) return fail(who + "fps: expected a positive rate, found " + std::to_string(settings_.fps));
  if (!(settings_.depth_units_mm > 0.0) || !std::isfinite(settings_.depth_units_mm))
    return fail(who + "depth_units_mm: expected a positive number, found " + std::to_string(settings_.depth_units_mm));
  if (settings_.reopen_interval.count() < 0) return fail(who + "reopen_interval: expected 0 ms or more");
  if (settings_.stalls_before_reset < 0) return fail(who + "stalls_before_reset: expected 0 (never) or more");

  if (open_device() != Open::Ok) return fail(who + why_);
  started_ = true;
  consecutive_stalls_ = 0;
  log(LogCategory::Camera, LogLevel::Info, "%s: streaming %s %dx%d from %s (%s), %d buffers", settings_.model.name.c_str(),
      fourcc_name(pixel_format_).text, in.width, in.height, node_, locator_.describe(), buffer_count_);
  return {};
}

void V4l2DepthCamera::stop() {
  close_device();
  started_ = false;
}

V4l2DepthCamera::Open V4l2DepthCamera::open_device() {
  why_[0] = '\0';
  node_[0] = '\0';
  if (!locator_.find(std::span<char>(node_, sizeof node_))) {
    std::snprintf(why_, sizeof why_, "not attached (%s)", locator_.describe());
    return Open::NotAttached;
  }
  node_[sizeof node_ - 1] = '\0';
  UniqueFd opened(::open(node_, O_RDWR | O_NONBLOCK | O_CLOEXEC));
  if (!opened) {
    const int e = errno;
    std::snprintf(why_, sizeof why_, "%s: cannot open (%s)%s", node_, errno_text(e),
                  e == EACCES ? "; is the service user in the group the udev rule gives the node (video, or palvol)?" : "");
    return (e == ENOENT || e == ENODEV || e == ENXIO) ? Open::NotAttached : Open::Failed;
  }
  fd_ = std::move(opened);
  const int fd = fd_.get();
  // Every refusal below closes the node again; a node that vanishes meanwhile is "not attached".
  auto refuse = [this](int err) {
    close_device();
    return err == ENODEV ? Open::NotAttached : Open::Failed;
  };

  v4l2_capability cap{};
  if (xioctl(fd, VIDIOC_QUERYCAP, &cap) < 0) {
    const int e = errno;
    std::snprintf(why_, sizeof why_, "%s: VIDIOC_QUERYCAP failed (%s); not a V4L2 node?", node_, errno_text(e));
    return refuse(e);
  }
  // A device with several nodes (depth, IR, metadata) reports the union in `capabilities`; what
  // this node can do is in device_caps.
  const std::uint32_t caps = (cap.capabilities & V4L2_CAP_DEVICE_CAPS) != 0 ? cap.device_caps : cap.capabilities;
  if ((caps & V4L2_CAP_VIDEO_CAPTURE) == 0 || (caps & V4L2_CAP_STREAMING) == 0) {
    std::snprintf(why_, sizeof why_,
                  "%s (%.32s, driver %.16s) is not a streaming video capture node: capabilities 0x%08x, expected "
                  "VIDEO_CAPTURE and STREAMING%s",
                  node_, reinterpret_cast<const char*>(cap.card), reinterpret_cast<const char*>(cap.driver), caps,
                  (caps & V4L2_CAP_VIDEO_CAPTURE_MPLANE) != 0 ? " (multi-planar capture is not supported)" : "");
    return refuse(0);
  }

  std::array<std::uint32_t, 32> offered{};
  std::size_t offered_count = 0;
  for (std::uint32_t i = 0; i < offered.size(); ++i) {
    v4l2_fmtdesc desc{};
    desc.index = i;
    desc.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
    if (xioctl(fd, VIDIOC_ENUM_FMT, &desc) < 0) {
      const int e = errno;
      if (e == EINVAL) break;  // past the last format
      std::snprintf(why_, sizeof why_, "%s: VIDIOC_ENUM_FMT %u failed (%s)", node_, i, errno_text(e));
      return refuse(e);
    }
    offered[offered_count++] = desc.pixelformat;
  }
  std::uint32_t chosen = 0;
  for (int w = 0; w < wanted_count_ && chosen == 0; ++w)
    for (std::size_t o = 0; o < offered_count; ++o)
      if (offered[o] == wanted_[static_cast<std::size_t>(w)]) chosen = offered[o];
  if (chosen == 0) {
    std::snprintf(why_, sizeof why_, "%s offers ", node_);
    if (offered_count == 0) append(why_, sizeof why_, "no formats");
    for (std::size_t o = 0; o < offered_count; ++o)
      append(why_, sizeof why_, "%s%s", o == 0 ? "" : ", ", fourcc_name(offered[o]).text);
    append(why_, sizeof why_, "; expected ");
    for (int w = 0; w < wanted_count_; ++w)
      append(why_, sizeof why_, "%s%s", w == 0 ? "" : (w + 1 == wanted_count_ ? " or " : ", "),
             fourcc_name(wanted_[static_cast<std::size_t>(w)]).text);
    return refuse(0);
  }

  const Intrinsics& in = settings_.model.intrinsics;
  const auto width = static_cast<std::uint32_t>(in.width), height = static_cast<std::uint32_t>(in.height);
  v4l2_format fmt{};
  fmt.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
  fmt.fmt.pix.width = width;
  fmt.fmt.pix.height = height;
  fmt.fmt.pix.pixelformat = chosen;
  fmt.fmt.pix.field = V4L2_FIELD_NONE;
  if (xioctl(fd, VIDIOC_S_FMT, &fmt) < 0) {
    const int e = errno;
    std::snprintf(why_, sizeof why_, "%s: VIDIOC_S_FMT %s %ux%u failed (%s)", node_, fourcc_name(chosen).text, width, height,
                  errno_text(e));
    return refuse(e);
  }
  // Drivers adjust what they cannot do instead of failing: check what was set.
  if (fmt.fmt.pix.pixelformat != chosen || fmt.fmt.pix.width != width || fmt.fmt.pix.height != height) {
    std::snprintf(why_, sizeof why_, "%s: asked for %s %ux%u (the camera model's size), the driver set %s %ux%u", node_,
                  fourcc_name(chosen).text, width, height, fourcc_name(fmt.fmt.pix.pixelformat).text, fmt.fmt.pix.width,
                  fmt.fmt.pix.height);
    return refuse(0);
  }
  const std::uint32_t row_bytes = width * 2;
  const std::uint32_t bytes_per_line = fmt.fmt.pix.bytesperline == 0 ? row_bytes : fmt.fmt.pix.bytesperline;
  if (bytes_per_line < row_bytes) {
    std::snprintf(why_, sizeof why_, "%s: bytesperline %u is less than a row of %u 16-bit pixels", node_, bytes_per_line, width);
    return refuse(0);
  }

  // The rate is a wish: many UVC depth cameras run at one fixed rate per size.
  v4l2_streamparm parm{};
  parm.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
  parm.parm.capture.timeperframe.numerator = 1;
  parm.parm.capture.timeperframe.denominator = static_cast<std::uint32_t>(settings_.fps);
  if (xioctl(fd, VIDIOC_S_PARM, &parm) < 0) {
    const int e = errno;
    if (e == ENODEV) {
      std::snprintf(why_, sizeof why_, "%s: went away while negotiating", node_);
      return refuse(e);
    }
    log(LogCategory::Camera, LogLevel::Warning, "%s: %s refused %d fps (%s); it keeps its own rate", settings_.model.name.c_str(),
        node_, settings_.fps, errno_text(e));
  } else if ((parm.parm.capture.capability & V4L2_CAP_TIMEPERFRAME) == 0) {
    log(LogCategory::Camera, LogLevel::Warning, "%s: %s cannot set its frame rate; it keeps its own",
        settings_.model.name.c_str(), node_);
  } else if (parm.parm.capture.timeperframe.numerator * static_cast<std::uint32_t>(settings_.fps) !=
             parm.parm.capture.timeperframe.denominator) {
    log(LogCategory::Camera, LogLevel::Info, "%s: %s runs at %u/%u s per frame (asked 1/%d)", settings_.model.name.c_str(), node_,
        parm.parm.capture.timeperframe.numerator, parm.parm.capture.timeperframe.denominator, settings_.fps);
  }

  v4l2_requestbuffers req{};
  req.count = static_cast<std::uint32_t>(settings_.buffers);
  req.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
  req.memory = V4L2_MEMORY_MMAP;
  if (xioctl(fd, VIDIOC_REQBUFS, &req) < 0) {
    const int e = errno;
    std::snprintf(why_, sizeof why_, "%s: VIDIOC_REQBUFS %d MMAP buffers failed (%s)", node_, settings_.buffers, errno_text(e));
    return refuse(e);
  }
  if (req.count == 0 || req.count > static_cast<std::uint32_t>(kV4l2MaxBuffers)) {
    std::snprintf(why_, sizeof why_, "%s: asked for %d MMAP buffers, the driver gave %u (this backend maps 1 to %d)", node_,
                  settings_.buffers, req.count, kV4l2MaxBuffers);
    return refuse(0);
  }
  const std::size_t frame_bytes = static_cast<std::size_t>(bytes_per_line) * (height - 1) + row_bytes;
  for (std::uint32_t i = 0; i < req.count; ++i) {
    v4l2_buffer buf{};
    buf.index = i;
    buf.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
    buf.memory = V4L2_MEMORY_MMAP;
    if (xioctl(fd, VIDIOC_QUERYBUF, &buf) < 0) {
      const int e = errno;
      std::snprintf(why_, sizeof why_, "%s: VIDIOC_QUERYBUF %u failed (%s)", node_, i, errno_text(e));
      return refuse(e);
    }
    if (buf.length < frame_bytes) {
      std::snprintf(why_, sizeof why_, "%s: buffer %u has %u bytes, a %ux%u frame at %u bytes per line needs %zu", node_, i,
                    buf.length, width, height, bytes_per_line, frame_bytes);
      return refuse(0);
    }
    void* data = ::mmap(nullptr, buf.length, PROT_READ | PROT_WRITE, MAP_SHARED, fd, buf.m.offset);
    if (data == MAP_FAILED) {
      const int e = errno;
      std::snprintf(why_, sizeof why_, "%s: mmap of buffer %u (%u bytes) failed (%s)", node_, i, buf.length, errno_text(e));
      return refuse(e);
    }
    mappings_[i] = {data, buf.length};
    buffer_count_ = static_cast<int>(i) + 1;
  }
  for (int i = 0; i < buffer_count_; ++i) {
    v4l2_buffer buf{};
    buf.index = static_cast<std::uint32_t>(i);
    buf.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
    buf.memory = V4L2_MEMORY_MMAP;
    if (xioctl(fd, VIDIOC_QBUF, &buf) < 0) {
      const int e = errno;
      std::snprintf(why_, sizeof why_, "%s: VIDIOC_QBUF %d failed (%s)", node_, i, errno_text(e));
      return refuse(e);
    }
  }
  int type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
  if (xioctl(fd, VIDIOC_STREAMON, &type) < 0) {
    const int e = errno;
    std::snprintf(why_, sizeof why_, "%s: VIDIOC_STREAMON failed (%s)", node_, errno_text(e));
    return refuse(e);
  }
  pixel_format_ = chosen;
  bytes_per_line_ = bytes_per_line;
  consecutive_stalls_ = 0;
  return Open::Ok;
}

void V4l2DepthCamera::close_device() {
  if (!fd_) return;
  // A vanished device answers ENODEV here; the unmap and close still release everything.
  int type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
  (void)xioctl(fd_.get(), VIDIOC_STREAMOFF, &type);
  for (int i = 0; i < buffer_count_; ++i) {
    Mapping& m = mappings_[static_cast<std::size_t>(i)];
    if (m.data != nullptr) ::munmap(m.data, m.length);
    m = {};
  }
  buffer_count_ = 0;
  fd_.reset();
}

void V4l2DepthCamera::lose_device(const char* what, int err) {
  log(LogCategory::Camera, LogLevel::Warning, "%s: %s went away (%s: %s); reopening at most every %lld ms",
      settings_.model.name.c_str(), node_, what, err != 0 ? errno_text(err) : "error condition",
      static_cast<long long>(settings_.reopen_interval.count()));
  close_device();
  disconnects_.fetch_add(1, std::memory_order_relaxed);
  next_reopen_ns_ = monotonic_ns() + settings_.reopen_interval.count() * kNsPerMs;
  logged_reopen_failure_ = false;
}

bool V4l2DepthCamera::try_reopen(std::int64_t now_ns) {
  next_reopen_ns_ = now_ns + settings_.reopen_interval.count() * kNsPerMs;
  if (open_device() != Open::Ok) {
    if (!logged_reopen_failure_)
      log(LogCategory::Camera, LogLevel::Info, "%s: not back yet: %s", settings_.model.name.c_str(), why_);
    logged_reopen_failure_ = true;
    return false;
  }
  reconnects_.fetch_add(1, std::memory_order_relaxed);
  log(LogCategory::Camera, LogLevel::Info, "%s: back on %s (%s %dx%d, %d buffers)", settings_.model.name.c_str(), node_,
      fourcc_name(pixel_format_).text, settings_.model.intrinsics.width, settings_.model.intrinsics.height, buffer_count_);
  return true;
}

void V4l2DepthCamera::copy_frame(const std::uint8_t* src, FrameBuffer& out) const {
  const auto width = static_cast<std::size_t>(out.width);
  std::uint16_t* dst = out.depth.data();
  const double scale = pixel_format_ == V4L2_PIX_FMT_Y16 ? settings_.depth_units_mm : 1.0;
  // Both formats are little-endian 16-bit, as are x86-64 and aarch64: rows copy as they are.
  if (scale == 1.0) {
    for (int y = 0; y < out.height; ++y, src += bytes_per_line_, dst += width) std::memcpy(dst, src, width * 2);
    return;
  }
  for (int y = 0; y < out.height; ++y, src += bytes_per_line_) {
    for (std::size_t x = 0; x < width; ++x) {
      std::uint16_t raw = 0;
      std::memcpy(&raw, src + 2 * x, 2);  // rows need not be 2-byte aligned after padding
      const double mm = raw * scale + 0.5;
      *dst++ = mm >= 65535.0 ? std::uint16_t{65535} : static_cast<std::uint16_t>(mm);
    }
  }
}

CameraStatus V4l2DepthCamera::grab(FrameBuffer& out, std::chrono::milliseconds timeout) {
  if (!started_) return CameraStatus::Error;
  const Intrinsics& in = settings_.model.intrinsics;
  if (out.width != in.width || out.height != in.height ||
      out.depth.size() != static_cast<std::size_t>(in.width) * static_cast<std::size_t>(in.height)) {
    errors_.fetch_add(1, std::memory_order_relaxed);
    if (!logged_grab_error_)
      log(LogCategory::Camera, LogLevel::Error, "%s: grab() into a %dx%d buffer, the camera delivers %dx%d",
          settings_.model.name.c_str(), out.width, out.height, in.width, in.height);
    logged_grab_error_ = true;
    return CameraStatus::Error;
  }
  const std::int64_t deadline = monotonic_ns() + std::max<std::int64_t>(0, timeout.count()) * kNsPerMs;

  if (!fd_) {
    std::int64_t now = monotonic_ns();
    if (now < next_reopen_ns_) {
      // Not due: wait out the caller's timeout (or until due), so a caller looping on grab()
      // does not spin while the camera is away.
      sleep_until_ns(std::min(deadline, next_reopen_ns_));
      now = monotonic_ns();
      if (now < next_reopen_ns_) return CameraStatus::Disconnected;
    }
    if (!try_reopen(now)) return CameraStatus::Disconnected;
  }

  for (;;) {
    const std::int64_t left = deadline - monotonic_ns();
    // Rounded up: poll() must not return before the deadline and make us call it a stall early.
    const int wait_ms = left <= 0 ? 0 : static_cast<int>(std::min<std::int64_t>((left + kNsPerMs - 1) / kNsPerMs, 1 << 30));
    pollfd p{fd_.get(), POLLIN, 0};
    const int ready = ::poll(&p, 1, wait_ms);
    if (ready < 0) {
      const int e = errno;
      if (e == EINTR) continue;
      errors_.fetch_add(1, std::memory_order_relaxed);
      if (!logged_grab_error_)
        log(LogCategory::Camera, LogLevel::Error, "%s: poll on %s failed (%s)", settings_.model.name.c_str(), node_,
            errno_text(e));
      logged_grab_error_ = true;
      return CameraStatus::Error;
    }
    if (ready == 0) {
      if (monotonic_ns() < deadline) continue;
      timeouts_.fetch_add(1, std::memory_order_relaxed);
      ++consecutive_stalls_;
      if (settings_.stalls_before_reset > 0 && consecutive_stalls_ >= settings_.stalls_before_reset) {
        // Streaming but silent: a wedged camera (a UVC firmware stall) comes back after a port
        // reset and a fresh STREAMON, not by waiting.
        log(LogCategory::Camera, LogLevel::Warning, "%s: no frame from %s in %d grabs; resetting %s",
            settings_.model.name.c_str(), node_, consecutive_stalls_, locator_.describe());
        consecutive_stalls_ = 0;
        close_device();
        if (locator_.reset())
          resets_.fetch_add(1, std::memory_order_relaxed);
        else
          log(LogCategory::Camera, LogLevel::Warning, "%s: %s cannot be reset; reopening it", settings_.model.name.c_str(),
              locator_.describe());
        const std::int64_t now = monotonic_ns();
        if (open_device() != Open::Ok) {
          // Still away after the reset: a disconnect like any other, retried at the interval.
          disconnects_.fetch_add(1, std::memory_order_relaxed);
          log(LogCategory::Camera, LogLevel::Warning, "%s: not back after the reset: %s", settings_.model.name.c_str(), why_);
          next_reopen_ns_ = now + settings_.reopen_interval.count() * kNsPerMs;
          logged_reopen_failure_ = true;
        }
      }
      return CameraStatus::Timeout;
    }
    // The node went away (ENODEV makes vb2 report POLLERR) or the stream failed for good; both
    // need a reopen.
    if ((p.revents & (POLLERR | POLLHUP | POLLNVAL)) != 0) {
      lose_device("poll", 0);
      return CameraStatus::Disconnected;
    }

    v4l2_buffer buf{};
    buf.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
    buf.memory = V4L2_MEMORY_MMAP;
    if (xioctl(fd_.get(), VIDIOC_DQBUF, &buf) < 0) {
      const int e = errno;
      if (e == EAGAIN) continue;
      if (e == ENODEV) {
        lose_device("VIDIOC_DQBUF", e);
        return CameraStatus::Disconnected;
      }
      errors_.fetch_add(1, std::memory_order_relaxed);
      if (!logged_grab_error_)
        log(LogCategory::Camera, LogLevel::Error, "%s: VIDIOC_DQBUF on %s failed (%s)", settings_.model.name.c_str(), node_,
            errno_text(e));
      logged_grab_error_ = true;
      return CameraStatus::Error;
    }
    const std::size_t frame_bytes = static_cast<std::size_t>(bytes_per_line_) * static_cast<std::size_t>(in.height - 1) +
                                    static_cast<std::size_t>(in.width) * 2;
    const bool good = buf.index < static_cast<std::uint32_t>(buffer_count_) && (buf.flags & V4L2_BUF_FLAG_ERROR) == 0 &&
                      buf.bytesused >= frame_bytes;
    if (good) {
      copy_frame(static_cast<const std::uint8_t*>(mappings_[buf.index].data), out);
      // The driver's stamp is when the frame was captured, not when we got round to it.
      if ((buf.flags & V4L2_BUF_FLAG_TIMESTAMP_MASK) == V4L2_BUF_FLAG_TIMESTAMP_MONOTONIC)
        out.timestamp_ns = static_cast<std::int64_t>(buf.timestamp.tv_sec) * 1'000'000'000 +
                           static_cast<std::int64_t>(buf.timestamp.tv_usec) * 1000;
      else
        out.timestamp_ns = monotonic_ns();
    } else {
      // A damaged frame (USB packet loss): give the buffer back and wait for the next one.
      errors_.fetch_add(1, std::memory_order_relaxed);
    }
    if (buf.index < static_cast<std::uint32_t>(buffer_count_) && xioctl(fd_.get(), VIDIOC_QBUF, &buf) < 0) {
      const int e = errno;
      lose_device("VIDIOC_QBUF", e);
      if (!good) return CameraStatus::Disconnected;
    }
    if (!good) continue;
    frames_.fetch_add(1, std::memory_order_relaxed);
    consecutive_stalls_ = 0;
    logged_grab_error_ = false;
    return CameraStatus::Ok;  // the frame is whole even if the device went away after it
  }
}

CameraHealth V4l2DepthCamera::health() const {
  CameraHealth h;
  h.frames = frames_.load(std::memory_order_relaxed);
  h.timeouts = timeouts_.load(std::memory_order_relaxed);
  h.disconnects = disconnects_.load(std::memory_order_relaxed);
  h.reconnects = reconnects_.load(std::memory_order_relaxed);
  h.resets = resets_.load(std::memory_order_relaxed);
  h.errors = errors_.load(std::memory_order_relaxed);
  return h;
}

}  // namespace palvol
