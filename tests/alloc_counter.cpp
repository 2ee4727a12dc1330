#include "alloc_counter.hpp"

#include <atomic>
#include <cstddef>

extern "C" void* __libc_malloc(std::size_t);
extern "C" void* __libc_calloc(std::size_t, std::size_t);
extern "C" void* __libc_realloc(void*, std::size_t);

namespace {
std::atomic<int> g_all_threads{0};  // open Threads::All counters
std::atomic<long> g_all_count{0};
thread_local int t_open = 0;        // open Threads::This counters on this thread
thread_local long t_count = 0;

void note() {
  if (t_open > 0) ++t_count;
  if (g_all_threads.load(std::memory_order_relaxed) > 0) g_all_count.fetch_add(1, std::memory_order_relaxed);
}
}  // namespace

extern "C" void* malloc(std::size_t n) {
  note();
  return __libc_malloc(n);
}
extern "C" void* calloc(std::size_t n, std::size_t size) {
  note();
  return __libc_calloc(n, size);
}
extern "C" void* realloc(void* p, std::size_t n) {
  note();
  return __libc_realloc(p, n);
}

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
  if (threads_ == Threads::All) g_all_threads.fetch_sub(1);
  else --t_open;
}

long AllocationCounter::count() const { return (threads_ == Threads::All ? g_all_count.load() : t_count) - start_; }

}  // namespace palvol::testing
