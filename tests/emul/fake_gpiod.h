// Control side of the emulated libgpiod (tests/emul/fake_gpiod.cpp). The library defines the
// gpiod_* functions the light-barrier backend calls, with /usr/include/gpiod.h's signatures, over
// chips that exist only in memory; a test creates chips, moves line levels at chosen timestamps
// (each change of a line requested for events becomes a line event on a poll-able pipe) and reads
// back what an output line was set to.
#pragma once

#include <stdint.h>

#ifdef __cplusplus
extern "C" {
#endif

// A chip named "gpiochipN" (N returned, counting from 0 since the last reset) with `num_lines`
// lines, all physically low. Also found by "/dev/gpiochipN", "N" and its label.
int fake_gpiod_add_chip(const char* label, unsigned num_lines);

// Removes every chip and closes every line's descriptors. Release the lines (stop the trigger) first.
void fake_gpiod_reset(void);

// Sets the physical level of a line. When the line is requested for events and the level changes,
// queues an event stamped `timestamp_ns` whose type is the edge of the *logical* level (active-low
// inverts, as the kernel does). Returns 1 when an event was queued, 0 when only the level was set,
// -1 for a chip or offset that does not exist.
int fake_gpiod_set_line(unsigned chip, unsigned offset, int physical_level, int64_t timestamp_ns);

// What an output line was set to, in order: the request's initial value, then every
// gpiod_line_set_value(), each with the CLOCK_MONOTONIC ns at which it happened. Returns the
// number of entries (up to `max` are copied), -1 for a line that does not exist.
int fake_gpiod_output_history(unsigned chip, unsigned offset, int64_t* t_ns, int* values, int max);

// 1 while the line is requested (events or output), 0 when free, -1 when it does not exist.
int fake_gpiod_line_requested(unsigned chip, unsigned offset);

#ifdef __cplusplus
}
#endif
