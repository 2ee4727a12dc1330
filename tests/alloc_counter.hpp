// Heap allocations counted in a test (the real-time paths promise none). Every allocation of the
// process goes through malloc, calloc or realloc (libstdc++'s operator new calls malloc), which
// tests/alloc_counter.cpp replaces, forwarding to glibc's. Link the `palvol_alloc_counter`
// library to use it.
#pragma once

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

}  // namespace palvol::testing
