#include "alloc_counter.hpp"

#include <dlfcn.h>
#include <execinfo.h>
#include <unistd.h>

#if defined(__has_include)
#if __has_include(<sanitizer/allocator_interface.h>)
#include <sanitizer/allocator_interface.h>
#endif
#endif

#include <array>
#include <atomic>
#include <cerrno>
#include <cstddef>
#include <cstdint>
#include <string>

extern "C" {
void* __libc_malloc(std::size_t);
void* __libc_calloc(std::size_t, std::size_t);
void* __libc_realloc(void*, std::size_t);
void* __libc_memalign(std::size_t, std::size_t);
void* __libc_valloc(std::size_t);
void* __libc_pvalloc(std::size_t);
}

namespace {

std::atomic<int> g_all_threads{0};  // open Threads::All counters
std::atomic<long> g_all_count{0};
thread_local int t_open = 0;  // open Threads::This counters on this thread
thread_local long t_count = 0;
thread_local bool t_in_hook = false;  // backtrace() may allocate: do not record that

struct Trace {
  std::size_t size;
  int frames;
  std::array<void*, 48> pc;
};
bool g_tracing = false;
std::array<Trace, palvol::testing::kMaxAllocationTraces> g_traces{};
int g_trace_count = 0;

void note(std::size_t size) {
  if (t_in_hook) return;
  if (t_open > 0) {
    ++t_count;
    if (g_tracing && g_trace_count < static_cast<int>(g_traces.size())) {
      t_in_hook = true;
      Trace& t = g_traces[static_cast<std::size_t>(g_trace_count++)];
      t.size = size;
      t.frames = backtrace(t.pc.data(), static_cast<int>(t.pc.size()));
      t_in_hook = false;
    }
  }
  if (g_all_threads.load(std::memory_order_relaxed) > 0) g_all_count.fetch_add(1, std::memory_order_relaxed);
}

// "function at file:line" of one return address, from addr2line on the module that holds it.
std::string where(void* pc, bool first) {
  Dl_info info{};
  if (!dladdr(pc, &info) || !info.dli_fbase) return "?";
  char exe[4096] = {};
  const ssize_t len = readlink("/proc/self/exe", exe, sizeof exe - 1);
  Dl_info self{};
  dladdr(reinterpret_cast<void*>(&where), &self);
  const char* module = info.dli_fbase == self.dli_fbase && len > 0 ? exe : info.dli_fname;
  // A return address points after the call: look up the call itself.
  const auto off = reinterpret_cast<std::uintptr_t>(pc) - reinterpret_cast<std::uintptr_t>(info.dli_fbase) - (first ? 0 : 1);
  char cmd[8192];
  std::snprintf(cmd, sizeof cmd, "addr2line -Cfip -e '%s' 0x%lx 2>/dev/null", module, static_cast<unsigned long>(off));
  std::string out;
  if (FILE* p = popen(cmd, "r")) {
    char line[2048];
    while (std::fgets(line, sizeof line, p)) out += line;
    pclose(p);
  }
  while (!out.empty() && (out.back() == '\n' || out.back() == ' ')) out.pop_back();
  if (out.empty() || out.rfind("??", 0) == 0)
    out = std::string(info.dli_sname ? info.dli_sname : "?") + " in " + (info.dli_fname ? info.dli_fname : "?");
  return out;
}

}  // namespace

#if defined(__has_feature)
#if __has_feature(address_sanitizer)
#define PALVOL_ALLOC_COUNTER_ASAN 1
#endif
#endif
#if defined(__SANITIZE_ADDRESS__)
#define PALVOL_ALLOC_COUNTER_ASAN 1
#endif

#ifdef PALVOL_ALLOC_COUNTER_ASAN
// Under AddressSanitizer its allocator serves every allocation (malloc and operator new alike) and
// must free what it served, so the counter listens to its hooks instead of replacing malloc.
namespace {
void on_malloc(const volatile void* /*p*/, std::size_t n) { note(n); }
void on_free(const volatile void* /*p*/) {}
[[maybe_unused]] const int g_hooks_installed = __sanitizer_install_malloc_and_free_hooks(on_malloc, on_free);
}  // namespace
#else
// The C allocation functions, interposed for the whole process (the executable's definitions win
// over libc's); free() stays libc's, which owns all the memory.
extern "C" {
void* malloc(std::size_t n) noexcept {
  note(n);
  return __libc_malloc(n);
}
void* calloc(std::size_t n, std::size_t size) noexcept {
  note(n * size);
  return __libc_calloc(n, size);
}
void* realloc(void* p, std::size_t n) noexcept {
  if (n > 0) note(n);
  return __libc_realloc(p, n);
}
void* memalign(std::size_t alignment, std::size_t n) noexcept {
  note(n);
  return __libc_memalign(alignment, n);
}
void* aligned_alloc(std::size_t alignment, std::size_t n) noexcept {
  note(n);
  return __libc_memalign(alignment, n);
}
int posix_memalign(void** out, std::size_t alignment, std::size_t n) noexcept {
  if (alignment < sizeof(void*) || (alignment & (alignment - 1)) != 0) return EINVAL;
  note(n);
  void* p = __libc_memalign(alignment, n);
  if (!p) return ENOMEM;
  *out = p;
  return 0;
}
void* valloc(std::size_t n) noexcept {
  note(n);
  return __libc_valloc(n);
}
void* pvalloc(std::size_t n) noexcept {
  note(n);
  return __libc_pvalloc(n);
}
}
#endif

namespace palvol::testing {

AllocationCounter::AllocationCounter(Threads threads) : threads_(threads) {
  if (threads_ == Threads::All) {
    start_ = g_all_count.load();
    g_all_threads.fetch_add(1);
  } else {
    start_ = t_count;
    ++t_open;
  }
}

AllocationCounter::~AllocationCounter() {
  if (threads_ == Threads::All)
    g_all_threads.fetch_sub(1);
  else
    --t_open;
}

long AllocationCounter::count() const { return (threads_ == Threads::All ? g_all_count.load() : t_count) - start_; }

void enable_allocation_traces() {
  void* pcs[4];
  if (backtrace(pcs, 4) > 0) g_tracing = true;  // the first call loads the unwinder (and allocates)
}

void clear_allocation_traces() { g_trace_count = 0; }

void print_allocation_traces(std::FILE* to) {
  if (g_trace_count == 0) {
    std::fprintf(to, "allocation traces: none\n");
    return;
  }
  for (int t = 0; t < g_trace_count; ++t) {
    const Trace& r = g_traces[static_cast<std::size_t>(t)];
    std::fprintf(to, "\nallocation %d: %zu bytes\n", t + 1, r.size);
    for (int f = 0; f < r.frames; ++f)
      std::fprintf(to, "  #%-2d %p %s\n", f, r.pc[static_cast<std::size_t>(f)],
                   where(r.pc[static_cast<std::size_t>(f)], f == 0).c_str());
  }
}

}  // namespace palvol::testing
