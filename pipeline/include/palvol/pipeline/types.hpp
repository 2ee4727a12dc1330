// Small value types shared by the pipeline, the HAL and the tools: cameras, poses, frames, planes.
#pragma once

#include <Eigen/Geometry>

#include <array>
#include <cstddef>
#include <cstdint>
#include <span>
#include <string>

namespace palvol {

inline constexpr int kMaxCameras = 8;

enum class Technology : std::uint8_t { StructuredLight, TimeOfFlight };

// Pinhole intrinsics in pixels, OpenCV convention: x right, y down, z forward.
struct Intrinsics {
  int width = 0;
  int height = 0;
  double fx = 0, fy = 0, cx = 0, cy = 0;
};

// Rigid transform, camera frame -> world frame (metres).
using Pose = Eigen::Isometry3d;

// True when the 4x4 is a rigid transform: orthonormal rotation with det +1, last row 0 0 0 1.
[[nodiscard]] bool is_rigid(const Eigen::Matrix4d& m, double tolerance = 1e-6);

// a*x + b*y + c*z + d = 0 with (a, b, c) a unit normal pointing up (world frame).
struct GroundPlane {
  Eigen::Vector4d coeffs{0.0, 0.0, 1.0, 0.0};
  // Transform taking world points to the floor frame: z = height above the plane, x along the
  // world x axis projected on the plane, origin = world origin projected on the plane.
  [[nodiscard]] Eigen::Isometry3d floor_from_world() const;
};

struct CameraModel {
  std::string name;
  Technology technology = Technology::StructuredLight;
  Intrinsics intrinsics;
  Pose camera_to_world = Pose::Identity();
  bool has_color = false;
  bool has_intensity = false;
};

// The geometry of an arch as the pipeline needs it: cameras and the calibrated floor.
struct ArchGeometry {
  std::array<CameraModel, kMaxCameras> cameras{};
  int camera_count = 0;
  GroundPlane ground;
  [[nodiscard]] std::span<const CameraModel> view() const { return {cameras.data(), static_cast<std::size_t>(camera_count)}; }
};

struct Rgb8 {
  std::uint8_t r = 0, g = 0, b = 0;
};

// A borrowed image: `stride` is in elements, not bytes.
template <typename T>
struct ImageView {
  T* data = nullptr;
  int width = 0;
  int height = 0;
  int stride = 0;
  [[nodiscard]] T& at(int x, int y) const { return data[static_cast<std::ptrdiff_t>(y) * stride + x]; }
  [[nodiscard]] T* row(int y) const { return data + static_cast<std::ptrdiff_t>(y) * stride; }
  [[nodiscard]] bool empty() const { return data == nullptr; }
  // A mutable view converts to a read-only one.
  operator ImageView<const T>() const { return {data, width, height, stride}; }  // NOLINT
};

// One camera's frame as the pipeline reads it. Depth in millimetres along the optical axis,
// 0 = no data; colour registered to depth; intensity is the ToF amplitude.
struct FrameView {
  ImageView<const std::uint16_t> depth;
  ImageView<const Rgb8> color;               // empty if the camera has no colour
  ImageView<const std::uint16_t> intensity;  // empty if the camera has no intensity
  std::int64_t timestamp_ns = 0;
};

// Axis-aligned box, used for the arch's working volume.
struct Box3 {
  Eigen::Vector3f min{-1.0f, -1.0f, 0.0f};
  Eigen::Vector3f max{1.0f, 1.0f, 2.0f};
  [[nodiscard]] bool contains(float x, float y, float z) const {
    return x >= min.x() && x < max.x() && y >= min.y() && y < max.y() && z >= min.z() && z < max.z();
  }
};

}  // namespace palvol
