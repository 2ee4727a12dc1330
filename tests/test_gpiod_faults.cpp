// The light barrier when the beam misbehaves, against the emulated libgpiod: chatter at 1 kHz for a
// second, and a beam stuck on (docs/reliability.md, "Faults").
#include "gpiod_support.hpp"

#include <fcntl.h>
#include <gtest/gtest.h>
#include <poll.h>
#include <unistd.h>

#include <algorithm>
#include <array>
#include <atomic>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <string>
#include <thread>
#include <vector>

namespace palvol::gpiod_test {
namespace {

using GpiodBarrierFaults = GpiodTriggerTest;

// fd 2 into a file while it lives (the log writes there).
class StderrCapture {
 public:
  StderrCapture() : path_(std::filesystem::temp_directory_path() / ("palvol-gpiod-log-" + std::to_string(::getpid()))) {
    saved_ = ::dup(STDERR_FILENO);
    const int fd = ::open(path_.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0600);
    ::dup2(fd, STDERR_FILENO);
    ::close(fd);
  }
  ~StderrCapture() {
    ::dup2(saved_, STDERR_FILENO);
    ::close(saved_);
    std::filesystem::remove(path_);
  }
  StderrCapture(const StderrCapture&) = delete;
  StderrCapture& operator=(const StderrCapture&) = delete;
  [[nodiscard]] std::string text() const {
    std::ifstream f(path_);
    return {std::istreambuf_iterator<char>(f), std::istreambuf_iterator<char>()};
  }

 private:
  std::filesystem::path path_;
  int saved_ = -1;
};

std::size_t count(const std::string& text, const std::string& what) {
  std::size_t n = 0;
  for (std::size_t at = 0; (at = text.find(what, at)) != std::string::npos; at += what.size()) ++n;
  return n;
}

// A beam that chatters at 1 kHz for a second as the pallet comes and again as it goes, edges in
// real time while the backend reads them: one present and one gone, each at its burst's first edge.
TEST_F(GpiodBarrierFaults, ChatterAt1kHzForASecondIsOnePresentAndOneGone) {
  auto s = barrier_only();
  s.debounce = 50ms;
  // A feeding thread that stalls for most of the debounce time is a beam that paused: its burst is
  // rightly confirmed. Such a run proves nothing and is tried again.
  for (int attempt = 0; attempt < 3; ++attempt) {
    GpiodTrigger trig(s);
    ASSERT_TRUE(trig.start());
    std::atomic<bool> done{false};
    std::atomic<std::int64_t> longest_gap{0};
    std::array<std::int64_t, 2> first{};
    std::thread beam([&] {
      for (int burst = 0; burst < 2; ++burst) {
        const int settle = burst == 0 ? 1 : 0;  // present, then gone
        std::int64_t last = 0;
        for (int i = 0; i < 2000; ++i) {  // 0.5 ms per level: 1 kHz
          const std::int64_t t = now_ns();
          if (i == 0) first[static_cast<std::size_t>(burst)] = t;
          if (last != 0) longest_gap = std::max<std::int64_t>(longest_gap, t - last);
          last = t;
          edge(kBarrier, i % 2 == 0 ? settle : 1 - settle, t);
          std::this_thread::sleep_for(500us);
        }
        edge(kBarrier, settle, now_ns());  // and holds
        std::this_thread::sleep_for(200ms);
      }
      done = true;
    });
    std::vector<TriggerEvent> got;
    TriggerEvent e;
    while (!done)
      if (trig.wait(e, 20ms) == TriggerWait::Event) got.push_back(e);
    beam.join();
    const auto rest = drain(trig, 100ms);
    got.insert(got.end(), rest.begin(), rest.end());
    trig.stop();
    if (longest_gap > 40 * kMs) continue;
    ASSERT_EQ(got.size(), 2u);
    EXPECT_EQ(got[0].kind, Kind::PalletPresent);
    EXPECT_EQ(got[0].timestamp_ns, first[0]);
    EXPECT_EQ(got[1].kind, Kind::PalletGone);
    EXPECT_EQ(got[1].timestamp_ns, first[1]);
    return;
  }
  GTEST_SKIP() << "the feeding thread stalled over 40 ms in three runs: no steady chatter to test";
}

// A beam stuck on (a pallet left in it, a blocked receiver): one present, then nothing, with wait()
// answering on time, and one warning after stuck_after (poll_fd() wakes the daemon for it); when it
// clears, a notice, and the gone and the next pallet come as usual.
TEST_F(GpiodBarrierFaults, ABarrierStuckOnIsOnePresentAndNothingMoreUntilItClears) {
  auto s = barrier_only();
  s.stuck_after = 500ms;
  GpiodTrigger trig(s);
  ASSERT_TRUE(trig.start());
  StderrCapture log;
  const std::int64_t t0 = now_ns() - 100 * kMs;
  edge(kBarrier, 1, t0);
  auto got = drain(trig);
  ASSERT_EQ(got.size(), 1u);
  EXPECT_EQ(got[0].kind, Kind::PalletPresent);
  TriggerEvent e;
  for (int i = 0; i < 10; ++i) {
    const std::int64_t t = now_ns();
    ASSERT_EQ(trig.wait(e, 100ms), TriggerWait::Timeout);
    EXPECT_LT(now_ns() - t, 400 * kMs);  // bounded: 100 ms and a loaded machine's scheduling
    EXPECT_TRUE(trig.pallet_present());
  }
  const std::string stuck = log.text();
  EXPECT_EQ(count(stuck, ": a pallet left in it or the beam blocked"), 1u) << stuck;
  EXPECT_NE(stuck.find(": interrupted for 0."), std::string::npos) << stuck;  // 0.5 s and the wait's lateness
  const std::int64_t t1 = now_ns();
  edge(kBarrier, 0, t1);
  edge(kBarrier, 1, t1 + 50 * kMs);
  got = drain(trig, 100ms);
  ASSERT_EQ(got.size(), 2u);
  EXPECT_EQ(got[0].kind, Kind::PalletGone);
  EXPECT_EQ(got[0].timestamp_ns, t1);
  EXPECT_EQ(got[1].kind, Kind::PalletPresent);
  EXPECT_EQ(got[1].timestamp_ns, t1 + 50 * kMs);
  EXPECT_EQ(count(log.text(), "gpiochip0:17: clear again"), 1u) << log.text();
}

// The timer behind poll_fd() also falls due for the warning, so a daemon that waits on it hears it.
TEST_F(GpiodBarrierFaults, PollFdWakesForAStuckBarrier) {
  auto s = barrier_only();
  s.stuck_after = 200ms;
  GpiodTrigger trig(s);
  ASSERT_TRUE(trig.start());
  edge(kBarrier, 1, now_ns());
  ASSERT_EQ(drain(trig).size(), 1u);
  pollfd p{trig.poll_fd(), POLLIN, 0};
  EXPECT_EQ(::poll(&p, 1, 1000), 1);
}

}  // namespace
}  // namespace palvol::gpiod_test
