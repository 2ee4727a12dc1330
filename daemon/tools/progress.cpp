#include "progress.hpp"

#include <unistd.h>

#include <cmath>
#include <cstdio>

namespace palvol::cli {

namespace {
constexpr std::chrono::seconds kEvery{5};
}  // namespace

Progress::Progress(std::string what, std::size_t total, std::string unit)
    : what_(std::move(what)),
      unit_(std::move(unit)),
      total_(total),
      enabled_(!isatty(STDOUT_FILENO) || !isatty(STDERR_FILENO)),
      start_(Clock::now()),
      last_line_(start_) {}

void Progress::step() {
  if (!enabled_) return;
  const std::lock_guard lock(mutex_);
  ++done_;
  const Clock::time_point now = Clock::now();
  if (done_ != 1 && done_ < total_ && now - last_line_ < kEvery) return;
  last_line_ = now;
  const double elapsed = std::chrono::duration<double>(now - start_).count();
  if (done_ >= total_) {
    std::fprintf(stderr, "%s: %zu/%zu %s in %s\n", what_.c_str(), done_, total_, unit_.c_str(), duration_text(elapsed).c_str());
    return;
  }
  const double left = elapsed / static_cast<double>(done_) * static_cast<double>(total_ - done_);
  std::fprintf(stderr, "%s: %zu/%zu %s, %s, about %s left\n", what_.c_str(), done_, total_, unit_.c_str(),
               duration_text(elapsed).c_str(), duration_text(left).c_str());
}

std::string Progress::duration_text(double seconds) {
  char b[48];
  const long s = std::lround(seconds);
  if (seconds < 10)
    std::snprintf(b, sizeof b, "%.1f s", seconds);
  else if (s < 60)
    std::snprintf(b, sizeof b, "%ld s", s);
  else if (s < 3600)
    std::snprintf(b, sizeof b, "%ld min %ld s", s / 60, s % 60);
  else
    std::snprintf(b, sizeof b, "%ld h %02ld min", s / 3600, (s % 3600) / 60);
  return b;
}

}  // namespace palvol::cli
