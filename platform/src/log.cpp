#include "palvol/platform/log.hpp"

#include <atomic>
#include <cstdarg>
#include <cstdio>
#include <unistd.h>

namespace palvol {
namespace {
std::atomic<int> g_max_level{static_cast<int>(LogLevel::Info)};
}

void set_log_level(LogLevel max_level) { g_max_level.store(static_cast<int>(max_level), std::memory_order_relaxed); }

void log(LogLevel level, const char* fmt, ...) {
  if (static_cast<int>(level) > g_max_level.load(std::memory_order_relaxed)) return;
  char line[512];
  int n = std::snprintf(line, sizeof line, "<%d>", static_cast<int>(level));
  va_list args;
  va_start(args, fmt);
  const int m = std::vsnprintf(line + n, sizeof line - static_cast<std::size_t>(n) - 1, fmt, args);
  va_end(args);
  if (m > 0) n += m;
  if (n > static_cast<int>(sizeof line) - 2) n = static_cast<int>(sizeof line) - 2;
  line[n++] = '\n';
  // One write: lines from several threads do not interleave (pipes and the journal keep it whole).
  [[maybe_unused]] const ssize_t w = ::write(STDERR_FILENO, line, static_cast<std::size_t>(n));
}

}  // namespace palvol
