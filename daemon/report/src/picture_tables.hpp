// The pictures' tables: the colour map and the font (daemon/report/src/picture.cpp).
#pragma once

#include "palvol/pipeline/types.hpp"

#include <array>
#include <cstdint>

namespace palvol::report {

// OpenCV's COLORMAP_TURBO as RGB, level 0 to 255 (test_pictures compares it with
// cv::applyColorMap).
extern const std::array<Rgb8, 256> kTurbo;

// A 5 x 8 pixel font for the printable ASCII characters (' ' to '~'): per character eight rows,
// top first, bit 4 the leftmost pixel; the eighth row holds descenders.
inline constexpr int kGlyphWidth = 5, kGlyphHeight = 8;
extern const std::array<std::array<std::uint8_t, kGlyphHeight>, 95> kGlyphs;

}  // namespace palvol::report
