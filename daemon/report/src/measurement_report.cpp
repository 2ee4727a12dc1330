// `palvol measure --report OUTDIR`: pictures a person can check a measurement by (like the
// paper's Fig. 21): each camera's depth and segmentation, and the fused top view with the
// measured outline. The depth and top views are palvold's evidence pictures (picture.hpp); OpenCV
// draws the segmentation's legend. A tool path, not the real-time one.
#include "palvol/report/measurement_report.hpp"

#include "palvol/platform/clock.hpp"
#include "palvol/platform/crc32.hpp"
#include "palvol/platform/files.hpp"
#include "palvol/platform/json_reader.hpp"
#include "palvol/report/png_mat.hpp"

#include "opencv_boundary.hpp"

#include <opencv2/imgproc.hpp>

#include <climits>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <span>
#include <string>
#include <utility>
#include <vector>

namespace palvol::report {

namespace {

cv::Mat segmentation(ImageView<const PixelLabel> labels) {
  const int w = labels.width, h = labels.height;
  // BGR per label: no data, ground, outside, pallet, reflection, clutter, load.
  const cv::Vec3b colours[] = {{0, 0, 0}, {90, 90, 90}, {60, 40, 40}, {40, 40, 200}, {200, 0, 200}, {0, 200, 255}, {60, 200, 60}};
  cv::Mat out(h, w, CV_8UC3);
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x) out.at<cv::Vec3b>(y, x) = colours[static_cast<int>(labels.at(x, y))];
  return out;
}

void legend(cv::Mat& img, const std::vector<std::pair<std::string, cv::Scalar>>& items) {
  int y = 14;
  for (const auto& [text, colour] : items) {
    cv::rectangle(img, {4, y - 9}, {14, y + 1}, colour, cv::FILLED);
    cv::putText(img, text, {18, y}, cv::FONT_HERSHEY_SIMPLEX, 0.4, {255, 255, 255}, 1, cv::LINE_AA);
    y += 14;
  }
}

Result<> write_segmentation(const std::filesystem::path& file, const std::string& camera, ImageView<const PixelLabel> labels,
                            const Stamp& stamp) {
  cv::Mat seg = segmentation(labels);
  if (seg.cols >= 320)
    legend(seg, {{"ground", {90, 90, 90}},
                 {"outside working volume", {60, 40, 40}},
                 {"pallet", {40, 40, 200}},
                 {"reflection", {200, 0, 200}},
                 {"other cluster", {0, 200, 255}},
                 {"load", {60, 200, 60}}});
  auto body = to_png_image(seg);
  if (!body) return fail(file.string() + ": " + body.error().message);
  auto picture = stamped(*body, "segmentation", camera + ": segmentation", stamp);
  if (!picture) return fail(file.string() + ": " + picture.error().message);
  return png::write(file, *picture);
}

// Unix time from 2001 on: a recorded capture's; anything smaller is a simulator's or a monotonic clock.
constexpr std::int64_t kUnixTimeFrom = 978'307'200'000'000'000;

}  // namespace

Result<Stamp> capture_stamp(const std::filesystem::path& dir, const Capture& capture,
                            const std::optional<std::string>& calibration_file) {
  Stamp s;
  s.source = std::filesystem::absolute(dir).lexically_normal().filename().string();
  if (s.source.empty()) s.source = std::filesystem::absolute(dir).lexically_normal().parent_path().filename().string();
  if (calibration_file) {
    PALVOL_TRY(text, read_text_file(*calibration_file));
    s.calibration_id = crc32(std::as_bytes(std::span(text.data(), text.size())));
  }
  if (capture.timestamp_ns >= kUnixTimeFrom) s.time_utc = utc_iso8601(capture.timestamp_ns);
  const std::filesystem::path result = dir / "result.json";
  if (!std::filesystem::exists(result)) return s;
  PALVOL_TRY(text, read_text_file(result));
  PALVOL_TRY(doc, parse_json(text, result.string()));
  const JsonReader r(doc, result.string());
  PALVOL_CHECK(r.require_object("palvold's result (an object)"));
  PALVOL_TRY(sequence, r.integer("sequence", 0, UINT32_MAX, "a result sequence number"));
  s.sequence = static_cast<std::uint32_t>(sequence);
  if (!calibration_file) {
    PALVOL_TRY(id, r.integer("calibration_id", 0, UINT32_MAX, "a CRC-32"));
    s.calibration_id = static_cast<std::uint32_t>(id);
  }
  if (r.has("time_utc")) {
    PALVOL_TRY(time, r.string("time_utc", "ISO 8601 UTC time"));
    s.time_utc = time;
  }
  return s;
}

Result<> write_measurement_report(const std::filesystem::path& dir, const Capture& capture, const Pipeline& pipeline,
                                  const Measurement& m, const Stamp& stamp) {
  std::error_code ec;
  std::filesystem::create_directories(dir, ec);
  if (ec) return fail(dir.string() + ": cannot create: " + ec.message());
  return drawn(dir, [&]() -> Result<> {
    for (std::size_t i = 0; i < capture.cameras.size(); ++i) {
      const std::string& camera = capture.cameras[i].model.name;
      PALVOL_CHECK(write_segmentation(dir / (camera + ".segmentation.png"), camera, pipeline.labels(static_cast<int>(i)), stamp));
    }
    return write_result_pictures(dir, capture, pipeline, m, stamp);
  });
}

}  // namespace palvol::report
