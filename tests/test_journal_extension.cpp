// The journal's records of map v2: a result written with its extension (load ID, placement,
// legal-for-trade verdict) in one write, a torn pair cut off as one record would be, a damaged
// extension costing only itself, the trigger events, rotation carrying the extensions, and a
// journal written before any of this still read.
#include "journal.hpp"
#include "journal_support.hpp"

#include "palvol/platform/crc32.hpp"

#include <gtest/gtest.h>

#include <unistd.h>

#include <cstring>
#include <filesystem>
#include <fstream>
#include <string>

using namespace palvol;
using namespace palvol::daemon;

namespace {

std::filesystem::path temp_dir() {
  auto d = std::filesystem::temp_directory_path() / ("palvol-journal-ext-" + std::to_string(::getpid()) + "-" +
                                                     ::testing::UnitTest::GetInstance()->current_test_info()->name());
  std::filesystem::remove_all(d);
  std::filesystem::create_directories(d);
  return d;
}

LoadId id_of(const char* s) {
  LoadId id{};
  std::memcpy(id.data(), s, std::strlen(s));
  return id;
}

JournalRecord extended(std::uint32_t seq, const char* load_id) {
  JournalRecord r;
  r.kind = RecordKind::Result;
  r.sequence = seq;
  r.time_ns = 1'766'000'000'123'000'000 + seq;
  r.volume_cm3 = 1000 + seq;
  r.length_mm = 1200, r.width_mm = 800, r.height_mm = 1500;
  r.valid = 1;
  r.method = 2;
  r.extended = true;
  r.load_id = id_of(load_id);
  r.offset_mm[0] = -12, r.offset_mm[1] = 7;
  r.rotation_01deg = -35;
  r.overhang_mm[0] = 0, r.overhang_mm[1] = 25, r.overhang_mm[2] = 0, r.overhang_mm[3] = 3;
  r.legal = 1;
  r.legal_why_not = 0;
  r.rounded_mm[0] = 1200, r.rounded_mm[1] = 800, r.rounded_mm[2] = 1500;
  r.trigger_count = 40 + seq;
  return r;
}

void write_two(const std::filesystem::path& p) {
  Journal j = open_journal(p);
  ASSERT_EQ(j.append(extended(1, "PAL-0001"), {}, 0, 0), JournalStatus::Ok);
  ASSERT_EQ(j.append(extended(2, "PAL-0002"), {}, 1, 0), JournalStatus::Ok);
  EXPECT_EQ(j.size(), 4 * kJournalRecordSize);  // two records each
}

// A version-1 result record as palvold wrote it before map v2, built here byte by byte from the
// documented layout (docs/modbus.md, "Journal"), not with encode().
RecordBytes old_result(std::uint32_t seq, std::uint32_t volume) {
  RecordBytes b{};
  const std::uint32_t magic = 0x314A5650;
  std::memcpy(b.data(), &magic, 4);
  b[4] = std::byte{1};
  std::memcpy(b.data() + 8, &seq, 4);
  std::memcpy(b.data() + 20, &volume, 4);
  const std::uint16_t length = 750;
  std::memcpy(b.data() + 24, &length, 2);
  b[30] = std::byte{1};
  const std::uint32_t crc = crc32(std::span(b.data(), 60));
  std::memcpy(b.data() + 60, &crc, 4);
  return b;
}

}  // namespace

