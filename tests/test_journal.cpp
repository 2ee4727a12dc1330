// The journal: records round-trip with their CRC-32, a torn tail and a damaged record are found and
// skipped, replay gives back the unacknowledged results, rotation keeps them in the new file and
// loses nothing when it fails, and a file that is not a journal is refused.
#include "journal.hpp"
#include "journal_support.hpp"

#include "palvol/platform/crc32.hpp"
#include "palvol/platform/files.hpp"

#include <gtest/gtest.h>

#include <sys/resource.h>
#include <unistd.h>
#include <csignal>
#include <filesystem>
#include <fstream>

using namespace palvol;
using namespace palvol::daemon;

namespace {

// One directory per test, removed when the test ends.
struct JournalDirCleanup : ::testing::EmptyTestEventListener {
  void OnTestEnd(const ::testing::TestInfo& info) override {
    std::filesystem::remove_all(std::filesystem::temp_directory_path() /
                                ("palvol-journal-" + std::to_string(::getpid()) + "-" + info.name()));
  }
};
const bool kCleanupInstalled = [] {
  ::testing::UnitTest::GetInstance()->listeners().Append(new JournalDirCleanup);
  return true;
}();

std::filesystem::path temp_dir() {
  auto d = std::filesystem::temp_directory_path() / ("palvol-journal-" + std::to_string(::getpid()) + "-" +
                                                     ::testing::UnitTest::GetInstance()->current_test_info()->name());
  std::filesystem::remove_all(d);
  std::filesystem::create_directories(d);
  return d;
}

JournalRecord result(std::uint32_t seq) {
  JournalRecord r;
  r.kind = RecordKind::Result;
  r.sequence = seq;
  r.time_ns = 1'700'000'000'000'000'000 + seq;
  r.volume_cm3 = 67'500 + seq;
  r.length_mm = 750;
  r.width_mm = 300;
  r.height_mm = 250;
  r.valid = 1;
  r.method = 2;
  r.reasons = 0x10;
  r.compute_time_100us = 123;
  r.calibration_id = 0xCAFEF00D;
  return r;
}

JournalRecord ack(std::uint32_t seq) {
  JournalRecord r;
  r.kind = RecordKind::Ack;
  r.sequence = seq;
  return r;
}

}  // namespace

TEST(Crc32, MatchesTheIeeeCheckValue) {
  const char* s = "123456789";  // the CRC catalogue's check input; zlib and binascii give the same
  EXPECT_EQ(crc32(std::as_bytes(std::span(s, 9))), 0xCBF43926u);
}

