// Storage and clock faults for a process under LD_PRELOAD (tests/integration/faults.py): a full
// disk or a read-only file system at the write/pwrite/fsync/fdatasync boundary, and a stepped wall
// clock. Switched at run time by a control file, read again on every interposed call, so a test
// turns a fault on and off while the process runs:
//   PALVOL_FAULT_CONTROL=FILE   whitespace-separated settings, absent or empty = no fault:
//     write=ENOSPC|EROFS|EIO    write, pwrite, writev fail with that errno
//     fsync=ENOSPC|EROFS|EIO    fsync, fdatasync fail with that errno (after the write went through)
//     realtime_offset_s=N       CLOCK_REALTIME (clock_gettime, gettimeofday, time) shifted by N s
//   PALVOL_FAULT_PREFIX=DIR     only descriptors of files under DIR fail (not stderr, not sockets)
// Every other call, and CLOCK_MONOTONIC, goes to libc unchanged.

#include <dlfcn.h>
#include <fcntl.h>
#include <sys/time.h>
#include <sys/uio.h>
#include <time.h>
#include <unistd.h>

#include <cerrno>
#include <cstdio>
#include <cstdlib>
#include <cstring>

namespace {

struct Control {
  int write_errno = 0;
  int fsync_errno = 0;
  long long realtime_offset_s = 0;
};

int errno_named(const char* v) {
  if (std::strncmp(v, "ENOSPC", 6) == 0) return ENOSPC;
  if (std::strncmp(v, "EROFS", 5) == 0) return EROFS;
  if (std::strncmp(v, "EIO", 3) == 0) return EIO;
  return 0;
}

// Reads the control file with raw system calls (open, read, close are not interposed).
Control control() {
  Control c;
  const char* path = std::getenv("PALVOL_FAULT_CONTROL");
  if (path == nullptr) return c;
  const int fd = ::open(path, O_RDONLY | O_CLOEXEC);
  if (fd < 0) return c;
  char text[256] = {};
  const ssize_t n = ::read(fd, text, sizeof text - 1);
  ::close(fd);
  if (n <= 0) return c;
  char* save = nullptr;
  for (char* tok = strtok_r(text, " \t\n", &save); tok != nullptr; tok = strtok_r(nullptr, " \t\n", &save)) {
    if (std::strncmp(tok, "write=", 6) == 0) c.write_errno = errno_named(tok + 6);
    if (std::strncmp(tok, "fsync=", 6) == 0) c.fsync_errno = errno_named(tok + 6);
    if (std::strncmp(tok, "realtime_offset_s=", 18) == 0) c.realtime_offset_s = std::atoll(tok + 18);
  }
  return c;
}

// Is `fd` a file under PALVOL_FAULT_PREFIX?
bool targeted(int fd) {
  const char* prefix = std::getenv("PALVOL_FAULT_PREFIX");
  if (prefix == nullptr || *prefix == '\0') return false;
  char link[64], target[4096];
  std::snprintf(link, sizeof link, "/proc/self/fd/%d", fd);
  const ssize_t n = ::readlink(link, target, sizeof target - 1);
  if (n <= 0) return false;
  target[n] = '\0';
  return std::strncmp(target, prefix, std::strlen(prefix)) == 0;
}

// The errno a call on `fd` must fail with, 0 = none. errno itself is kept for the real call.
int fault_for(int fd, bool is_sync) {
  const int saved = errno;
  const Control c = control();
  const int e = is_sync ? c.fsync_errno : c.write_errno;
  const int result = e != 0 && targeted(fd) ? e : 0;
  errno = saved;
  return result;
}

template <typename Fn>
Fn next(const char* name) {
  return reinterpret_cast<Fn>(dlsym(RTLD_NEXT, name));
}

}  // namespace

extern "C" {

ssize_t write(int fd, const void* buf, size_t n) {
  static const auto real = next<ssize_t (*)(int, const void*, size_t)>("write");
  if (const int e = fault_for(fd, false)) return errno = e, -1;
  return real(fd, buf, n);
}

ssize_t pwrite(int fd, const void* buf, size_t n, off_t off) {
  static const auto real = next<ssize_t (*)(int, const void*, size_t, off_t)>("pwrite");
  if (const int e = fault_for(fd, false)) return errno = e, -1;
  return real(fd, buf, n, off);
}

ssize_t pwrite64(int fd, const void* buf, size_t n, off64_t off) {
  static const auto real = next<ssize_t (*)(int, const void*, size_t, off64_t)>("pwrite64");
  if (const int e = fault_for(fd, false)) return errno = e, -1;
  return real(fd, buf, n, off);
}

ssize_t writev(int fd, const iovec* iov, int count) {
  static const auto real = next<ssize_t (*)(int, const iovec*, int)>("writev");
  if (const int e = fault_for(fd, false)) return errno = e, -1;
  return real(fd, iov, count);
}

int fsync(int fd) {
  static const auto real = next<int (*)(int)>("fsync");
  if (const int e = fault_for(fd, true)) return errno = e, -1;
  return real(fd);
}

int fdatasync(int fd) {
  static const auto real = next<int (*)(int)>("fdatasync");
  if (const int e = fault_for(fd, true)) return errno = e, -1;
  return real(fd);
}

int clock_gettime(clockid_t id, timespec* ts) noexcept {
  static const auto real = next<int (*)(clockid_t, timespec*)>("clock_gettime");
  const int rc = real(id, ts);
  if (rc == 0 && (id == CLOCK_REALTIME || id == CLOCK_REALTIME_COARSE)) ts->tv_sec += control().realtime_offset_s;
  return rc;
}

int gettimeofday(timeval* tv, void* tz) noexcept {
  static const auto real = next<int (*)(timeval*, void*)>("gettimeofday");
  const int rc = real(tv, tz);
  if (rc == 0) tv->tv_sec += control().realtime_offset_s;
  return rc;
}

time_t time(time_t* out) noexcept {
  timespec ts{};
  clock_gettime(CLOCK_REALTIME, &ts);
  if (out != nullptr) *out = ts.tv_sec;
  return ts.tv_sec;
}

}  // extern "C"