TEST(JournalExtension, ResultAndExtensionRoundTripAsOne) {
  const auto p = temp_dir() / "j.bin";
  write_two(p);
  EXPECT_EQ(std::filesystem::file_size(p), 4 * kJournalRecordSize);
  auto scan = scan_journal(p);
  ASSERT_TRUE(scan);
  EXPECT_TRUE(scan->issues.empty());
  ASSERT_EQ(scan->records.size(), 2u);
  const JournalRecord& r = scan->records[1];
  EXPECT_EQ(r.kind, RecordKind::Result);
  EXPECT_TRUE(r.extended);
  EXPECT_EQ(std::string(r.load_id.data(), 8), "PAL-0002");
  EXPECT_EQ(r.volume_cm3, 1002u);
  EXPECT_EQ(r.time_ns, 1'766'000'000'123'000'002);
  EXPECT_EQ(r.offset_mm[0], -12);
  EXPECT_EQ(r.rotation_01deg, -35);
  EXPECT_EQ(r.overhang_mm[1], 25);
  EXPECT_EQ(r.legal, 1);
  EXPECT_EQ(r.rounded_mm[2], 1500);
  EXPECT_EQ(r.trigger_count, 42u);
  const JournalState s = replay(*scan);
  ASSERT_EQ(s.unacked.size(), 2u);
  EXPECT_EQ(std::string(s.unacked[0].load_id.data()), "PAL-0001");
}

// The pair is one write: cut after the result (64 of 128 bytes) or inside the extension, it is
// torn as one record would be: never trusted, the file cut back to before the result.
TEST(JournalExtension, ATornPairAtTheTailIsCutOffWhole) {
  for (const std::uintmax_t cut : {3 * kJournalRecordSize, 3 * kJournalRecordSize + 20}) {
    const auto p = temp_dir() / "j.bin";
    write_two(p);
    std::filesystem::resize_file(p, cut);
    auto scan = scan_journal(p);
    ASSERT_TRUE(scan);
    ASSERT_EQ(scan->issues.size(), 1u) << cut;
    EXPECT_TRUE(scan->issues[0].torn);
    EXPECT_EQ(scan->issues[0].offset, 2 * kJournalRecordSize);
    EXPECT_NE(scan->issues[0].what.find("torn record (" + std::to_string(cut - 2 * kJournalRecordSize) + " of 128 bytes"),
              std::string::npos)
        << scan->issues[0].what;
    ASSERT_EQ(scan->records.size(), 1u);
    EXPECT_EQ(scan->good_bytes, 2 * kJournalRecordSize);
    EXPECT_EQ(replay(*scan).last_sequence, 1u);
    {
      Journal j = open_journal(p);  // cut back, and the next pair lands on a boundary
      EXPECT_EQ(j.size(), 2 * kJournalRecordSize);
      ASSERT_EQ(j.append(extended(2, "PAL-0002b"), {}, 1, 0), JournalStatus::Ok);
    }
    scan = scan_journal(p);
    EXPECT_TRUE(scan->issues.empty());
    ASSERT_EQ(scan->records.size(), 2u);
    EXPECT_EQ(std::string(scan->records[1].load_id.data()), "PAL-0002b");
  }
}

// A damaged extension in the middle costs itself: its result is kept, without it, and reported.
TEST(JournalExtension, ADamagedExtensionKeepsItsResult) {
  const auto p = temp_dir() / "j.bin";
  write_two(p);
  {
    std::fstream f(p, std::ios::in | std::ios::out | std::ios::binary);
    f.seekp(kJournalRecordSize + 15);  // inside result 1's load ID
    f.put('Z');
  }
  auto scan = scan_journal(p);
  ASSERT_TRUE(scan);
  ASSERT_EQ(scan->records.size(), 2u);
  EXPECT_EQ(scan->records[0].sequence, 1u);
  EXPECT_FALSE(scan->records[0].extended);
  EXPECT_EQ(scan->records[0].offset_mm[0], kNotKnown);
  EXPECT_TRUE(scan->records[1].extended);
  ASSERT_EQ(scan->issues.size(), 2u);
  EXPECT_NE(scan->issues[0].what.find("result 1: its extension record is missing or damaged"), std::string::npos);
  EXPECT_NE(scan->issues[1].what.find("bad checksum"), std::string::npos);
  EXPECT_FALSE(scan->issues[0].torn);
}

