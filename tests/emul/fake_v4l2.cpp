// Fake V4L2 capture devices at the libc boundary (tests/emul/fake_v4l2.h). The descriptor a fake
// node's open() returns is a real eventfd, so poll() on it really waits; its counter is kept equal
// to the number of filled buffers waiting to be dequeued. Buffer memory is a memfd per REQBUFS:
// the application's mmap() is a real mapping of it, so it survives the device like a kernel
// mapping does. The semantics follow videobuf2 (the kernel's capture queue):
//   - QBUF moves a dequeued buffer to the queued list; a frame fills the oldest queued buffer and
//     moves it to the done list; DQBUF takes the oldest done buffer (EAGAIN when none and the
//     descriptor is non-blocking, EINVAL when not streaming).
//   - poll: POLLERR when not streaming, POLLIN | POLLRDNORM when a buffer is done.
//   - the first descriptor to REQBUFS owns the queue (others: EBUSY); S_FMT while buffers exist
//     and REQBUFS while streaming or while buffers are mapped: EBUSY.
//   - after unplug every call answers ENODEV, poll POLLERR | POLLHUP; close and munmap work.
// The interposed calls allocate nothing (fixed tables), so a test can count the allocations of
// the code under test.

#include "fake_v4l2.h"

#include <dlfcn.h>
#include <fcntl.h>
#include <linux/videodev2.h>
#include <poll.h>
#include <sys/eventfd.h>
#include <sys/ioctl.h>
#include <sys/mman.h>
#include <time.h>
#include <unistd.h>

#include <atomic>
#include <cerrno>
#include <cstdarg>
#include <cstdint>
#include <cstdio>
#include <cstring>
#include <mutex>

namespace {

using open_fn = int (*)(const char*, int, ...);
using openat_fn = int (*)(int, const char*, int, ...);
using close_fn = int (*)(int);
using ioctl_fn = int (*)(int, unsigned long, ...);
using mmap_fn = void* (*)(void*, size_t, int, int, int, off_t);
using munmap_fn = int (*)(void*, size_t);
using poll_fn = int (*)(pollfd*, nfds_t, int);

struct Real {
  open_fn open = nullptr, open64 = nullptr;
  openat_fn openat = nullptr, openat64 = nullptr;
  close_fn close = nullptr;
  ioctl_fn ioctl = nullptr;
  mmap_fn mmap = nullptr, mmap64 = nullptr;
  munmap_fn munmap = nullptr;
  poll_fn poll = nullptr;
};
Real g_real;
std::atomic<bool> g_real_ready{false};

template <typename F>
F next_symbol(const char* name) {
  return reinterpret_cast<F>(dlsym(RTLD_NEXT, name));
}

// Lazily too: other libraries' constructors may open files before ours runs.
void init_real() {
  if (g_real_ready.load(std::memory_order_acquire)) return;
  g_real.open = next_symbol<open_fn>("open");
  g_real.open64 = next_symbol<open_fn>("open64");
  g_real.openat = next_symbol<openat_fn>("openat");
  g_real.openat64 = next_symbol<openat_fn>("openat64");
  g_real.close = next_symbol<close_fn>("close");
  g_real.ioctl = next_symbol<ioctl_fn>("ioctl");
  g_real.mmap = next_symbol<mmap_fn>("mmap");
  g_real.mmap64 = next_symbol<mmap_fn>("mmap64");
  g_real.munmap = next_symbol<munmap_fn>("munmap");
  g_real.poll = next_symbol<poll_fn>("poll");
  if (g_real.open64 == nullptr) g_real.open64 = g_real.open;
  if (g_real.openat64 == nullptr) g_real.openat64 = g_real.openat;
  if (g_real.mmap64 == nullptr) g_real.mmap64 = g_real.mmap;
  g_real_ready.store(true, std::memory_order_release);
}
__attribute__((constructor)) void fake_v4l2_init() { init_real(); }

constexpr int kMaxDevices = 8;
constexpr int kMaxHandles = 32;
constexpr int kMaxFormats = 16;
constexpr std::uint32_t kMaxBuffers = 32;
constexpr int kMaxMaps = 64;

enum class BufState : std::uint8_t { Dequeued, Queued, Done };

struct Buffer {
  BufState state = BufState::Dequeued;
  std::uint32_t bytesused = 0;
  std::uint32_t flags = 0;
  timeval timestamp{};
  std::uint32_t sequence = 0;
};

struct Ring {
  std::uint32_t items[kMaxBuffers]{};
  std::uint32_t head = 0, count = 0;
  void push(std::uint32_t v) { items[(head + count++) % kMaxBuffers] = v; }
  std::uint32_t pop() {
    const std::uint32_t v = items[head];
    head = (head + 1) % kMaxBuffers;
    --count;
    return v;
  }
  void clear() { head = count = 0; }
};

struct Device {
  bool used = false, present = false;
  std::uint32_t generation = 0;
  char path[128]{};
  std::uint32_t formats[kMaxFormats]{};
  int format_count = 0;
  std::uint32_t width = 0, height = 0, bytesperline = 0;
  bool monotonic = true;
  std::uint32_t capabilities = 0, device_caps = 0;
  std::uint32_t pixelformat = 0;
  std::uint32_t parm_num = 1, parm_den = 30;
  fake_v4l2_stats stats{};
  // The queue (one owner descriptor).
  int owner_fd = -1;
  std::uint32_t buffer_count = 0;
  int memfd = -1;
  std::uint8_t* view = nullptr;
  std::size_t slot = 0, view_len = 0;
  Buffer buffers[kMaxBuffers]{};
  Ring queued, done;
  bool streaming = false;
  std::uint32_t sequence = 0;
  bool corrupt_next = false;
  std::uint32_t short_next = 0;  // the next frame's bytesused when not 0

