// The logger as a reader of its lines sees them: fd 2 redirected to a pipe, the plain form and the
// journal's, level filtering, cut lines, whole lines from several threads, the level names.
#include "palvol/platform/log.hpp"
#include "palvol/platform/unique_fd.hpp"

#include <gtest/gtest.h>

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cerrno>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <string>
#include <thread>
#include <vector>

using palvol::log;
using palvol::LogCategory;
using palvol::LogLevel;
using palvol::UniqueFd;

namespace {

// fd 2 goes to a pipe while the fixture lives; read() returns what was written since.
class LogTest : public ::testing::Test {
 protected:
  void SetUp() override {
    int fds[2];
    ASSERT_EQ(::pipe2(fds, O_CLOEXEC), 0) << std::strerror(errno);
    read_end_.reset(fds[0]);
    UniqueFd write_end(fds[1]);
    ASSERT_EQ(::fcntl(read_end_.get(), F_SETFL, O_NONBLOCK), 0);
    saved_stderr_.reset(::dup(STDERR_FILENO));
    ASSERT_TRUE(saved_stderr_);
    ASSERT_EQ(::dup2(write_end.get(), STDERR_FILENO), STDERR_FILENO);
    ::unsetenv("JOURNAL_STREAM");
    palvol::set_log_identity("palvol-test");
    palvol::set_log_level(LogLevel::Info);
  }
  void TearDown() override {
    ::dup2(saved_stderr_.get(), STDERR_FILENO);
    ::unsetenv("JOURNAL_STREAM");
    palvol::set_log_identity(nullptr);
    palvol::set_log_level(LogLevel::Info);
  }

  std::string read() {
    std::string out;
    char buf[4096];
    for (;;) {
      const ssize_t n = ::read(read_end_.get(), buf, sizeof buf);
      if (n <= 0) break;
      out.append(buf, static_cast<std::size_t>(n));
    }
    return out;
  }

  // $JOURNAL_STREAM as systemd would set it for the stream fd 2 is now.
  static void point_journal_stream_at_stderr() {
    struct stat st {};
    ASSERT_EQ(::fstat(STDERR_FILENO, &st), 0);
    const std::string v = std::to_string(st.st_dev) + ":" + std::to_string(st.st_ino);
    ::setenv("JOURNAL_STREAM", v.c_str(), 1);
  }

