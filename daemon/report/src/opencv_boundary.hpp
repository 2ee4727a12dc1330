// OpenCV reports its failures by throwing cv::Exception; every report catches it here, at its one
// boundary, as an Error that names what was being drawn.
#pragma once

#include "palvol/base/result.hpp"

#include <opencv2/core.hpp>

#include <filesystem>
#include <string>

namespace palvol::report {

template <typename Draw>
[[nodiscard]] Result<> drawn(const std::filesystem::path& where, Draw&& draw) {
  try {
    return draw();
  } catch (const cv::Exception& e) {
    return fail(where.string() + ": report: " + e.what());
  }
}

}  // namespace palvol::report
