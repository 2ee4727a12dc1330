// `palvol measure --report OUTDIR`: pictures a person can check a measurement by (like the
// paper's Fig. 21): each camera's depth and segmentation, and the fused top view with the
// measured outline.
#pragma once

#include "palvol/base/result.hpp"
#include "palvol/hal/capture.hpp"
#include "palvol/pipeline/pipeline.hpp"

#include <filesystem>

namespace palvol::report {

// <camera>.depth.png, <camera>.segmentation.png and top-view.png for the last measurement of
// `pipeline` on `capture`.
[[nodiscard]] Result<> write_measurement_report(const std::filesystem::path& dir, const Capture& capture,
                                                const Pipeline& pipeline, const Measurement& m);

}  // namespace palvol::report
