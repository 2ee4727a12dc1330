// Logging for the daemon, the device backends and the tools (docs/config.md, "The log"). One
// line per call, formatted into a fixed stack buffer and written to stderr with a single
// write(2), so it never allocates and lines from several threads never interleave. Still: log
// state changes (a camera went away, came back, a fault), never once per frame.
//
// Under systemd, stderr is the journal: each line is "<N>category: text" with N the level's
// syslog priority, which journald reads and strips (the unit supplies the identifier). Anywhere
// else a line is "identity: category: text", with "warning: " or "error: " after the identity
// for those levels.
#pragma once

#include <cstddef>
#include <cstdint>
#include <optional>
#include <string_view>

namespace palvol {

// The syslog priorities (sd-daemon(3)) journald files the lines under.
enum class LogLevel : std::uint8_t { Error = 3, Warning = 4, Notice = 5, Info = 6, Debug = 7 };

// The part of the appliance a line is about; its name starts the line's text.
enum class LogCategory : std::uint8_t {
  Daemon,       // palvold's start, stop, signals, results
  Config,       // reading and checking configuration files
  Cycle,        // the measuring cycle
  Journal,      // the measurement journal
  Modbus,       // the PLC's Modbus TCP and RTU links
  Camera,       // depth cameras and their streams (V4L2, OpenNI2)
  Usb,          // USB identity and hot-plug
  Trigger,      // the light barrier and the camera trigger output
  Replay,       // recorded captures played back as cameras
  Calibration,  // the calibration file and commissioning
  Capture,      // captures and evidence written to disk
  Tool,         // the palvol command-line tool
};

// printf-style. Lines longer than kLogLineMax bytes are cut and end in "..."; a newline in the
// text becomes a space, so one call is one journal entry.
void log(LogCategory category, LogLevel level, const char* fmt, ...) __attribute__((format(printf, 3, 4)));

inline constexpr std::size_t kLogLineMax = 512;  // bytes written per line, the newline included

// Lines at a level above this one (less severe) are dropped; the default is Info. Any thread.
void set_log_level(LogLevel max_level);
[[nodiscard]] LogLevel log_level();
// Whether a line at `level` would be written: for a caller that must build its arguments first.
[[nodiscard]] bool log_enabled(LogLevel level);

// "error", "warning", "notice", "info", "debug" (lower case, as log_level_name() writes them).
[[nodiscard]] std::optional<LogLevel> parse_log_level(std::string_view name);
[[nodiscard]] const char* log_level_name(LogLevel level);
[[nodiscard]] const char* log_category_name(LogCategory category);

// The name that starts a plain line ("palvold"); the default is the program's name. It is not
// copied: pass a string that lives as long as the process (a literal). Also looks again whether
// stderr is the journal ($JOURNAL_STREAM against fstat(2) of fd 2), which is otherwise decided at
// the first line: call it at start-up, and again after redirecting fd 2. nullptr restores the
// default name.
void set_log_identity(const char* identity);

}  // namespace palvol