// A journal from before map v2 (version-1 results, no extensions) reads as it did, and new
// records appended to it read beside them.
TEST(JournalExtension, AnOldJournalStillReads) {
  const auto p = temp_dir() / "j.bin";
  {
    std::ofstream f(p, std::ios::binary);
    for (std::uint32_t s = 1; s <= 2; ++s) {
      const RecordBytes b = old_result(s, 5000 + s);
      f.write(reinterpret_cast<const char*>(b.data()), static_cast<std::streamsize>(b.size()));
    }
  }
  {
    Journal j = open_journal(p);
    ASSERT_EQ(j.append(extended(3, "NEW"), {}, 2, 0), JournalStatus::Ok);
  }
  auto scan = scan_journal(p);
  ASSERT_TRUE(scan);
  EXPECT_TRUE(scan->issues.empty());
  ASSERT_EQ(scan->records.size(), 3u);
  EXPECT_EQ(scan->records[0].volume_cm3, 5001u);
  EXPECT_EQ(scan->records[1].length_mm, 750);
  EXPECT_FALSE(scan->records[1].extended);
  EXPECT_EQ(scan->records[1].rotation_01deg, kNotKnown);
  EXPECT_TRUE(scan->records[2].extended);
  EXPECT_EQ(replay(*scan).last_sequence, 3u);
}

// A refused trigger's event: read back whole, and no part of numbering or the results to publish.
TEST(JournalExtension, EventsReadBackAndLeaveReplayAlone) {
  const auto p = temp_dir() / "j.bin";
  {
    Journal j = open_journal(p);
    ASSERT_EQ(j.append(extended(1, "A"), {}, 0, 0), JournalStatus::Ok);
    JournalRecord e;
    e.kind = RecordKind::Event;
    e.sequence = 1;
    e.time_ns = 1'766'000'000'500'000'000;
    e.trigger_count = 7;
    e.refusal = TriggerRefusal::Fault;
    e.fault_code = 3;
    e.load_id = id_of("REFUSED-1");
    ASSERT_EQ(j.append(e, {}, 1, 0), JournalStatus::Ok);
    EXPECT_EQ(j.size(), 3 * kJournalRecordSize);
  }
  auto scan = scan_journal(p);
  ASSERT_TRUE(scan);
  EXPECT_TRUE(scan->issues.empty());
  ASSERT_EQ(scan->records.size(), 2u);
  const JournalRecord& e = scan->records[1];
  EXPECT_EQ(e.kind, RecordKind::Event);
  EXPECT_EQ(e.refusal, TriggerRefusal::Fault);
  EXPECT_EQ(e.fault_code, 3);
  EXPECT_EQ(e.trigger_count, 7u);
  EXPECT_EQ(std::string(e.load_id.data()), "REFUSED-1");
  const JournalState s = replay(*scan);
  EXPECT_EQ(s.last_sequence, 1u);
  EXPECT_EQ(s.unacked.size(), 1u);
}

// Rotation copies the unacknowledged results with their extensions.
TEST(JournalExtension, RotationCarriesTheExtensions) {
  const auto p = temp_dir() / "j.bin";
  Journal j = open_journal(p, 5 * kJournalRecordSize);
  const JournalRecord pending[] = {extended(1, "KEEP-1"), extended(2, "KEEP-2")};
  ASSERT_EQ(j.append(pending[0], {}, 0, 0), JournalStatus::Ok);
  ASSERT_EQ(j.append(pending[1], std::span(pending, 1), 1, 0), JournalStatus::Ok);
  ASSERT_EQ(j.append(extended(3, "THIRD"), pending, 2, 0), JournalStatus::Ok);  // 6 records: past 5, rotated
  EXPECT_EQ(j.size(), (1 + 2 * 2 + 2) * kJournalRecordSize);                    // checkpoint, two pairs, the new pair
  EXPECT_EQ(std::filesystem::file_size(p), j.size());
  auto scan = scan_journal(p);
  ASSERT_TRUE(scan);
  EXPECT_TRUE(scan->issues.empty());
  const JournalState s = replay(*scan);
  ASSERT_EQ(s.unacked.size(), 3u);
  EXPECT_EQ(std::string(s.unacked[0].load_id.data()), "KEEP-1");
  EXPECT_EQ(std::string(s.unacked[1].load_id.data()), "KEEP-2");
  EXPECT_EQ(s.unacked[1].overhang_mm[1], 25);
}
