// Real-time hygiene for the daemon: memory locked so a page fault never stalls a
// measurement, and optionally a SCHED_FIFO priority and a CPU for a thread. Start-up only.
#pragma once

#include "palvol/base/result.hpp"

#include <pthread.h>

#include <cstddef>

namespace palvol {

// mlockall(MCL_CURRENT | MCL_FUTURE). Fails with the reason and the fix: RLIMIT_MEMLOCK too low
// (LimitMEMLOCK=infinity in the unit) or no CAP_IPC_LOCK.
[[nodiscard]] Result<> lock_memory();

struct ThreadPolicy {
  int fifo_priority = 0;  // 1..99: SCHED_FIFO at that priority; 0 = the normal scheduler
  int cpu = -1;           // pin to this CPU; -1 = any
};

// Applies `policy` to `thread`; the error names what was refused (EPERM: RLIMIT_RTPRIO below the
// priority and no CAP_SYS_NICE, or a seccomp filter / RestrictRealtime; EINVAL: no such CPU).
// `what` names the thread in the message.
[[nodiscard]] Result<> apply_thread_policy(pthread_t thread, const ThreadPolicy& policy, const char* what);

// Stack size of threads created from now on (std::thread included; glibc's default is
// RLIMIT_STACK, 8 MiB). With memory locked every thread's whole stack is resident, so the daemon
// gives its streaming threads what they use, not 8 MiB each.
[[nodiscard]] Result<> set_thread_stack_size(std::size_t bytes);

// Resident and locked memory of this process, KiB (from /proc/self/status); -1 when unknown.
struct MemoryUse {
  long rss_kib = -1, peak_rss_kib = -1, locked_kib = -1;
};
[[nodiscard]] MemoryUse memory_use();

}  // namespace palvol
