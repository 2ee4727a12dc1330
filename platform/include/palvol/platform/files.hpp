// File helpers for tools and start-up code (never on the real-time path).
#pragma once

#include "palvol/base/result.hpp"

#include <cstdint>
#include <filesystem>
#include <string>
#include <string_view>

namespace palvol {

// Whole file as a string; the error names the path and the OS reason.
[[nodiscard]] Result<std::string> read_text_file(const std::filesystem::path& path);

// CRC-32 (crc32.hpp) of the whole file, read in 64 KiB pieces; the error names the path and the OS reason.
[[nodiscard]] Result<std::uint32_t> file_crc32(const std::filesystem::path& path);

// Writes atomically: a temporary file beside `path`, fsync, rename, fsync of the directory.
// A power cut leaves either the old file or the new one, never half of one.
[[nodiscard]] Result<> write_file_atomic(const std::filesystem::path& path, std::string_view content);

}  // namespace palvol
