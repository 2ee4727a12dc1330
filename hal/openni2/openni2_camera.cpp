#include "palvol/hal/openni2/openni2_camera.hpp"

#include "palvol/platform/clock.hpp"
#include "palvol/platform/log.hpp"

#include <OpenNI.h>

#include <algorithm>
#include <cstring>
#include <mutex>

namespace palvol::openni2 {

namespace {

// OpenNI is one library state per process: initialised by the first user, shut down after the
// last (several cameras, and list_devices(), share it).
std::mutex g_openni_mutex;
int g_openni_users = 0;

Result<> acquire_openni() {
  std::lock_guard lock(g_openni_mutex);
  if (g_openni_users == 0) {
    if (openni::OpenNI::initialize() != openni::STATUS_OK)
      return fail(std::string("OpenNI::initialize failed: ") + openni::OpenNI::getExtendedError());
  }
  ++g_openni_users;
  return {};
}

void release_openni() {
  std::lock_guard lock(g_openni_mutex);
  if (g_openni_users > 0 && --g_openni_users == 0) openni::OpenNI::shutdown();
}

std::string extended_error() {
  const char* e = openni::OpenNI::getExtendedError();
  return (e != nullptr && *e != '\0') ? e : "no further detail from OpenNI";
}

std::string read_serial(openni::Device& d) {
  char serial[64] = {};
  int size = sizeof serial;
  if (d.getProperty(ONI_DEVICE_PROPERTY_SERIAL_NUMBER, serial, &size) != openni::STATUS_OK) return {};
  serial[sizeof serial - 1] = '\0';
  return serial;
}

}  // namespace

Result<std::vector<OpenNi2DeviceInfo>> list_devices() {
  PALVOL_CHECK(acquire_openni());
  std::vector<OpenNi2DeviceInfo> out;
  openni::Array<openni::DeviceInfo> list;
  openni::OpenNI::enumerateDevices(&list);
  for (int i = 0; i < list.getSize(); ++i) {
    const openni::DeviceInfo& di = list[i];
    OpenNi2DeviceInfo info{di.getUri(), di.getName(), di.getVendor(), {}, di.getUsbVendorId(), di.getUsbProductId()};
    openni::Device d;
    if (d.open(di.getUri()) == openni::STATUS_OK) {
      info.serial = read_serial(d);
      d.close();
    }
    out.push_back(std::move(info));
  }
  release_openni();
  return out;
}

struct OpenNi2Camera::Impl {
  openni::Device device;
  openni::VideoStream depth, color;
  openni::VideoFrameRef depth_frame, color_frame;
  ClockMapper mapper;
  bool initialised = false, opened = false;
  explicit Impl(const ClockMapperSettings& c) : mapper(c) {}
};

OpenNi2Camera::OpenNi2Camera(OpenNi2Settings settings) : s_(std::move(settings)) {}

OpenNi2Camera::~OpenNi2Camera() { stop(); }

Result<> OpenNi2Camera::start() {
  stop();
  const std::string who = "openni2 camera '" + s_.model.name + "'";
  if (s_.model.has_intensity) return fail(who + ": has_intensity: an Xtion has no intensity image");
  if (s_.model.intrinsics.width <= 0 || s_.model.intrinsics.height <= 0)
    return fail(who + ": the camera model has no image size (width × height select the video mode)");
  auto impl = std::make_unique<Impl>(s_.clock);
  if (auto r = acquire_openni(); !r) return fail(who + ": " + r.error().message);
  impl->initialised = true;
  // From here every early return releases what was acquired.
  struct Undo {
    Impl* p;
    ~Undo() {
      if (p == nullptr) return;
      p->depth.destroy();
      p->color.destroy();
      if (p->opened) p->device.close();
      release_openni();
    }
  } undo{impl.get()};

  std::string uri = s_.uri;
  if (uri.empty() && !s_.serial.empty()) {
    openni::Array<openni::DeviceInfo> list;
    openni::OpenNI::enumerateDevices(&list);
    std::string seen;
    for (int i = 0; i < list.getSize() && uri.empty(); ++i) {
      openni::Device d;
      if (d.open(list[i].getUri()) != openni::STATUS_OK) continue;
      const std::string serial = read_serial(d);
      d.close();
      seen += (seen.empty() ? "" : ", ") + serial + " (" + list[i].getUri() + ")";
      if (serial == s_.serial) uri = list[i].getUri();
    }
    if (uri.empty())
      return fail(who + ": no device with serial " + s_.serial + " (attached: " + (seen.empty() ? "none" : seen) + ")");
  }
  if (impl->device.open(uri.empty() ? openni::ANY_DEVICE : uri.c_str()) != openni::STATUS_OK)
    return fail(who + ": cannot open device " + (uri.empty() ? std::string("(any)") : uri) + ": " + extended_error());
  impl->opened = true;

  auto make_stream = [&](openni::VideoStream& vs, openni::SensorType type, openni::PixelFormat format,
                         const char* what) -> Result<> {
    if (vs.create(impl->device, type) != openni::STATUS_OK) return fail(who + ": no " + what + " stream: " + extended_error());
    openni::VideoMode mode;
    mode.setResolution(s_.model.intrinsics.width, s_.model.intrinsics.height);
    mode.setFps(s_.fps);
    mode.setPixelFormat(format);
    if (vs.setVideoMode(mode) != openni::STATUS_OK)
      return fail(who + ": " + what + " mode " + std::to_string(s_.model.intrinsics.width) + "x" +
                  std::to_string(s_.model.intrinsics.height) + " @ " + std::to_string(s_.fps) +
                  " fps not supported: " + extended_error());
    vs.setMirroringEnabled(false);
    return {};
  };
  PALVOL_CHECK(make_stream(impl->depth, openni::SENSOR_DEPTH, openni::PIXEL_FORMAT_DEPTH_1_MM, "depth"));
  if (s_.model.has_color) {
    PALVOL_CHECK(make_stream(impl->color, openni::SENSOR_COLOR, openni::PIXEL_FORMAT_RGB888, "color"));
    if (!impl->device.isImageRegistrationModeSupported(openni::IMAGE_REGISTRATION_DEPTH_TO_COLOR) ||
        impl->device.setImageRegistrationMode(openni::IMAGE_REGISTRATION_DEPTH_TO_COLOR) != openni::STATUS_OK)
      return fail(who + ": depth-to-colour registration not available: " + extended_error());
    impl->device.setDepthColorSyncEnabled(true);
  }
  if (impl->depth.start() != openni::STATUS_OK) return fail(who + ": depth stream does not start: " + extended_error());
  if (s_.model.has_color && impl->color.start() != openni::STATUS_OK)
    return fail(who + ": colour stream does not start: " + extended_error());
  undo.p = nullptr;
  impl_ = std::move(impl);
  log(LogCategory::Camera, LogLevel::Info, "%s: streaming %dx%d @ %d fps from OpenNI2%s", s_.model.name.c_str(),
      s_.model.intrinsics.width, s_.model.intrinsics.height, s_.fps, s_.model.has_color ? " with registered colour" : "");
  return {};
}

void OpenNi2Camera::stop() {
  if (!impl_) return;
  impl_->depth_frame.release();
  impl_->color_frame.release();
  impl_->depth.stop();
  impl_->color.stop();
  impl_->depth.destroy();
  impl_->color.destroy();
  impl_->device.close();
  impl_.reset();
  release_openni();
}

CameraStatus OpenNi2Camera::grab(FrameBuffer& out, std::chrono::milliseconds timeout) {
  if (!impl_) return CameraStatus::Error;
  const int w = s_.model.intrinsics.width, h = s_.model.intrinsics.height;
  const std::size_t n = static_cast<std::size_t>(w) * h;
  if (out.width != w || out.height != h || out.depth.size() != n || (s_.model.has_color && out.color.size() != n))
    return CameraStatus::Error;
  const std::int64_t deadline = monotonic_ns() + std::chrono::nanoseconds(timeout).count();
  auto wait_for = [&](openni::VideoStream& vs) {
    openni::VideoStream* streams[] = {&vs};
    int ready = -1;
    const std::int64_t left_ms = std::max<std::int64_t>(0, (deadline - monotonic_ns()) / 1'000'000);
    return openni::OpenNI::waitForAnyStream(streams, 1, &ready, static_cast<int>(left_ms));
  };
  openni::Status st = wait_for(impl_->depth);
  if (st == openni::STATUS_TIME_OUT) {
    timeouts_.fetch_add(1, std::memory_order_relaxed);
    return CameraStatus::Timeout;
  }
  if (st != openni::STATUS_OK || impl_->depth.readFrame(&impl_->depth_frame) != openni::STATUS_OK) {
    errors_.fetch_add(1, std::memory_order_relaxed);
    return CameraStatus::Error;
  }
  const openni::VideoFrameRef& df = impl_->depth_frame;
  if (df.getWidth() != w || df.getHeight() != h) {
    errors_.fetch_add(1, std::memory_order_relaxed);
    return CameraStatus::Error;
  }
  const auto* src = static_cast<const std::uint8_t*>(df.getData());
  for (int y = 0; y < h; ++y)
    std::memcpy(out.depth.data() + static_cast<std::size_t>(y) * w, src + static_cast<std::ptrdiff_t>(y) * df.getStrideInBytes(),
                static_cast<std::size_t>(w) * sizeof(std::uint16_t));
  if (s_.model.has_color) {
    st = wait_for(impl_->color);
    if (st != openni::STATUS_OK || impl_->color.readFrame(&impl_->color_frame) != openni::STATUS_OK ||
        impl_->color_frame.getWidth() != w || impl_->color_frame.getHeight() != h) {
      timeouts_.fetch_add(1, std::memory_order_relaxed);  // depth without its colour: not a frame
      return CameraStatus::Timeout;
    }
    const auto* c = static_cast<const std::uint8_t*>(impl_->color_frame.getData());
    static_assert(sizeof(Rgb8) == 3);
    for (int y = 0; y < h; ++y)
      std::memcpy(out.color.data() + static_cast<std::size_t>(y) * w,
                  c + static_cast<std::ptrdiff_t>(y) * impl_->color_frame.getStrideInBytes(), static_cast<std::size_t>(w) * 3);
  }
  // OpenNI stamps frames in µs of the device's clock.
  const auto device_ns = static_cast<std::int64_t>(df.getTimestamp()) * 1000;
  out.timestamp_ns = impl_->mapper.map(device_ns, monotonic_ns());
  frames_.fetch_add(1, std::memory_order_relaxed);
  return CameraStatus::Ok;
}

CameraHealth OpenNi2Camera::health() const {
  CameraHealth h;
  h.frames = frames_.load(std::memory_order_relaxed);
  h.timeouts = timeouts_.load(std::memory_order_relaxed);
  h.errors = errors_.load(std::memory_order_relaxed);
  return h;
}

std::unique_ptr<DepthCamera> make_openni2_camera(OpenNi2Settings settings) {
  return std::make_unique<OpenNi2Camera>(std::move(settings));
}

}  // namespace palvol::openni2
