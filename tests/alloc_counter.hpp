// Heap allocations counted in tests and benchmarks (the real-time paths promise none). Every
// allocation of the process goes through the C allocation functions (libstdc++'s operator new
// calls malloc, aligned new calls aligned_alloc), which tests/alloc_counter.cpp replaces: malloc,
// calloc, realloc, memalign, aligned_alloc, posix_memalign, valloc, pvalloc, each forwarding to
// glibc's own (glibc 2.36 has no __malloc_hook), so the replacement changes nothing but the count.
// Under AddressSanitizer (the asan preset) its allocator's hooks count instead.
// Link the `palvol_alloc_counter` library to use it.
#pragma once

#include <cstdio>

namespace palvol::testing {

class AllocationCounter {
 public:
  enum class Threads { This, All };
  // Counts from now on, on this thread only or on every thread of the process.
  explicit AllocationCounter(Threads threads = Threads::This);
  ~AllocationCounter();
  AllocationCounter(const AllocationCounter&) = delete;
  AllocationCounter& operator=(const AllocationCounter&) = delete;
  // Allocations since construction (with Threads::This, this thread's only).
  [[nodiscard]] long count() const;

 private:
  Threads threads_;
  long start_;
};

// Backtraces of the first allocations counted on this thread (a test or benchmark that finds
// some can say where they came from). enable() loads the unwinder first (that allocates);
// print() symbolises them with addr2line.
inline constexpr int kMaxAllocationTraces = 8;
void enable_allocation_traces();
void clear_allocation_traces();
void print_allocation_traces(std::FILE* to);

}  // namespace palvol::testing
