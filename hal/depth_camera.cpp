#include "palvol/hal/depth_camera.hpp"
#include <cstdio>

namespace palvol {

const char* camera_status_name(CameraStatus s) {
  switch (s) {
    case CameraStatus::Ok: return "ok";
    case CameraStatus::Timeout: return "timeout";
    case CameraStatus::Disconnected: return "disconnected";
    case CameraStatus::Error: return "error";
  }
  return "?";
}

FrameBuffer make_frame_buffer(const CameraModel& model) {
  FrameBuffer f;
  f.width = model.intrinsics.width;
  f.height = model.intrinsics.height;
  const std::size_t n = static_cast<std::size_t>(f.width) * f.height;
  f.depth.assign(n, 0);
  if (model.has_color) f.color.assign(n, Rgb8{});
  if (model.has_intensity) f.intensity.assign(n, 0);
  return f;
}

FrameView FrameBuffer::view() const {
  FrameView v;
  v.depth = {depth.data(), width, height, width};
  if (!color.empty()) v.color = {color.data(), width, height, width};
  if (!intensity.empty()) v.intensity = {intensity.data(), width, height, width};
  v.timestamp_ns = timestamp_ns;
  return v;
}

}  // namespace palvol

#include "palvol/hal/device_locator.hpp"

#include <cstring>

namespace palvol {

FixedNodeLocator::FixedNodeLocator(const char* node) { std::snprintf(node_, sizeof node_, "%s", node); }

bool FixedNodeLocator::find(std::span<char> node) {
  if (node.empty()) return false;
  std::snprintf(node.data(), node.size(), "%s", node_);
  return std::strlen(node_) < node.size();
}

}  // namespace palvol