 private:
  UniqueFd read_end_, saved_stderr_;
};

TEST_F(LogTest, PlainLinesStartWithTheIdentityAndNameTheSeverity) {
  log(LogCategory::Camera, LogLevel::Info, "left: streaming %dx%d", 640, 480);
  EXPECT_EQ(read(), "palvol-test: camera: left: streaming 640x480\n");
  log(LogCategory::Camera, LogLevel::Notice, "left: back");
  EXPECT_EQ(read(), "palvol-test: camera: left: back\n");
  log(LogCategory::Usb, LogLevel::Warning, "right: not attached");
  EXPECT_EQ(read(), "palvol-test: warning: usb: right: not attached\n");
  log(LogCategory::Journal, LogLevel::Error, "%s: write failed", "/var/lib/palvol/journal.bin");
  EXPECT_EQ(read(), "palvol-test: error: journal: /var/lib/palvol/journal.bin: write failed\n");
  palvol::set_log_level(LogLevel::Debug);
  log(LogCategory::Modbus, LogLevel::Debug, "client connected");
  EXPECT_EQ(read(), "palvol-test: modbus: client connected\n");
}

TEST_F(LogTest, LinesAboveTheLevelAreDropped) {
  palvol::set_log_level(LogLevel::Warning);
  EXPECT_EQ(palvol::log_level(), LogLevel::Warning);
  EXPECT_FALSE(palvol::log_enabled(LogLevel::Notice));
  EXPECT_TRUE(palvol::log_enabled(LogLevel::Warning));
  log(LogCategory::Cycle, LogLevel::Info, "dropped");
  log(LogCategory::Cycle, LogLevel::Notice, "dropped");
  log(LogCategory::Cycle, LogLevel::Debug, "dropped");
  EXPECT_EQ(read(), "");
  log(LogCategory::Cycle, LogLevel::Warning, "kept");
  log(LogCategory::Cycle, LogLevel::Error, "kept");
  EXPECT_EQ(read(), "palvol-test: warning: cycle: kept\npalvol-test: error: cycle: kept\n");

  palvol::set_log_level(LogLevel::Error);
  log(LogCategory::Cycle, LogLevel::Warning, "dropped");
  EXPECT_EQ(read(), "");

  // The default is Info: debug lines are off.
  palvol::set_log_level(LogLevel::Info);
  log(LogCategory::Cycle, LogLevel::Debug, "dropped");
  log(LogCategory::Cycle, LogLevel::Info, "kept");
  EXPECT_EQ(read(), "palvol-test: cycle: kept\n");
}

TEST_F(LogTest, TheJournalGetsThePriorityPrefixAndNoIdentity) {
  point_journal_stream_at_stderr();
  palvol::set_log_identity("palvol-test");  // looks at stderr again
  palvol::set_log_level(LogLevel::Debug);
  log(LogCategory::Trigger, LogLevel::Error, "light barrier %s: cannot read line events", "gpiochip0:17");
  log(LogCategory::Trigger, LogLevel::Warning, "w");
  log(LogCategory::Trigger, LogLevel::Notice, "n");
  log(LogCategory::Trigger, LogLevel::Info, "i");
  log(LogCategory::Trigger, LogLevel::Debug, "d");
  EXPECT_EQ(read(),
            "<3>trigger: light barrier gpiochip0:17: cannot read line events\n"
            "<4>trigger: w\n<5>trigger: n\n<6>trigger: i\n<7>trigger: d\n");
}

TEST_F(LogTest, AnotherStreamThanJournalStreamIsPlain) {
  // A child of the service whose stderr was redirected inherits the variable, not the stream.
  struct stat st {};
  ASSERT_EQ(::fstat(STDERR_FILENO, &st), 0);
  const std::string other = std::to_string(st.st_dev) + ":" + std::to_string(st.st_ino + 1);
  ::setenv("JOURNAL_STREAM", other.c_str(), 1);
  palvol::set_log_identity("palvol-test");
  log(LogCategory::Daemon, LogLevel::Warning, "plain");
  EXPECT_EQ(read(), "palvol-test: warning: daemon: plain\n");

  for (const char* bad : {"", "12", ":34", "12:", "12:34x", "x:y"}) {
    ::setenv("JOURNAL_STREAM", bad, 1);
    palvol::set_log_identity("palvol-test");
    log(LogCategory::Daemon, LogLevel::Info, "plain");
    EXPECT_EQ(read(), "palvol-test: daemon: plain\n") << "JOURNAL_STREAM=\"" << bad << "\"";
  }
}

TEST_F(LogTest, LongLinesAreCutAndSayItNewlinesBecomeSpaces) {
  const std::string prefix = "palvol-test: tool: ";
  // Exactly kLogLineMax bytes with the newline: whole.
  const std::string fits(palvol::kLogLineMax - 1 - prefix.size(), 'a');
  log(LogCategory::Tool, LogLevel::Info, "%s", fits.c_str());
  EXPECT_EQ(read(), prefix + fits + "\n");
  // One byte more: cut, ending in "...".
  log(LogCategory::Tool, LogLevel::Info, "%sb", fits.c_str());
  const std::string cut = read();
  ASSERT_EQ(cut.size(), palvol::kLogLineMax);
  EXPECT_EQ(cut, prefix + fits.substr(0, fits.size() - 3) + "...\n");
  // Far longer: still one line of the same size.
  const std::string huge(5000, 'x');
  log(LogCategory::Tool, LogLevel::Error, "%s", huge.c_str());
  const std::string cut2 = read();
  ASSERT_EQ(cut2.size(), palvol::kLogLineMax);
  EXPECT_EQ(cut2.rfind("palvol-test: error: tool: xxx", 0), 0u);
  EXPECT_EQ(cut2.substr(cut2.size() - 6), "xx...\n");

  log(LogCategory::Tool, LogLevel::Info, "two\nlines\r\n");
  EXPECT_EQ(read(), prefix + "two lines  \n");
}

TEST_F(LogTest, ThreadsWriteWholeLines) {
  constexpr int kThreads = 4, kLines = 100;
  std::vector<std::thread> threads;
  for (int t = 0; t < kThreads; ++t)
    threads.emplace_back([t] {
      for (int i = 0; i < kLines; ++i) log(LogCategory::Camera, LogLevel::Info, "thread %d line %03d", t, i);
    });
  for (auto& th : threads) th.join();
  const std::string all = read();  // 400 lines of ~40 bytes: far below the pipe's 64 KiB
  int lines = 0;
  std::size_t start = 0;
  for (std::size_t nl = all.find('\n'); nl != std::string::npos; start = nl + 1, nl = all.find('\n', start)) {
    const std::string line = all.substr(start, nl - start);
    int t = -1, i = -1;
    ASSERT_EQ(std::sscanf(line.c_str(), "palvol-test: camera: thread %d line %d", &t, &i), 2) << line;
    ASSERT_EQ(line.size(), std::string("palvol-test: camera: thread 0 line 000").size()) << line;
    ++lines;
  }
  EXPECT_EQ(start, all.size());
  EXPECT_EQ(lines, kThreads * kLines);
}

TEST_F(LogTest, ErrnoIsKept) {
  errno = ENOSPC;
  log(LogCategory::Journal, LogLevel::Error, "x");
  EXPECT_EQ(errno, ENOSPC);
  (void)read();
}

TEST_F(LogTest, TheDefaultIdentityIsTheProgramName) {
  palvol::set_log_identity(nullptr);
  log(LogCategory::Daemon, LogLevel::Info, "hello");
  EXPECT_EQ(read(), std::string(program_invocation_short_name) + ": daemon: hello\n");
}

TEST(LogLevels, NamesParseBackAndNothingElseDoes) {
  for (const LogLevel l : {LogLevel::Error, LogLevel::Warning, LogLevel::Notice, LogLevel::Info, LogLevel::Debug}) {
    const auto parsed = palvol::parse_log_level(palvol::log_level_name(l));
    ASSERT_TRUE(parsed.has_value()) << palvol::log_level_name(l);
    EXPECT_EQ(*parsed, l);
  }
  EXPECT_EQ(palvol::parse_log_level("error"), LogLevel::Error);
  EXPECT_EQ(palvol::parse_log_level("warning"), LogLevel::Warning);
  EXPECT_EQ(palvol::parse_log_level("notice"), LogLevel::Notice);
  EXPECT_EQ(palvol::parse_log_level("info"), LogLevel::Info);
  EXPECT_EQ(palvol::parse_log_level("debug"), LogLevel::Debug);
  for (const char* bad : {"", "Info", "INFO", "warn", "err", "info ", "6", "critical"})
    EXPECT_FALSE(palvol::parse_log_level(bad).has_value()) << '"' << bad << '"';
  // The journal's priorities.
  EXPECT_EQ(static_cast<int>(LogLevel::Error), 3);
  EXPECT_EQ(static_cast<int>(LogLevel::Warning), 4);
  EXPECT_EQ(static_cast<int>(LogLevel::Notice), 5);
  EXPECT_EQ(static_cast<int>(LogLevel::Info), 6);
  EXPECT_EQ(static_cast<int>(LogLevel::Debug), 7);
}

TEST(LogLevels, CategoriesHaveDistinctNames) {
  std::vector<std::string> names;
  for (int c = 0; c <= static_cast<int>(LogCategory::Tool); ++c) {
    const std::string name = palvol::log_category_name(static_cast<LogCategory>(c));
    EXPECT_NE(name, "?");
    for (const auto& n : names) EXPECT_NE(n, name);
    names.push_back(name);
  }
}

}  // namespace
