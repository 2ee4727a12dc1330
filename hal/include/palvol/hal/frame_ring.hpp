// The newest N frames of one camera, kept so that a trigger can be matched to the frame nearest
// to it after the fact (hal/sync, docs/hardware.md "Synchronised capture"). One writer, the
// camera's streaming thread; any number of readers copying a chosen frame out.
//
// Every slot has its own mutex. The writer grabs into a private buffer without any lock and then
// swaps it with the oldest slot under that slot's mutex: a swap of the buffers' vectors, O(1), no
// copy and no allocation. A reader copies a slot out under the same mutex. So a reader never
// sees a half-written frame, the writer waits at most for one reader's copy of one slot, and a
// reader waits at most for one swap. (A seqlock would spare the writer that wait but makes the
// reader's copy a data race that is only discarded afterwards; the bounded wait is cheaper to
// reason about.)
#pragma once

#include "palvol/base/result.hpp"
#include "palvol/hal/depth_camera.hpp"

#include <atomic>
#include <cstddef>
#include <cstdint>
#include <memory>
#include <mutex>

namespace palvol {

class FrameRing {
 public:
  static constexpr std::uint64_t kNoFrame = ~0ull;
  static constexpr std::size_t kMaxSlots = 256;

  FrameRing() = default;
  FrameRing(const FrameRing&) = delete;
  FrameRing& operator=(const FrameRing&) = delete;

  // Start-up: `slots` buffers (2 ... kMaxSlots) sized for `model`, plus the writer's own. Empties
  // the ring. Not while a writer or reader uses it.
  [[nodiscard]] Result<> configure(const CameraModel& model, std::size_t slots);
  [[nodiscard]] std::size_t capacity() const { return slot_count_; }
  // Bytes of pixel data the ring holds (slots and the writer's buffer).
  [[nodiscard]] std::size_t bytes() const;

  // Writer (one thread): the buffer to fill, invisible to readers until publish().
  [[nodiscard]] FrameBuffer& write_buffer() { return scratch_; }
  // Makes the write buffer the newest frame, replacing the oldest; its sequence number is
  // published() before the call. The write buffer is then the old slot's (same size).
  void publish();

  // Frames published since configure(); frame `seq` (0-based) is in the ring while
  // seq + capacity() >= published().
  [[nodiscard]] std::uint64_t published() const { return published_.load(std::memory_order_acquire); }
  // The timestamp of frame `seq`; false when it is not (or no longer) in the ring.
  [[nodiscard]] bool timestamp(std::uint64_t seq, std::int64_t& timestamp_ns) const;
  // Copies frame `seq` into `out` (from make_frame_buffer() of the same model); false when the
  // frame is not in the ring (overwritten meanwhile) or `out` has other sizes. No allocation.
  [[nodiscard]] bool copy(std::uint64_t seq, FrameBuffer& out) const;

 private:
  struct Slot {
    mutable std::mutex mutex;
    FrameBuffer frame;
    std::uint64_t seq = kNoFrame;
  };
  [[nodiscard]] const Slot& slot_of(std::uint64_t seq) const { return slots_[seq % slot_count_]; }

  std::unique_ptr<Slot[]> slots_;
  std::size_t slot_count_ = 0;
  FrameBuffer scratch_;
  std::atomic<std::uint64_t> published_{0};
};

}  // namespace palvol
