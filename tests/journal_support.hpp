// What the journal's tests share: a journal opened as palvold opens it (scanned first).
#pragma once

#include "journal.hpp"

#include <gtest/gtest.h>

#include <cstdint>
#include <filesystem>
#include <utility>

namespace palvol::daemon {

inline Journal open_journal(const std::filesystem::path& p, std::int64_t max_bytes = 1 << 20) {
  auto scan = scan_journal(p);
  EXPECT_TRUE(scan.has_value());
  auto j = Journal::open(p, max_bytes, 2, *scan);
  EXPECT_TRUE(j.has_value()) << j.error().message;
  return std::move(*j);
}

}  // namespace palvol::daemon
