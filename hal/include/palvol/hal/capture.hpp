// The capture format (docs/capture-format.md): one directory per capture, a capture.json manifest
// and one PNG per image. Reading validates everything and names the file and field on error.
#pragma once

#include "palvol/base/result.hpp"
#include "palvol/pipeline/types.hpp"

#include <array>
#include <cstdint>
#include <filesystem>
#include <optional>
#include <string>
#include <vector>

namespace palvol {

inline constexpr const char* kCaptureFormat = "palvol-capture/1";

struct CameraCapture {
  CameraModel model;                     // name, technology, intrinsics, camera_to_world, has_*
  std::vector<std::uint16_t> depth;      // width*height, mm, 0 = no data
  std::vector<Rgb8> color;               // empty or width*height
  std::vector<std::uint16_t> intensity;  // empty or width*height
  std::optional<std::int64_t> timestamp_ns;

  [[nodiscard]] FrameView view() const;
};

struct BoxTruth {
  Eigen::Vector3d center = Eigen::Vector3d::Zero();  // world, metres
  Eigen::Vector3d size = Eigen::Vector3d::Zero();    // l, w, h, metres (a cylinder: d, d, length)
  double yaw_deg = 0.0;
  bool cylinder = false;                            // a cylinder along `axis` rather than a box
  Eigen::Vector3d axis = Eigen::Vector3d::UnitZ();  // a cylinder's axis, world, unit
};

// Where the load stands on its pallet, in the pallet's frame (x along its length, y across, origin
// at its centre): its minimum-area rectangle's centre, the rectangle's long side against the
// pallet's length in (-90, 90], and how far its outline reaches beyond each side of the pallet's.
struct PlacementTruth {
  Eigen::Vector2d offset_mm = Eigen::Vector2d::Zero();
  double rotation_deg = 0.0;
  std::array<double, 4> overhang_mm{};  // +x, -x, +y, -y; 0 inside
};

struct Truth {
  double volume_m3 = 0.0;
  double length_mm = 0.0;
  double width_mm = 0.0;
  double height_mm = 0.0;
  std::vector<BoxTruth> boxes;
  std::optional<PlacementTruth> placement;  // absent without a pallet (scene type "none")
  // What a correct pipeline must say of the capture's validity: false when the goods really leave
  // every camera's view or are hidden from all of them, with the quality reasons it must give
  // (quality_text names, e.g. "load-out-of-view"). Absent: not stated (taken as valid).
  std::optional<bool> expect_valid;
  std::vector<std::string> expect_reasons;
  std::string arch_class;   // random scenes: "three", "top_only", "sides_only", "four"; else empty
  std::string scene;        // the scene's name (random scenes: "random-SEED"); may be empty
  std::string description;  // what stands under the arch, for people; may be empty
};

struct Capture {
  std::int64_t timestamp_ns = 0;
  std::vector<CameraCapture> cameras;
  std::optional<GroundPlane> ground_plane;
  std::optional<Truth> truth;

  // Cameras and floor (z = 0 when the capture has no ground_plane). Fails above kMaxCameras.
  [[nodiscard]] Result<ArchGeometry> geometry() const;
};

// The directory name of frame set or result number `sequence` ("seq-00000042"): `palvol record`'s
// captures and palvold's evidence. At least eight digits, so that name order is number order.
[[nodiscard]] std::string sequence_dir_name(std::uint32_t sequence);

// Reads and validates a capture directory. Never throws.
[[nodiscard]] Result<Capture> read_capture(const std::filesystem::path& dir);

// Reads and validates only the manifest (no image is opened): the cameras' models and the
// timestamps, with empty pixel buffers. For checking many captures quickly (hal/replay).
[[nodiscard]] Result<Capture> read_capture_manifest(const std::filesystem::path& dir);

// Writes `capture` into `dir` (created if missing): capture.json and <name>.depth.png,
// <name>.color.png, <name>.intensity.png. Never throws.
[[nodiscard]] Result<> write_capture(const Capture& capture, const std::filesystem::path& dir);

}  // namespace palvol
