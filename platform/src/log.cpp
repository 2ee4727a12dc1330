#include "palvol/platform/log.hpp"

#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <cerrno>
#include <cstdarg>
#include <cstdio>
#include <cstdlib>

namespace palvol {
namespace {

std::atomic<int> g_max_level{static_cast<int>(LogLevel::Info)};
std::atomic<const char*> g_identity{nullptr};

enum Output : int { kUndecided, kPlain, kJournal };
std::atomic<int> g_output{kUndecided};

// systemd connects stdout and stderr of a service to the journal and sets $JOURNAL_STREAM to
// "<device>:<inode>" of that stream (systemd.exec(5)). fd 2 is the journal only while it is still
// that stream: a child whose stderr was redirected inherits the variable but not the stream.
bool stderr_is_journal() {
  const char* env = std::getenv("JOURNAL_STREAM");
  if (env == nullptr || *env == '\0') return false;
  char* end = nullptr;
  errno = 0;
  const unsigned long long dev = std::strtoull(env, &end, 10);
  if (end == env || *end != ':') return false;
  const char* ino_text = end + 1;
  const unsigned long long ino = std::strtoull(ino_text, &end, 10);
  if (end == ino_text || *end != '\0' || errno == ERANGE) return false;
  struct stat st {};
  if (::fstat(STDERR_FILENO, &st) != 0) return false;
  return static_cast<unsigned long long>(st.st_dev) == dev && static_cast<unsigned long long>(st.st_ino) == ino;
}

int output() {
  int out = g_output.load(std::memory_order_relaxed);
  if (out == kUndecided) {
    // Several threads may decide at once; they decide the same.
    out = stderr_is_journal() ? kJournal : kPlain;
    g_output.store(out, std::memory_order_relaxed);
  }
  return out;
}

const char* identity() {
  const char* id = g_identity.load(std::memory_order_relaxed);
  return id != nullptr ? id : program_invocation_short_name;
}

__attribute__((format(printf, 3, 0))) void vlog(LogCategory category, LogLevel level, const char* fmt, va_list args) {
  if (!log_enabled(level)) return;
  const int saved_errno = errno;  // a caller may log and then report errno
  char line[kLogLineMax];
  constexpr std::size_t kLast = sizeof line - 1;  // where the newline goes at the most
  int n = 0;
  if (output() == kJournal) {
    n = std::snprintf(line, sizeof line, "<%d>%s: ", static_cast<int>(level), log_category_name(category));
  } else {
    const char* severity = level == LogLevel::Error ? "error: " : level == LogLevel::Warning ? "warning: " : "";
    n = std::snprintf(line, sizeof line, "%s: %s%s: ", identity(), severity, log_category_name(category));
  }
  const std::size_t text = n < 0 ? 0 : std::min(static_cast<std::size_t>(n), kLast);
  // vsnprintf writes at most up to line[kLast - 1] and its terminator into line[kLast].
  const int m = std::vsnprintf(line + text, sizeof line - text, fmt, args);
  const std::size_t wanted = m < 0 ? 0 : static_cast<std::size_t>(m);
  std::size_t end = text + std::min(wanted, kLast - text);
  if (text + wanted > kLast) {
    // Cut: the end says so. The prefix is far shorter than the line, so the dots land in the text.
    for (std::size_t i = kLast - 3; i < kLast; ++i) line[i] = '.';
    end = kLast;
  }
  for (std::size_t i = text; i < end; ++i)
    if (line[i] == '\n' || line[i] == '\r') line[i] = ' ';
  line[end++] = '\n';
  // One write: a pipe or the journal's stream socket keeps a line this short whole, so lines from
  // several threads do not interleave.
  ssize_t w = 0;
  do {
    w = ::write(STDERR_FILENO, line, end);
  } while (w < 0 && errno == EINTR);
  errno = saved_errno;
}

}  // namespace

void set_log_level(LogLevel max_level) { g_max_level.store(static_cast<int>(max_level), std::memory_order_relaxed); }

LogLevel log_level() { return static_cast<LogLevel>(g_max_level.load(std::memory_order_relaxed)); }

bool log_enabled(LogLevel level) { return static_cast<int>(level) <= g_max_level.load(std::memory_order_relaxed); }

std::optional<LogLevel> parse_log_level(std::string_view name) {
  for (const LogLevel l : {LogLevel::Error, LogLevel::Warning, LogLevel::Notice, LogLevel::Info, LogLevel::Debug})
    if (name == log_level_name(l)) return l;
  return std::nullopt;
}

const char* log_level_name(LogLevel level) {
  switch (level) {
    case LogLevel::Error: return "error";
    case LogLevel::Warning: return "warning";
    case LogLevel::Notice: return "notice";
    case LogLevel::Info: return "info";
    case LogLevel::Debug: return "debug";
  }
  return "?";
}

const char* log_category_name(LogCategory category) {
  switch (category) {
    case LogCategory::Daemon: return "daemon";
    case LogCategory::Config: return "config";
    case LogCategory::Cycle: return "cycle";
    case LogCategory::Journal: return "journal";
    case LogCategory::Modbus: return "modbus";
    case LogCategory::Camera: return "camera";
    case LogCategory::Usb: return "usb";
    case LogCategory::Trigger: return "trigger";
    case LogCategory::Replay: return "replay";
    case LogCategory::Calibration: return "calibration";
    case LogCategory::Capture: return "capture";
    case LogCategory::Tool: return "tool";
  }
  return "?";
}

void set_log_identity(const char* name) {
  g_identity.store(name, std::memory_order_relaxed);
  g_output.store(stderr_is_journal() ? kJournal : kPlain, std::memory_order_relaxed);
}

void log(LogCategory category, LogLevel level, const char* fmt, ...) {
  va_list args;
  va_start(args, fmt);
  vlog(category, level, fmt, args);
  va_end(args);
}

}  // namespace palvol
