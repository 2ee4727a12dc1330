// Logging for the daemon and the device backends. One line per call, formatted into a fixed
// stack buffer and written with a single write(2) to stderr (journald adds the time), so it never
// allocates and lines from several threads never interleave. Still: call it on state changes
// (a camera went away, came back, a fault), never once per frame.
#pragma once

#include <cstdint>

namespace palvol {

enum class LogLevel : std::uint8_t { Error = 3, Warning = 4, Info = 6, Debug = 7 };

// printf-style; lines longer than 512 bytes are cut. The "<N>" prefix is sd-daemon's priority,
// which journald reads and strips; a terminal shows it as is.
void log(LogLevel level, const char* fmt, ...) __attribute__((format(printf, 2, 3)));

// Messages at a level above this one are dropped (default Info).
void set_log_level(LogLevel max_level);

}  // namespace palvol
