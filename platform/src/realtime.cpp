#include "palvol/platform/realtime.hpp"

#include <sched.h>
#include <sys/mman.h>
#include <sys/resource.h>

#include <cerrno>
#include <cstdio>
#include <cstring>
#include <string>
#include <thread>

namespace palvol {

Result<> lock_memory() {
  if (::mlockall(MCL_CURRENT | MCL_FUTURE) == 0) return {};
  const int e = errno;
  rlimit lim{};
  ::getrlimit(RLIMIT_MEMLOCK, &lim);
  std::string limit = lim.rlim_cur == RLIM_INFINITY ? "unlimited" : std::to_string(lim.rlim_cur / 1024) + " KiB";
  return fail(std::string("mlockall: ") + std::strerror(e) + " (RLIMIT_MEMLOCK " + limit +
              "): give the service LimitMEMLOCK=infinity or CAP_IPC_LOCK, or set realtime.lock_memory = false");
}

Result<> apply_thread_policy(pthread_t thread, const ThreadPolicy& policy, const char* what) {
  if (policy.cpu >= 0) {
    const unsigned cpus = std::thread::hardware_concurrency();
    if (cpus > 0 && static_cast<unsigned>(policy.cpu) >= cpus)
      return fail(std::string(what) + ": cpu " + std::to_string(policy.cpu) + ": this machine has CPUs 0.." +
                  std::to_string(cpus - 1));
    cpu_set_t set;
    CPU_ZERO(&set);
    CPU_SET(static_cast<unsigned>(policy.cpu), &set);
    if (const int e = pthread_setaffinity_np(thread, sizeof set, &set); e != 0)
      return fail(std::string(what) + ": pinning to cpu " + std::to_string(policy.cpu) + ": " + std::strerror(e) +
                  (e == EPERM ? " (the systemd unit needs etc/palvold.service.d/realtime.conf)" : ""));
  }
  if (policy.fifo_priority > 0) {
    const int lo = sched_get_priority_min(SCHED_FIFO), hi = sched_get_priority_max(SCHED_FIFO);
    if (policy.fifo_priority < lo || policy.fifo_priority > hi)
      return fail(std::string(what) + ": SCHED_FIFO priority " + std::to_string(policy.fifo_priority) + ": expected " +
                  std::to_string(lo) + ".." + std::to_string(hi));
    sched_param p{};
    p.sched_priority = policy.fifo_priority;
    if (const int e = pthread_setschedparam(thread, SCHED_FIFO, &p); e != 0)
      return fail(std::string(what) + ": SCHED_FIFO priority " + std::to_string(policy.fifo_priority) + ": " + std::strerror(e) +
                  (e == EPERM ? " (the systemd unit needs etc/palvold.service.d/realtime.conf; elsewhere RLIMIT_RTPRIO)" : ""));
  }
  return {};
}

Result<> set_thread_stack_size(std::size_t bytes) {
  pthread_attr_t attr;
  if (pthread_getattr_default_np(&attr) != 0) return fail("pthread_getattr_default_np failed");
  const int e = pthread_attr_setstacksize(&attr, bytes);
  const int e2 = e == 0 ? pthread_setattr_default_np(&attr) : e;
  pthread_attr_destroy(&attr);
  if (e2 != 0) return fail("thread stack size " + std::to_string(bytes) + " bytes: " + std::strerror(e2));
  return {};
}

MemoryUse memory_use() {
  MemoryUse m;
  std::FILE* f = std::fopen("/proc/self/status", "re");
  if (!f) return m;
  char line[256];
  while (std::fgets(line, sizeof line, f)) {
    long v = 0;
    if (std::sscanf(line, "VmRSS: %ld kB", &v) == 1)
      m.rss_kib = v;
    else if (std::sscanf(line, "VmHWM: %ld kB", &v) == 1)
      m.peak_rss_kib = v;
    else if (std::sscanf(line, "VmLck: %ld kB", &v) == 1)
      m.locked_kib = v;
  }
  std::fclose(f);
  return m;
}

}  // namespace palvol
