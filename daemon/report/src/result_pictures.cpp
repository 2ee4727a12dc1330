// The pictures of one result (picture.hpp): each camera's depth view and the top view with the
// measured rectangle, as palvold's evidence and `palvol measure --report` write them.
#include "palvol/report/picture.hpp"

#include <cmath>
#include <cstdio>

namespace palvol::report {

namespace {

// The fused height map with the measured rectangle (white, labelled) and, when the capture has
// them, the true boxes (grey).
TopView top_view(const Capture& capture, const Pipeline& pipeline, const Measurement& m) {
  TopView v;
  v.heights = pipeline.height_map();
  v.cell_m = pipeline.config().heightmap_cell_m;
  v.origin = pipeline.grid_origin();
  v.deck_height_m = m.deck_height_m;
  if (capture.truth)
    for (const auto& b : capture.truth->boxes)
      v.outlines.push_back({b.center.head<2>().cast<float>(),
                            static_cast<float>(b.yaw_deg * M_PI / 180.0),
                            static_cast<float>(b.size.x()),
                            static_cast<float>(b.size.y()),
                            {160, 160, 160},
                            false});
  const MethodResult& r = m.result(m.best);
  if (!r.computed) {
    v.lines.push_back(std::string(method_name(m.best)) + ": no result");
    return v;
  }
  v.outlines.push_back({r.dims.center, r.dims.yaw_rad, r.dims.length_m, r.dims.width_m, {255, 255, 255}, true});
  char text[160];
  std::snprintf(text, sizeof text, "%s: %.4f m3, %.0f x %.0f x %.0f mm", method_name(m.best), r.volume_m3, r.dims.length_m * 1e3,
                r.dims.width_m * 1e3, r.dims.height_m * 1e3);
  v.lines.emplace_back(text);
  if (capture.truth) {
    std::snprintf(text, sizeof text, "truth: %.4f m3, %.0f x %.0f x %.0f mm", capture.truth->volume_m3, capture.truth->length_mm,
                  capture.truth->width_mm, capture.truth->height_mm);
    v.lines.emplace_back(text);
  }
  return v;
}

}  // namespace

Result<> write_result_pictures(const std::filesystem::path& dir, const Capture& capture, const Pipeline& pipeline,
                               const Measurement& m, const Stamp& stamp) {
  for (const auto& c : capture.cameras)
    PALVOL_CHECK(
        png::write(dir / depth_picture_name(c.model.name),
                   depth_picture(c.depth, c.model.intrinsics.width, c.model.intrinsics.height, c.model.name + ": depth", stamp)));
  return png::write(dir / kTopViewPicture,
                    top_view_picture(top_view(capture, pipeline, m), "top view: height above the deck", stamp));
}

}  // namespace palvol::report