TEST(Journal, RecordRoundTripsAndRejectsAnyFlippedBit) {
  RecordPair pair;
  ASSERT_EQ(encode(result(7), pair), 1u);  // not extended: one record
  const RecordBytes& b = pair[0];
  JournalRecord r;
  ASSERT_TRUE(decode(b, r));
  EXPECT_EQ(r.sequence, 7u);
  EXPECT_EQ(r.volume_cm3, 67'507u);
  EXPECT_EQ(r.calibration_id, 0xCAFEF00Du);
  EXPECT_EQ(r.compute_time_100us, 123);
  for (std::size_t i = 0; i < b.size(); i += 7) {
    RecordBytes c = b;
    c[i] ^= std::byte{0x01};
    EXPECT_FALSE(decode(c, r)) << "bit flip at byte " << i;
  }
}

TEST(Journal, ReplayGivesTheUnacknowledgedResults) {
  const auto p = temp_dir() / "j.bin";
  {
    Journal j = open_journal(p);
    for (std::uint32_t s = 1; s <= 3; ++s) ASSERT_EQ(j.append(result(s), {}, s - 1, 0), JournalStatus::Ok);
    ASSERT_EQ(j.append(ack(1), {}, 3, 1), JournalStatus::Ok);
    EXPECT_EQ(j.size(), 4 * kJournalRecordSize);
  }
  auto scan = scan_journal(p);
  ASSERT_TRUE(scan);
  EXPECT_TRUE(scan->issues.empty());
  const JournalState s = replay(*scan);
  EXPECT_EQ(s.last_sequence, 3u);
  EXPECT_EQ(s.last_acked, 1u);
  ASSERT_EQ(s.unacked.size(), 2u);
  EXPECT_EQ(s.unacked[0].sequence, 2u);
  EXPECT_EQ(s.unacked[1].sequence, 3u);
}

TEST(Journal, TornTailIsReportedSkippedAndCut) {
  const auto p = temp_dir() / "j.bin";
  {
    Journal j = open_journal(p);
    for (std::uint32_t s = 1; s <= 2; ++s) ASSERT_EQ(j.append(result(s), {}, s - 1, 0), JournalStatus::Ok);
  }
  std::filesystem::resize_file(p, 2 * kJournalRecordSize - 25);  // power cut in the middle of record 2
  auto scan = scan_journal(p);
  ASSERT_TRUE(scan);
  ASSERT_EQ(scan->issues.size(), 1u);
  EXPECT_EQ(scan->issues[0].offset, kJournalRecordSize);
  EXPECT_NE(scan->issues[0].what.find("torn record (39 of 64 bytes)"), std::string::npos);
  EXPECT_EQ(replay(*scan).last_sequence, 1u);  // never trusted
  {
    Journal j = open_journal(p);
    EXPECT_EQ(j.size(), kJournalRecordSize);
    ASSERT_EQ(j.append(result(2), {}, 1, 0), JournalStatus::Ok);
  }
  scan = scan_journal(p);
  EXPECT_TRUE(scan->issues.empty());
  EXPECT_EQ(scan->records.size(), 2u);
}

TEST(Journal, DamagedRecordInTheMiddleIsSkippedAndTheRestRead) {
  const auto p = temp_dir() / "j.bin";
  {
    Journal j = open_journal(p);
    for (std::uint32_t s = 1; s <= 3; ++s) ASSERT_EQ(j.append(result(s), {}, s - 1, 0), JournalStatus::Ok);
  }
  {
    std::fstream f(p, std::ios::in | std::ios::out | std::ios::binary);
    f.seekp(static_cast<std::streamoff>(kJournalRecordSize + 20));
    f.put('\x5a');
  }
  auto scan = scan_journal(p);
  ASSERT_EQ(scan->issues.size(), 1u);
  EXPECT_NE(scan->issues[0].what.find("bad checksum"), std::string::npos);
  ASSERT_EQ(scan->records.size(), 2u);
  EXPECT_EQ(scan->records[1].sequence, 3u);
}

TEST(Journal, RotationKeepsPendingResultsInTheNewFile) {
  const auto dir = temp_dir();
  const auto p = dir / "j.bin";
  Journal j = open_journal(p, 1024);  // 16 records
  std::vector<JournalRecord> pending;
  std::uint32_t acked = 0;
  for (std::uint32_t s = 1; s <= 20; ++s) {
    ASSERT_EQ(j.append(result(s), pending, s - 1, acked), JournalStatus::Ok);
    pending.push_back(result(s));
    if (s < 19) {  // 19 and 20 stay unacknowledged
      ASSERT_EQ(j.append(ack(s), std::span(pending).subspan(1), s, s), JournalStatus::Ok);
      pending.erase(pending.begin());
      acked = s;
    }
  }
  EXPECT_TRUE(std::filesystem::exists(dir / "j.bin.1"));
  EXPECT_TRUE(std::filesystem::exists(dir / "j.bin.2"));
  EXPECT_FALSE(std::filesystem::exists(dir / "j.bin.3"));  // keep_files = 2
  EXPECT_LE(std::filesystem::file_size(p), 1024u + kJournalRecordSize);
  const JournalState s = replay(*scan_journal(p));
  EXPECT_EQ(s.last_sequence, 20u);
  EXPECT_EQ(s.last_acked, 18u);
  ASSERT_EQ(s.unacked.size(), 2u);
  EXPECT_EQ(s.unacked[0].sequence, 19u);
}

// A rotation that cannot complete (its new file cannot be made) leaves the old journal in use and
// whole: the record is refused, and once the cause is gone the next append rotates.
TEST(Journal, RotationThatFailsLosesNothing) {
  const auto dir = temp_dir();
  const auto p = dir / "j.bin";
  Journal j = open_journal(p, 4 * kJournalRecordSize);
  for (std::uint32_t s = 1; s <= 4; ++s) ASSERT_EQ(j.append(result(s), {}, s - 1, 0), JournalStatus::Ok);
  std::filesystem::create_directory(dir / "j.bin.new");  // where the next file would be written
  const std::vector<JournalRecord> pending{result(1), result(2), result(3), result(4)};
  EXPECT_EQ(j.append(result(5), pending, 4, 0), JournalStatus::RotateFailed);
  EXPECT_FALSE(std::filesystem::exists(dir / "j.bin.1"));
  JournalState s = replay(*scan_journal(p));
  EXPECT_EQ(s.last_sequence, 4u);
  EXPECT_EQ(s.unacked.size(), 4u);
  std::filesystem::remove(dir / "j.bin.new");
  ASSERT_EQ(j.append(result(5), pending, 4, 0), JournalStatus::Ok);
  EXPECT_TRUE(std::filesystem::exists(dir / "j.bin.1"));
  EXPECT_FALSE(std::filesystem::exists(dir / "j.bin.new"));
  s = replay(*scan_journal(p));  // the new file alone: checkpoint, the four pending, the fifth
  EXPECT_EQ(s.last_sequence, 5u);
  EXPECT_EQ(s.unacked.size(), 5u);
  EXPECT_EQ(replay(*scan_journal(dir / "j.bin.1")).last_sequence, 4u);  // the old one, whole
}

// What a rotation cut short by a crash leaves is put right at the next open: before its rename
// (FILE.prev another name of FILE, FILE.new half written) both go; after it (FILE.prev the old
// journal) the shift is finished.
TEST(Journal, ARotationCutShortIsFinishedOrUndoneAtOpen) {
  const auto dir = temp_dir();
  const auto p = dir / "j.bin";
  {
    Journal j = open_journal(p);
    ASSERT_EQ(j.append(result(1), {}, 0, 0), JournalStatus::Ok);
  }
  std::ofstream(dir / "j.bin.1") << "older";
  std::filesystem::create_hard_link(p, dir / "j.bin.prev");
  std::ofstream(dir / "j.bin.new") << "half";
  { Journal j = open_journal(p); }
  EXPECT_FALSE(std::filesystem::exists(dir / "j.bin.prev"));
  EXPECT_FALSE(std::filesystem::exists(dir / "j.bin.new"));
  EXPECT_EQ(*palvol::read_text_file(dir / "j.bin.1"), "older");  // history untouched
  EXPECT_EQ(replay(*scan_journal(p)).last_sequence, 1u);

  std::filesystem::copy_file(p, dir / "j.bin.prev");  // the old journal, the new one in place
  { Journal j = open_journal(p); }
  EXPECT_FALSE(std::filesystem::exists(dir / "j.bin.prev"));
  EXPECT_EQ(replay(*scan_journal(dir / "j.bin.1")).last_sequence, 1u);  // it became .1
  EXPECT_EQ(*palvol::read_text_file(dir / "j.bin.2"), "older");         // and the older moved up
}

// Whatever else stands at journal.path is refused by name and left exactly as it was.
TEST(Journal, AFileThatIsNotAJournalIsRefusedAndLeftAlone) {
  const auto p = temp_dir() / "passwd";
  const std::string text = "root:x:0:0:root:/root:/bin/bash\n";
  std::ofstream(p) << text;
  auto scan = scan_journal(p);
  ASSERT_FALSE(scan);
  EXPECT_NE(scan.error().message.find("passwd: is not a palvol journal"), std::string::npos) << scan.error().message;
  EXPECT_EQ(*palvol::read_text_file(p), text);
  // A journal torn in its first record (two bytes of the magic written) is still one.
  const auto torn = temp_dir() / "torn.bin";
  std::ofstream(torn) << "PV";
  auto t = scan_journal(torn);
  ASSERT_TRUE(t) << t.error().message;
  EXPECT_EQ(t->issues.size(), 1u);
}

// Numbers are reserved in the mark, a block at a time, before they are issued; a damaged mark is
// refused, since numbering could not be proven.
TEST(Journal, SequenceMarkIsWrittenBeforeNumbersPassIt) {
  const auto dir = temp_dir();
  const auto p = dir / "j.bin";
  EXPECT_EQ(*read_sequence_mark(p), 0u);  // none yet
  Journal j = open_journal(p);
  ASSERT_EQ(j.append(result(1), {}, 0, 0), JournalStatus::Ok);
  EXPECT_EQ(*read_sequence_mark(p), kSequenceBlock);
  ASSERT_EQ(j.append(ack(1), {}, 1, 1), JournalStatus::Ok);
  ASSERT_EQ(j.append(result(kSequenceBlock), {}, 1, 1), JournalStatus::Ok);
  EXPECT_EQ(*read_sequence_mark(p), kSequenceBlock);  // still inside the block
  ASSERT_EQ(j.append(result(kSequenceBlock + 1), {}, kSequenceBlock, 1), JournalStatus::Ok);
  EXPECT_EQ(*read_sequence_mark(p), 2 * kSequenceBlock);
  {
    std::fstream f(dir / "j.bin.seq", std::ios::in | std::ios::out | std::ios::binary);
    f.seekp(5);
    f.put('\x55');
  }
  auto damaged = read_sequence_mark(p);
  ASSERT_FALSE(damaged);
  EXPECT_NE(damaged.error().message.find("j.bin.seq: the sequence mark is damaged"), std::string::npos)
      << damaged.error().message;
}

// Where numbering goes on after a restart, given the mark: from the journal's last number when it
// was read whole or only torn at its tail; above the mark when a whole record was corrupt or the
// journal is gone.
TEST(Journal, ReplayGoesOnAboveTheMarkOnlyWhenPublishedNumbersMayBeLost) {
  JournalScan scan;
  scan.records = {result(4), result(5)};
  EXPECT_EQ(replay(scan, 1000).last_sequence, 5u);  // whole
  scan.issues = {{320, "torn record (20 of 64 bytes), skipped", true}};
  EXPECT_EQ(replay(scan, 1000).last_sequence, 5u);  // torn: that one was never published
  scan.issues.push_back({128, "bad checksum, record skipped", false});
  const JournalState s = replay(scan, 1000);
  EXPECT_TRUE(s.above_mark);
  EXPECT_EQ(s.last_sequence, 1000u);
  EXPECT_EQ(s.last_readable, 5u);
  EXPECT_EQ(replay(JournalScan{}, 1000).last_sequence, 1000u);  // gone
  EXPECT_EQ(replay(JournalScan{}, 0).last_sequence, 0u);        // new
}

TEST(Journal, MissingFileIsAnEmptyJournal) {
  auto scan = scan_journal(temp_dir() / "none.bin");
  ASSERT_TRUE(scan);
  EXPECT_TRUE(scan->records.empty());
}

TEST(Journal, FailedWriteLeavesWholeRecords) {
  const auto p = temp_dir() / "j.bin";
  Journal j = open_journal(p);
  ASSERT_EQ(j.append(result(1), {}, 0, 0), JournalStatus::Ok);
  // A file-size limit 1.5 records in: the second record can only be written in part.
  std::signal(SIGXFSZ, SIG_IGN);
  rlimit old{};
  ::getrlimit(RLIMIT_FSIZE, &old);
  rlimit small = old;
  small.rlim_cur = kJournalRecordSize + kJournalRecordSize / 2;
  ASSERT_EQ(::setrlimit(RLIMIT_FSIZE, &small), 0);
  const JournalStatus s = j.append(result(2), {}, 1, 0);
  ::setrlimit(RLIMIT_FSIZE, &old);
  EXPECT_EQ(s, JournalStatus::WriteFailed);
  EXPECT_EQ(std::filesystem::file_size(p), kJournalRecordSize);  // the partial record is cut off
  ASSERT_EQ(j.append(result(2), {}, 1, 0), JournalStatus::Ok);   // and the retry lands on a boundary
  auto scan = scan_journal(p);
  EXPECT_TRUE(scan->issues.empty());
  ASSERT_EQ(scan->records.size(), 2u);
  EXPECT_EQ(scan->records[1].sequence, 2u);
}
