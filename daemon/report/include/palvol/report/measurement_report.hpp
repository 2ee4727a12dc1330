// `palvol measure --report OUTDIR`: pictures a person can check a measurement by (like the
// paper's Fig. 21): each camera's depth and segmentation, and the fused top view with the
// measured outline.
#pragma once

#include "palvol/base/result.hpp"
#include "palvol/hal/capture.hpp"
#include "palvol/pipeline/pipeline.hpp"
#include "palvol/report/picture.hpp"

#include <filesystem>

namespace palvol::report {

// <camera>.depth-view.png, <camera>.segmentation.png and top-view.png for the last measurement
// of `pipeline` on `capture`, each stamped with `stamp`.
[[nodiscard]] Result<> write_measurement_report(const std::filesystem::path& dir, const Capture& capture,
                                                const Pipeline& pipeline, const Measurement& m, const Stamp& stamp);

// What `dir` (a capture) can be stamped with: palvold's evidence names its sequence, time and
// calibration in result.json; any other capture only its name (`source`) and, when its
// timestamp is Unix time, that time. `calibration_file` (--calibration) gives the calibration id
// as palvold computes it: the file's CRC-32.
[[nodiscard]] Result<Stamp> capture_stamp(const std::filesystem::path& dir, const Capture& capture,
                                          const std::optional<std::string>& calibration_file);

}  // namespace palvol::report
