// Progress of a long command for whoever cannot watch its output come: when stdout or stderr is
// not a terminal (a pipe, a log, a file), lines to stderr after the first item, then at most one
// every 5 s, and after the last:
//   palvol study sweep: 17/64 points, 12 s, about 33 s left
//   palvol study sweep: 64/64 points in 46 s
// On a terminal it prints nothing: the command's own lines show there as they come.
#pragma once

#include <chrono>
#include <cstddef>
#include <mutex>
#include <string>

namespace palvol::cli {

class Progress {
 public:
  using Clock = std::chrono::steady_clock;

  // `what` names the command ("palvol study sweep"), `unit` what is counted ("points").
  Progress(std::string what, std::size_t total, std::string unit);
  Progress(const Progress&) = delete;
  Progress& operator=(const Progress&) = delete;

  // One item done. Thread-safe: workers call it as they finish.
  void step();

  // "12 s", "3 min 20 s", "1 h 05 min".
  [[nodiscard]] static std::string duration_text(double seconds);

 private:
  std::string what_, unit_;
  std::size_t total_;
  bool enabled_;
  std::mutex mutex_;
  std::size_t done_ = 0;
  Clock::time_point start_, last_line_;
};

}  // namespace palvol::cli