  [[nodiscard]] std::uint32_t sizeimage() const { return bytesperline * height; }
};

struct Handle {
  int fd = -1;
  int device = -1;
  std::uint32_t generation = 0;
  bool nonblock = false;
};

struct Map {
  void* addr = nullptr;
  std::size_t len = 0;
  int device = -1;
  std::uint32_t generation = 0;
};

std::mutex g_mutex;
Device g_devices[kMaxDevices];
Handle g_handles[kMaxHandles];
Map g_maps[kMaxMaps];

Device* device_by_path(const char* path) {
  if (path == nullptr) return nullptr;
  for (Device& d : g_devices)
    if (d.used && std::strcmp(d.path, path) == 0) return &d;
  return nullptr;
}

Handle* handle_of(int fd) {
  if (fd < 0) return nullptr;
  for (Handle& h : g_handles)
    if (h.fd == fd) return &h;
  return nullptr;
}

bool alive(const Handle& h) {
  const Device& d = g_devices[h.device];
  return d.used && d.present && d.generation == h.generation;
}

void signal_fd(int fd) {
  const std::uint64_t one = 1;
  [[maybe_unused]] const ssize_t w = ::write(fd, &one, sizeof one);
}

void drain_fd(int fd) {
  std::uint64_t v = 0;
  while (::read(fd, &v, sizeof v) == static_cast<ssize_t>(sizeof v)) {}
}

void free_queue(Device& d) {
  if (d.owner_fd >= 0) drain_fd(d.owner_fd);
  if (d.view != nullptr) g_real.munmap(d.view, d.view_len);
  if (d.memfd >= 0) g_real.close(d.memfd);
  d.view = nullptr;
  d.view_len = d.slot = 0;
  d.memfd = -1;
  d.buffer_count = 0;
  d.owner_fd = -1;
  d.streaming = false;
  d.queued.clear();
  d.done.clear();
  d.stats.buffers = 0;
}

void stop_stream(Device& d) {
  d.streaming = false;
  for (std::uint32_t i = 0; i < d.buffer_count; ++i) d.buffers[i].state = BufState::Dequeued;
  d.queued.clear();
  d.done.clear();
  if (d.owner_fd >= 0) drain_fd(d.owner_fd);
}

int fail(int err) {
  errno = err;
  return -1;
}

void fill_buffer(const Device& d, std::uint32_t index, v4l2_buffer* b) {
  const Buffer& buf = d.buffers[index];
  b->index = index;
  b->type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
  b->bytesused = buf.bytesused;
  b->flags = buf.flags | (d.monotonic ? V4L2_BUF_FLAG_TIMESTAMP_MONOTONIC : V4L2_BUF_FLAG_TIMESTAMP_UNKNOWN);
  if (buf.state == BufState::Queued) b->flags |= V4L2_BUF_FLAG_QUEUED;
  if (buf.state == BufState::Done) b->flags |= V4L2_BUF_FLAG_DONE;
  b->field = V4L2_FIELD_NONE;
  b->timestamp = buf.timestamp;
  b->sequence = buf.sequence;
  b->memory = V4L2_MEMORY_MMAP;
  b->m.offset = static_cast<std::uint32_t>(index * d.slot);
  b->length = d.sizeimage();
}

// Mappings of the current device instance (those of a vanished one do not hold its queue).
bool mapped_now(int device) {
  for (const Map& m : g_maps)
    if (m.addr != nullptr && m.device == device && m.generation == g_devices[device].generation) return true;
  return false;
}

bool offered(const Device& d, std::uint32_t code) {
  for (int i = 0; i < d.format_count; ++i)
    if (d.formats[i] == code) return true;
  return false;
}

// The V4L2 ioctls, on a live handle, with g_mutex held (DQBUF may release it to block).
int device_ioctl(std::unique_lock<std::mutex>& lock, Handle& h, unsigned long request, void* arg) {
  Device& d = g_devices[h.device];
  const bool owner = d.owner_fd == h.fd;
  switch (request) {
    case VIDIOC_QUERYCAP: {
      auto* cap = static_cast<v4l2_capability*>(arg);
      std::memset(cap, 0, sizeof *cap);
      std::snprintf(reinterpret_cast<char*>(cap->driver), sizeof cap->driver, "fake_v4l2");
      std::snprintf(reinterpret_cast<char*>(cap->card), sizeof cap->card, "Fake depth camera");
      std::snprintf(reinterpret_cast<char*>(cap->bus_info), sizeof cap->bus_info, "usb-fake-%d", h.device);
      cap->version = 0x060100;
      cap->capabilities = d.capabilities;
      cap->device_caps = d.device_caps;
      return 0;
    }
    case VIDIOC_ENUM_FMT: {
      auto* desc = static_cast<v4l2_fmtdesc*>(arg);
      if (desc->type != V4L2_BUF_TYPE_VIDEO_CAPTURE || desc->index >= static_cast<std::uint32_t>(d.format_count))
        return fail(EINVAL);
      const std::uint32_t index = desc->index;
      std::memset(desc, 0, sizeof *desc);
      desc->index = index;
      desc->type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
      desc->pixelformat = d.formats[index];
      std::snprintf(reinterpret_cast<char*>(desc->description), sizeof desc->description, "format %u", index);
      return 0;
    }
    case VIDIOC_G_FMT:
    case VIDIOC_S_FMT: {
      auto* fmt = static_cast<v4l2_format*>(arg);
      if (fmt->type != V4L2_BUF_TYPE_VIDEO_CAPTURE) return fail(EINVAL);
      if (request == VIDIOC_S_FMT) {
        if (d.buffer_count > 0) return fail(EBUSY);
        d.stats.s_fmt_width = fmt->fmt.pix.width;
        d.stats.s_fmt_height = fmt->fmt.pix.height;
        d.stats.s_fmt_pixelformat = fmt->fmt.pix.pixelformat;
        // Like a driver: what it cannot do is adjusted, not refused.
        d.pixelformat = offered(d, fmt->fmt.pix.pixelformat) ? fmt->fmt.pix.pixelformat : d.formats[0];
      }
      std::memset(&fmt->fmt.pix, 0, sizeof fmt->fmt.pix);
      fmt->fmt.pix.width = d.width;
      fmt->fmt.pix.height = d.height;
      fmt->fmt.pix.pixelformat = d.pixelformat;
      fmt->fmt.pix.field = V4L2_FIELD_NONE;
      fmt->fmt.pix.bytesperline = d.bytesperline;
      fmt->fmt.pix.sizeimage = d.sizeimage();
      return 0;
    }
    case VIDIOC_G_PARM:
    case VIDIOC_S_PARM: {
      auto* parm = static_cast<v4l2_streamparm*>(arg);
      if (parm->type != V4L2_BUF_TYPE_VIDEO_CAPTURE) return fail(EINVAL);
      if (request == VIDIOC_S_PARM) {
        d.stats.parm_numerator = parm->parm.capture.timeperframe.numerator;
        d.stats.parm_denominator = parm->parm.capture.timeperframe.denominator;
        if (parm->parm.capture.timeperframe.numerator != 0 && parm->parm.capture.timeperframe.denominator != 0) {
          d.parm_num = parm->parm.capture.timeperframe.numerator;
          d.parm_den = parm->parm.capture.timeperframe.denominator;
        }
      }
      std::memset(&parm->parm, 0, sizeof parm->parm);
      parm->parm.capture.capability = V4L2_CAP_TIMEPERFRAME;
      parm->parm.capture.timeperframe = {d.parm_num, d.parm_den};
      return 0;
    }
    case VIDIOC_REQBUFS: {
      auto* req = static_cast<v4l2_requestbuffers*>(arg);
      if (req->type != V4L2_BUF_TYPE_VIDEO_CAPTURE || req->memory != V4L2_MEMORY_MMAP) return fail(EINVAL);
      if (d.owner_fd >= 0 && !owner) return fail(EBUSY);
      if (d.streaming) return fail(EBUSY);
      if (mapped_now(h.device)) return fail(EBUSY);
      d.stats.reqbufs_count = req->count;
      free_queue(d);
      if (req->count == 0) return 0;
      const std::uint32_t n = req->count < kMaxBuffers ? req->count : kMaxBuffers;
      const auto page = static_cast<std::size_t>(sysconf(_SC_PAGESIZE));
      d.slot = (d.sizeimage() + page - 1) / page * page;
      d.view_len = d.slot * n;
      d.memfd = memfd_create("fake_v4l2", MFD_CLOEXEC);
      if (d.memfd < 0) return fail(ENOMEM);
      if (ftruncate(d.memfd, static_cast<off_t>(d.view_len)) != 0) {
        free_queue(d);
        return fail(ENOMEM);
      }
      void* view = g_real.mmap(nullptr, d.view_len, PROT_READ | PROT_WRITE, MAP_SHARED, d.memfd, 0);
      if (view == MAP_FAILED) {
        d.view = nullptr;
        free_queue(d);
        return fail(ENOMEM);
      }
      d.view = static_cast<std::uint8_t*>(view);
      for (std::uint32_t i = 0; i < n; ++i) d.buffers[i] = Buffer{};
      d.buffer_count = n;
      d.owner_fd = h.fd;
      d.stats.buffers = n;
      req->count = n;
      return 0;
    }
    case VIDIOC_QUERYBUF: {
      auto* b = static_cast<v4l2_buffer*>(arg);
      if (!owner) return fail(EBUSY);
      if (b->type != V4L2_BUF_TYPE_VIDEO_CAPTURE || b->index >= d.buffer_count) return fail(EINVAL);
      fill_buffer(d, b->index, b);
      return 0;
    }
    case VIDIOC_QBUF: {
      auto* b = static_cast<v4l2_buffer*>(arg);
      if (!owner) return fail(EBUSY);
      if (b->type != V4L2_BUF_TYPE_VIDEO_CAPTURE || b->memory != V4L2_MEMORY_MMAP || b->index >= d.buffer_count ||
          d.buffers[b->index].state != BufState::Dequeued)
        return fail(EINVAL);
      d.buffers[b->index].state = BufState::Queued;
      d.queued.push(b->index);
      fill_buffer(d, b->index, b);
      return 0;
    }
    case VIDIOC_DQBUF: {
      auto* b = static_cast<v4l2_buffer*>(arg);
      if (!owner) return fail(EBUSY);
      if (b->type != V4L2_BUF_TYPE_VIDEO_CAPTURE || b->memory != V4L2_MEMORY_MMAP) return fail(EINVAL);
      while (d.done.count == 0) {
        if (!d.streaming) return fail(EINVAL);
        if (h.nonblock) return fail(EAGAIN);
        const int fd = h.fd;
        lock.unlock();
        pollfd p{fd, POLLIN, 0};
        g_real.poll(&p, 1, -1);
        lock.lock();
        Handle* again = handle_of(fd);
        if (again == nullptr || !alive(*again)) return fail(ENODEV);
      }
      const std::uint32_t index = d.done.pop();
      d.buffers[index].state = BufState::Dequeued;
      std::uint64_t v = 0;
      [[maybe_unused]] const ssize_t r = ::read(h.fd, &v, sizeof v);  // one done buffer fewer
      fill_buffer(d, index, b);
      return 0;
    }
    case VIDIOC_STREAMON:
    case VIDIOC_STREAMOFF: {
      const int type = *static_cast<int*>(arg);
      if (type != V4L2_BUF_TYPE_VIDEO_CAPTURE) return fail(EINVAL);
      if (d.owner_fd >= 0 && !owner) return fail(EBUSY);
      if (request == VIDIOC_STREAMON) {
        if (d.buffer_count == 0) return fail(EINVAL);
        if (!d.streaming) ++d.stats.streamons;
        d.streaming = true;
      } else {
        stop_stream(d);
      }
      return 0;
    }
    default: return fail(ENOTTY);
  }
}

int open_device_node(const char* path, int flags, bool* handled) {
  std::lock_guard lock(g_mutex);
  Device* d = device_by_path(path);
  *handled = d != nullptr;
  if (d == nullptr) return -1;
  if (!d->present) return fail(ENOENT);
  Handle* slot = nullptr;
  for (Handle& h : g_handles)
    if (h.fd < 0) {
      slot = &h;
      break;
    }
  if (slot == nullptr) return fail(EMFILE);
  const int fd = eventfd(0, EFD_CLOEXEC | EFD_NONBLOCK | EFD_SEMAPHORE);
  if (fd < 0) return -1;
  slot->fd = fd;
  slot->device = static_cast<int>(d - g_devices);
  slot->generation = d->generation;
  slot->nonblock = (flags & O_NONBLOCK) != 0;
  ++d->stats.opens;
  ++d->stats.open_handles;
  return fd;
}

bool needs_mode(int flags) { return (flags & O_CREAT) != 0 || (flags & O_TMPFILE) == O_TMPFILE; }

// poll readiness of a fake descriptor from the device's state.
short fake_revents(const Handle& h, short events) {
  if (!alive(h)) return POLLERR | POLLHUP;
  const Device& d = g_devices[h.device];
  if (d.owner_fd != h.fd || !d.streaming) return POLLERR;
  if (d.done.count > 0) return static_cast<short>(events & (POLLIN | POLLRDNORM));
  return 0;
}

std::int64_t now_ms() {
  timespec ts{};
  clock_gettime(CLOCK_MONOTONIC, &ts);
  return static_cast<std::int64_t>(ts.tv_sec) * 1000 + ts.tv_nsec / 1'000'000;
}

void* map_buffer(void* addr, size_t len, int prot, int flags, int fd, off_t off, bool* handled) {
  std::lock_guard lock(g_mutex);
  Handle* h = handle_of(fd);
  *handled = h != nullptr;
  if (h == nullptr) return MAP_FAILED;
  if (!alive(*h)) {
    errno = ENODEV;
    return MAP_FAILED;
  }
  Device& d = g_devices[h->device];
  const auto offset = static_cast<std::size_t>(off);
  if (d.owner_fd != h->fd || d.buffer_count == 0 || (flags & MAP_SHARED) == 0 || d.slot == 0 || offset % d.slot != 0 ||
      offset / d.slot >= d.buffer_count || len == 0 || len > d.slot) {
    errno = EINVAL;
    return MAP_FAILED;
  }
  Map* slot = nullptr;
  for (Map& m : g_maps)
    if (m.addr == nullptr) {
      slot = &m;
      break;
    }
  if (slot == nullptr) {
    errno = ENOMEM;
    return MAP_FAILED;
  }
  void* p = g_real.mmap(addr, len, prot, flags, d.memfd, off);
  if (p == MAP_FAILED) return p;
  *slot = {p, len, h->device, d.generation};
  ++d.stats.mapped;
  return p;
}

}  // namespace

