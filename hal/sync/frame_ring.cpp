#include "palvol/hal/frame_ring.hpp"

#include <algorithm>
#include <string>
#include <utility>

namespace palvol {

namespace {
std::size_t frame_bytes(const FrameBuffer& f) {
  return f.depth.size() * sizeof(std::uint16_t) + f.color.size() * sizeof(Rgb8) + f.intensity.size() * sizeof(std::uint16_t);
}

bool same_shape(const FrameBuffer& a, const FrameBuffer& b) {
  return a.width == b.width && a.height == b.height && a.depth.size() == b.depth.size() && a.color.size() == b.color.size() &&
         a.intensity.size() == b.intensity.size();
}
}  // namespace

Result<> FrameRing::configure(const CameraModel& model, std::size_t slots) {
  if (slots < 2 || slots > kMaxSlots)
    return fail("frame ring of camera '" + model.name + "': " + std::to_string(slots) + " slots, expected 2 ... " +
                std::to_string(kMaxSlots));
  if (model.intrinsics.width <= 0 || model.intrinsics.height <= 0)
    return fail("frame ring of camera '" + model.name + "': the camera model has no image size");
  slots_ = std::make_unique<Slot[]>(slots);
  slot_count_ = slots;
  for (std::size_t i = 0; i < slots; ++i) slots_[i].frame = make_frame_buffer(model);
  scratch_ = make_frame_buffer(model);
  published_.store(0, std::memory_order_release);
  return {};
}

std::size_t FrameRing::bytes() const { return slot_count_ == 0 ? 0 : (slot_count_ + 1) * frame_bytes(scratch_); }

void FrameRing::publish() {
  const std::uint64_t seq = published_.load(std::memory_order_relaxed);
  Slot& s = slots_[seq % slot_count_];
  {
    std::lock_guard lock(s.mutex);
    std::swap(s.frame, scratch_);  // vectors swap their storage: no copy, no allocation
    s.seq = seq;
  }
  published_.store(seq + 1, std::memory_order_release);
}

bool FrameRing::timestamp(std::uint64_t seq, std::int64_t& timestamp_ns) const {
  if (slot_count_ == 0) return false;
  const Slot& s = slot_of(seq);
  std::lock_guard lock(s.mutex);
  if (s.seq != seq) return false;
  timestamp_ns = s.frame.timestamp_ns;
  return true;
}

bool FrameRing::copy(std::uint64_t seq, FrameBuffer& out) const {
  if (slot_count_ == 0) return false;
  const Slot& s = slot_of(seq);
  std::lock_guard lock(s.mutex);
  if (s.seq != seq || !same_shape(s.frame, out)) return false;
  std::copy(s.frame.depth.begin(), s.frame.depth.end(), out.depth.begin());
  std::copy(s.frame.color.begin(), s.frame.color.end(), out.color.begin());
  std::copy(s.frame.intensity.begin(), s.frame.intensity.end(), out.intensity.begin());
  out.timestamp_ns = s.frame.timestamp_ns;
  return true;
}

}  // namespace palvol
