// The journal when the disk fails under it: write and fsync made to fail by tests/emul/fault_fs.cpp,
// linked into this test ahead of libc and switched by its control file. A record that failed
// leaves nothing behind, so the number the cycle gives the next result is that result's alone.
#include "journal.hpp"

#include <gtest/gtest.h>

#include <unistd.h>

#include <cstdlib>
#include <filesystem>
#include <fstream>

using namespace palvol::daemon;

namespace {

struct JournalFaults : ::testing::Test {
  void SetUp() override {
    dir = std::filesystem::temp_directory_path() / ("palvol-journal-faults-" + std::to_string(::getpid()) + "-" +
                                                    ::testing::UnitTest::GetInstance()->current_test_info()->name());
    std::filesystem::remove_all(dir);
    std::filesystem::create_directories(dir);
    ::setenv("PALVOL_FAULT_CONTROL", (dir / "faults").c_str(), 1);
    ::setenv("PALVOL_FAULT_PREFIX", (dir / "j.bin").c_str(), 1);
  }
  void TearDown() override {
    ::unsetenv("PALVOL_FAULT_CONTROL");
    ::unsetenv("PALVOL_FAULT_PREFIX");
    std::filesystem::remove_all(dir);
  }
  void fault(const char* text) const { std::ofstream(dir / "faults") << text; }

  std::filesystem::path dir;
};

JournalRecord result(std::uint32_t seq, std::uint32_t volume) {
  JournalRecord r;
  r.kind = RecordKind::Result;
  r.sequence = seq;
  r.volume_cm3 = volume;
  return r;
}

// The cycle retries a number whose record failed with the next pass's result (cycle.cpp).
void fails_then_retried(const JournalFaults& t, const char* fault, JournalStatus expected) {
  auto j = Journal::open(t.dir / "j.bin", 1 << 20, 2, JournalScan{});
  ASSERT_TRUE(j) << j.error().message;
  ASSERT_EQ(j->append(result(1, 100), {}, 0, 0), JournalStatus::Ok);
  t.fault(fault);
  EXPECT_EQ(j->append(result(2, 200), {}, 1, 0), expected);
  t.fault("");
  ASSERT_EQ(j->append(result(2, 201), {}, 1, 0), JournalStatus::Ok);
  ASSERT_EQ(j->append(result(3, 300), {}, 2, 0), JournalStatus::Ok);
  EXPECT_EQ(j->size(), 3 * kJournalRecordSize);
  EXPECT_EQ(std::filesystem::file_size(t.dir / "j.bin"), 3 * kJournalRecordSize);
  auto scan = scan_journal(t.dir / "j.bin");
  ASSERT_TRUE(scan) << scan.error().message;
  ASSERT_EQ(scan->records.size(), 3u);
  EXPECT_EQ(scan->records[1].sequence, 2u);
  EXPECT_EQ(scan->records[1].volume_cm3, 201u);  // the published one; the failed one is gone
  EXPECT_TRUE(scan->issues.empty());
  const JournalState s = replay(*scan);
  ASSERT_EQ(s.unacked.size(), 3u);
  EXPECT_EQ(s.unacked[1].volume_cm3, 201u);
}

TEST_F(JournalFaults, AWriteThatFailsOnAFullDiskLeavesNoRecord) {
  fails_then_retried(*this, "write=ENOSPC", JournalStatus::WriteFailed);
}

TEST_F(JournalFaults, ARecordWhoseFsyncFailsIsCutOff) { fails_then_retried(*this, "fsync=EIO", JournalStatus::SyncFailed); }

TEST_F(JournalFaults, AReadOnlyFileSystemIsAFailureAndTheJournalGoesOnAfterIt) {
  fails_then_retried(*this, "write=EROFS fsync=EROFS", JournalStatus::WriteFailed);
}

}  // namespace
