// Pictures of the sensor study (`palvol study ... --report`, `--plot`): per-pixel maps like the
// paper's Figs. 5 and 10, each with a scale bar, and the curves of Figs. 4 and 6 as SVG.
#pragma once

#include "palvol/base/result.hpp"
#include "palvol/study/study.hpp"

#include <filesystem>
#include <vector>

namespace palvol::report {

// Fig. 5-like maps: <camera>.depth.png (mean depth), <camera>.sigma.png (σ, black to white),
// <camera>.error.png with a target; each with a scale bar.
[[nodiscard]] Result<> write_precision_maps(const std::filesystem::path& dir, const study::Precision& p);
// sigma-alone.png, sigma-together.png, sigma-change.png (blue less, red more; affected blocks outlined).
[[nodiscard]] Result<> write_interference_maps(const std::filesystem::path& dir, const study::Interference& r);
// The curves of Figs. 4 and 6 as an SVG file.
[[nodiscard]] Result<> write_sweep_svg(const std::filesystem::path& file, const std::vector<study::SweepPoint>& points);

}  // namespace palvol::report
