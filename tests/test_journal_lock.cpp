// The journal's lock (journal_lock.hpp): a second holder is refused with the lock file and the
// holder's pid named; the lock of a process killed with SIGKILL is gone (the kernel drops it), so
// its stale lock file does not block the next start.
#include "journal_lock.hpp"

#include <gtest/gtest.h>

#include <sys/wait.h>
#include <unistd.h>

#include <csignal>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>

using namespace palvol;
using namespace palvol::daemon;

namespace {

std::filesystem::path temp_dir() {
  auto d = std::filesystem::temp_directory_path() / ("palvol-journal-lock-" + std::to_string(::getpid()) + "-" +
                                                     ::testing::UnitTest::GetInstance()->current_test_info()->name());
  std::filesystem::remove_all(d);
  std::filesystem::create_directories(d);
  return d;
}

std::string read_text(const std::filesystem::path& p) {
  std::ifstream in(p);
  std::stringstream s;
  s << in.rdbuf();
  return s.str();
}

// A child that takes the lock on `journal`, reports through `ready`, and waits to be killed.
pid_t hold_in_child(const std::filesystem::path& journal) {
  int ready[2];
  EXPECT_EQ(::pipe(ready), 0);
  const pid_t pid = ::fork();
  if (pid == 0) {
    auto lock = lock_journal(journal);
    const char ok = lock ? '1' : '0';
    (void)!::write(ready[1], &ok, 1);
    for (;;) ::pause();
  }
  ::close(ready[1]);
  char ok = 0;
  EXPECT_EQ(::read(ready[0], &ok, 1), 1);
  ::close(ready[0]);
  EXPECT_EQ(ok, '1');
  return pid;
}

void kill_child(pid_t pid) {
  ::kill(pid, SIGKILL);
  int status = 0;
  ::waitpid(pid, &status, 0);
  EXPECT_TRUE(WIFSIGNALED(status));
}

}  // namespace

TEST(JournalLock, BesideTheJournal) {
  EXPECT_EQ(journal_lock_path("/var/lib/palvol/journal.bin"), std::filesystem::path("/var/lib/palvol/journal.bin.lock"));
}

TEST(JournalLock, HolderWritesItsPid) {
  const auto journal = temp_dir() / "journal.bin";
  auto lock = lock_journal(journal);
  ASSERT_TRUE(lock) << lock.error().message;
  EXPECT_EQ(read_text(journal_lock_path(journal)), std::to_string(::getpid()) + "\n");
  EXPECT_FALSE(std::filesystem::exists(journal)) << "the lock must not create the journal";
}

TEST(JournalLock, SecondHolderRefusedWithTheHoldersPid) {
  const auto journal = temp_dir() / "journal.bin";
  const pid_t holder = hold_in_child(journal);
  auto second = lock_journal(journal);
  ASSERT_FALSE(second);
  const std::string& m = second.error().message;
  EXPECT_NE(m.find(journal_lock_path(journal).string()), std::string::npos) << m;
  EXPECT_NE(m.find("(pid " + std::to_string(holder) + ")"), std::string::npos) << m;
  kill_child(holder);
}

TEST(JournalLock, StaleLockOfAKilledProcessDoesNotBlock) {
  const auto journal = temp_dir() / "journal.bin";
  const pid_t holder = hold_in_child(journal);
  kill_child(holder);
  ASSERT_EQ(read_text(journal_lock_path(journal)), std::to_string(holder) + "\n") << "the killed holder's file stays";
  auto lock = lock_journal(journal);
  ASSERT_TRUE(lock) << lock.error().message;
  EXPECT_EQ(read_text(journal_lock_path(journal)), std::to_string(::getpid()) + "\n");
}

TEST(JournalLock, ReleasedWhenTheDescriptorCloses) {
  const auto journal = temp_dir() / "journal.bin";
  {
    auto first = lock_journal(journal);
    ASSERT_TRUE(first);
  }
  auto again = lock_journal(journal);
  EXPECT_TRUE(again) << again.error().message;
}

TEST(JournalLock, MissingDirectoryNamed) {
  const auto journal = temp_dir() / "no-such-dir" / "journal.bin";
  auto lock = lock_journal(journal);
  ASSERT_FALSE(lock);
  EXPECT_NE(lock.error().message.find(journal_lock_path(journal).string()), std::string::npos) << lock.error().message;
}