// ---------------------------------------------------------------------------------------------
// The interposed libc calls.

extern "C" {

int open(const char* path, int flags, ...) {
  init_real();
  mode_t mode = 0;
  if (needs_mode(flags)) {
    va_list args;
    va_start(args, flags);
    mode = static_cast<mode_t>(va_arg(args, int));
    va_end(args);
  }
  bool handled = false;
  const int fd = open_device_node(path, flags, &handled);
  if (handled) return fd;
  return g_real.open(path, flags, mode);
}

int open64(const char* path, int flags, ...) {
  init_real();
  mode_t mode = 0;
  if (needs_mode(flags)) {
    va_list args;
    va_start(args, flags);
    mode = static_cast<mode_t>(va_arg(args, int));
    va_end(args);
  }
  bool handled = false;
  const int fd = open_device_node(path, flags, &handled);
  if (handled) return fd;
  return g_real.open64(path, flags, mode);
}

int openat(int dirfd, const char* path, int flags, ...) {
  init_real();
  mode_t mode = 0;
  if (needs_mode(flags)) {
    va_list args;
    va_start(args, flags);
    mode = static_cast<mode_t>(va_arg(args, int));
    va_end(args);
  }
  if (path[0] == '/') {
    bool handled = false;
    const int fd = open_device_node(path, flags, &handled);
    if (handled) return fd;
  }
  return g_real.openat(dirfd, path, flags, mode);
}

int openat64(int dirfd, const char* path, int flags, ...) {
  init_real();
  mode_t mode = 0;
  if (needs_mode(flags)) {
    va_list args;
    va_start(args, flags);
    mode = static_cast<mode_t>(va_arg(args, int));
    va_end(args);
  }
  if (path[0] == '/') {
    bool handled = false;
    const int fd = open_device_node(path, flags, &handled);
    if (handled) return fd;
  }
  return g_real.openat64(dirfd, path, flags, mode);
}

int close(int fd) {
  init_real();
  {
    std::lock_guard lock(g_mutex);
    if (Handle* h = handle_of(fd)) {
      Device& d = g_devices[h->device];
      if (d.owner_fd == fd) free_queue(d);
      if (d.stats.open_handles > 0) --d.stats.open_handles;
      *h = Handle{};
    }
  }
  return g_real.close(fd);
}

int ioctl(int fd, unsigned long request, ...) noexcept {
  init_real();
  va_list args;
  va_start(args, request);
  void* arg = va_arg(args, void*);
  va_end(args);
  std::unique_lock lock(g_mutex);
  Handle* h = handle_of(fd);
  if (h == nullptr) {
    lock.unlock();
    return g_real.ioctl(fd, request, arg);
  }
  if (!alive(*h)) return fail(ENODEV);
  return device_ioctl(lock, *h, request, arg);
}

void* mmap(void* addr, size_t len, int prot, int flags, int fd, off_t off) noexcept {
  init_real();
  bool handled = false;
  void* p = map_buffer(addr, len, prot, flags, fd, off, &handled);
  return handled ? p : g_real.mmap(addr, len, prot, flags, fd, off);
}

void* mmap64(void* addr, size_t len, int prot, int flags, int fd, off64_t off) noexcept {
  init_real();
  bool handled = false;
  void* p = map_buffer(addr, len, prot, flags, fd, static_cast<off_t>(off), &handled);
  return handled ? p : g_real.mmap64(addr, len, prot, flags, fd, static_cast<off_t>(off));
}

int munmap(void* addr, size_t len) noexcept {
  init_real();
  {
    std::lock_guard lock(g_mutex);
    for (Map& m : g_maps)
      if (m.addr != nullptr && m.addr == addr) {
        Device& d = g_devices[m.device];
        if (d.stats.mapped > 0) --d.stats.mapped;
        m = Map{};
        break;
      }
  }
  return g_real.munmap(addr, len);
}

int poll(pollfd* fds, nfds_t nfds, int timeout) {
  init_real();
  bool any_fake = false;
  {
    std::lock_guard lock(g_mutex);
    for (nfds_t i = 0; i < nfds && !any_fake; ++i) any_fake = handle_of(fds[i].fd) != nullptr;
  }
  if (!any_fake) return g_real.poll(fds, nfds, timeout);
  const std::int64_t deadline = timeout < 0 ? -1 : now_ms() + timeout;
  for (;;) {
    bool ready_now = false;
    {
      std::lock_guard lock(g_mutex);
      for (nfds_t i = 0; i < nfds; ++i)
        if (const Handle* h = handle_of(fds[i].fd)) ready_now = ready_now || fake_revents(*h, fds[i].events) != 0;
    }
    int wait = 0;
    if (!ready_now) wait = deadline < 0 ? -1 : static_cast<int>(deadline - now_ms() > 0 ? deadline - now_ms() : 0);
    // The eventfd behind a fake descriptor wakes this when a frame arrives or the device goes.
    const int r = g_real.poll(fds, nfds, wait);
    if (r < 0) return r;
    int count = 0;
    {
      std::lock_guard lock(g_mutex);
      for (nfds_t i = 0; i < nfds; ++i) {
        if (const Handle* h = handle_of(fds[i].fd)) fds[i].revents = fake_revents(*h, fds[i].events);
        if (fds[i].revents != 0) ++count;
      }
    }
    if (count > 0 || (deadline >= 0 && now_ms() >= deadline)) return count;
  }
}

// _FORTIFY_SOURCE turns some poll() calls into this.
int __poll_chk(pollfd* fds, nfds_t nfds, int timeout, size_t) { return poll(fds, nfds, timeout); }

// ---------------------------------------------------------------------------------------------
// The control API.

int fake_v4l2_add_device(const fake_v4l2_device_config* c) {
  init_real();
  std::lock_guard lock(g_mutex);
  if (c == nullptr || c->path == nullptr || std::strlen(c->path) >= sizeof Device::path || c->format_count < 1 ||
      c->format_count > kMaxFormats || c->width == 0 || c->height == 0 || device_by_path(c->path) != nullptr)
    return -1;
  for (Device& d : g_devices) {
    if (d.used) continue;
    const std::uint32_t generation = d.generation + 1;
    d = Device{};
    d.used = d.present = true;
    d.generation = generation;
    std::snprintf(d.path, sizeof d.path, "%s", c->path);
    for (int i = 0; i < c->format_count; ++i) d.formats[i] = c->formats[i];
    d.format_count = c->format_count;
    d.width = c->width;
    d.height = c->height;
    d.bytesperline = c->bytesperline != 0 ? c->bytesperline : c->width * 2;
    d.monotonic = c->monotonic_timestamps != 0;
    d.capabilities =
        c->capabilities != 0 ? c->capabilities : (V4L2_CAP_VIDEO_CAPTURE | V4L2_CAP_STREAMING | V4L2_CAP_DEVICE_CAPS);
    d.device_caps = c->capabilities != 0 ? c->device_caps : (V4L2_CAP_VIDEO_CAPTURE | V4L2_CAP_STREAMING);
    d.pixelformat = d.formats[0];
    return 0;
  }
  return -1;
}

void fake_v4l2_clear(void) {
  std::lock_guard lock(g_mutex);
  for (Device& d : g_devices) {
    if (!d.used) continue;
    free_queue(d);
    d.used = d.present = false;
    ++d.generation;
  }
  for (const Handle& h : g_handles)
    if (h.fd >= 0) signal_fd(h.fd);
}

int fake_v4l2_push_frame(const char* path, const std::uint16_t* pixels, std::int64_t timestamp_ns) {
  std::lock_guard lock(g_mutex);
  Device* d = device_by_path(path);
  if (d == nullptr || !d->present || !d->streaming || pixels == nullptr) return -1;
  if (d->queued.count == 0) {
    ++d->stats.dropped;
    return 0;
  }
  const std::uint32_t index = d->queued.pop();
  std::uint8_t* dst = d->view + index * d->slot;
  const std::size_t row = static_cast<std::size_t>(d->width) * 2;
  for (std::uint32_t y = 0; y < d->height; ++y) {
    std::memcpy(dst + static_cast<std::size_t>(y) * d->bytesperline, pixels + static_cast<std::size_t>(y) * d->width, row);
    std::memset(dst + static_cast<std::size_t>(y) * d->bytesperline + row, 0xA5, d->bytesperline - row);
  }
  Buffer& b = d->buffers[index];
  b.state = BufState::Done;
  b.bytesused = d->short_next != 0 ? d->short_next : d->sizeimage();
  b.flags = d->corrupt_next ? V4L2_BUF_FLAG_ERROR : 0;
  d->corrupt_next = false;
  d->short_next = 0;
  b.timestamp.tv_sec = static_cast<time_t>(timestamp_ns / 1'000'000'000);
  b.timestamp.tv_usec = static_cast<suseconds_t>((timestamp_ns % 1'000'000'000) / 1000);
  b.sequence = d->sequence++;
  d->done.push(index);
  signal_fd(d->owner_fd);
  return 1;
}

int fake_v4l2_corrupt_next(const char* path) {
  std::lock_guard lock(g_mutex);
  Device* d = device_by_path(path);
  if (d == nullptr) return -1;
  d->corrupt_next = true;
  return 0;
}

int fake_v4l2_short_next(const char* path, std::uint32_t bytesused) {
  std::lock_guard lock(g_mutex);
  Device* d = device_by_path(path);
  if (d == nullptr) return -1;
  d->short_next = bytesused;
  return 0;
}

int fake_v4l2_unplug(const char* path) {
  std::lock_guard lock(g_mutex);
  Device* d = device_by_path(path);
  if (d == nullptr || !d->present) return -1;
  d->present = false;
  const int index = static_cast<int>(d - g_devices);
  for (const Handle& h : g_handles)
    if (h.fd >= 0 && h.device == index) signal_fd(h.fd);  // wakes a poll() waiting on it
  return 0;
}

int fake_v4l2_replug(const char* path, const char* new_path) {
  std::lock_guard lock(g_mutex);
  Device* d = device_by_path(path);
  if (d == nullptr || d->present) return -1;
  if (new_path != nullptr) {
    if (std::strlen(new_path) >= sizeof d->path || (std::strcmp(new_path, path) != 0 && device_by_path(new_path) != nullptr))
      return -1;
    std::snprintf(d->path, sizeof d->path, "%s", new_path);
  }
  // A new device instance: descriptors on the old one stay dead; its queue is gone.
  free_queue(*d);
  ++d->generation;
  d->present = true;
  d->pixelformat = d->formats[0];
  return 0;
}

int fake_v4l2_get_stats(const char* path, fake_v4l2_stats* out) {
  std::lock_guard lock(g_mutex);
  const Device* d = device_by_path(path);
  if (d == nullptr || out == nullptr) return -1;
  *out = d->stats;
  out->present = d->present ? 1 : 0;
  out->streaming = d->present && d->streaming ? 1 : 0;
  out->queued = static_cast<int>(d->queued.count);
  out->done = static_cast<int>(d->done.count);
  return 0;
}

}  // extern "C"
