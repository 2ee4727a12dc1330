// An emulated libgpiod 1.6 at its call boundary: the machine has no /dev/gpiochip* and the kernel
// no gpio-sim, so the test executable links this library ahead of libgpiod and the backend's
// gpiod_* calls bind here (test_gpiod_trigger checks that they do). Only the calls the backend
// makes are defined, with the header's own signatures, so a mismatch fails to compile.
//
// Each line requested for events gets a non-blocking pipe: fake_gpiod_set_line() writes a
// gpiod_line_event into it, the backend polls the read end as it would the kernel's line fd and
// reads it back with gpiod_line_event_read_multiple(). Nothing on the event and value paths
// allocates, so the backend's no-allocation test holds with the fake in the loop.
#include "fake_gpiod.h"

#include <gpiod.h>

#include <fcntl.h>
#include <unistd.h>

#include <array>
#include <cerrno>
#include <cstdint>
#include <cstdio>
#include <cstring>
#include <ctime>
#include <memory>
#include <mutex>
#include <string>
#include <vector>

struct gpiod_chip {
  unsigned index;
};

struct gpiod_line {
  unsigned chip_index = 0;
  unsigned offset = 0;
  int physical = 0;
  enum class Mode { Free, Events, Output } mode = Mode::Free;
  gpiod_chip* fetched_by = nullptr;  // the handle gpiod_chip_get_line() gave it to last
  gpiod_chip* owner = nullptr;       // the handle that requested it
  bool active_low = false;
  int read_fd = -1, write_fd = -1;
  char consumer[32] = {};
  int out_value = 0;
  std::array<std::int64_t, 256> out_t{};
  std::array<int, 256> out_v{};
  int out_n = 0;
};

struct gpiod_chip_iter {
  std::vector<gpiod_chip*> chips;
  std::size_t next = 0;
  gpiod_chip* current = nullptr;
};

namespace {

struct FakeChip {
  std::string name, label;
  std::vector<gpiod_line> lines;  // sized once: the backend keeps pointers into it
};

std::mutex g_mutex;
std::vector<std::unique_ptr<FakeChip>> g_chips;

std::int64_t mono_ns() {
  timespec ts{};
  clock_gettime(CLOCK_MONOTONIC, &ts);
  return static_cast<std::int64_t>(ts.tv_sec) * 1'000'000'000 + ts.tv_nsec;
}

void record_output(gpiod_line* l, int v) {
  l->out_value = v;
  if (l->out_n < static_cast<int>(l->out_t.size())) {
    l->out_t[static_cast<std::size_t>(l->out_n)] = mono_ns();
    l->out_v[static_cast<std::size_t>(l->out_n)] = v;
    ++l->out_n;
  }
}

void release_locked(gpiod_line* l) {
  if (l->read_fd >= 0) ::close(l->read_fd);
  if (l->write_fd >= 0) ::close(l->write_fd);
  l->read_fd = l->write_fd = -1;
  l->mode = gpiod_line::Mode::Free;
  l->owner = nullptr;
  l->consumer[0] = '\0';
}

gpiod_line* find_line(unsigned chip, unsigned offset) {
  if (chip >= g_chips.size() || offset >= g_chips[chip]->lines.size()) return nullptr;
  return &g_chips[chip]->lines[offset];
}

int request_locked(gpiod_line* l, const char* consumer, int flags, gpiod_line::Mode mode) {
  if (l->owner != nullptr) {
    errno = EBUSY;
    return -1;
  }
  if (mode == gpiod_line::Mode::Events) {
    int fds[2];
    if (::pipe2(fds, O_NONBLOCK | O_CLOEXEC) != 0) return -1;
    l->read_fd = fds[0];
    l->write_fd = fds[1];
  }
  l->mode = mode;
  l->owner = l->fetched_by;
  l->active_low = (flags & GPIOD_LINE_REQUEST_FLAG_ACTIVE_LOW) != 0;
  std::snprintf(l->consumer, sizeof l->consumer, "%s", consumer != nullptr ? consumer : "?");
  return 0;
}

}  // namespace

// ---- the control API ---------------------------------------------------------------------------

extern "C" int fake_gpiod_add_chip(const char* label, unsigned num_lines) {
  std::lock_guard lock(g_mutex);
  auto c = std::make_unique<FakeChip>();
  const unsigned index = static_cast<unsigned>(g_chips.size());
  c->name = "gpiochip" + std::to_string(index);
  c->label = label;
  c->lines.resize(num_lines);
  for (unsigned i = 0; i < num_lines; ++i) {
    c->lines[i].chip_index = index;
    c->lines[i].offset = i;
  }
  g_chips.push_back(std::move(c));
  return static_cast<int>(index);
}

extern "C" void fake_gpiod_reset(void) {
  std::lock_guard lock(g_mutex);
  for (auto& c : g_chips)
    for (auto& l : c->lines) release_locked(&l);
  g_chips.clear();
}

extern "C" int fake_gpiod_set_line(unsigned chip, unsigned offset, int physical_level, int64_t timestamp_ns) {
  std::lock_guard lock(g_mutex);
  gpiod_line* l = find_line(chip, offset);
  if (l == nullptr) return -1;
  const int level = physical_level != 0 ? 1 : 0;
  const bool changed = level != l->physical;
  l->physical = level;
  if (!changed || l->mode != gpiod_line::Mode::Events) return 0;
  gpiod_line_event ev{};
  ev.ts.tv_sec = static_cast<time_t>(timestamp_ns / 1'000'000'000);
  ev.ts.tv_nsec = static_cast<long>(timestamp_ns % 1'000'000'000);
  const int logical = level ^ (l->active_low ? 1 : 0);
  ev.event_type = logical != 0 ? GPIOD_LINE_EVENT_RISING_EDGE : GPIOD_LINE_EVENT_FALLING_EDGE;
  return ::write(l->write_fd, &ev, sizeof ev) == static_cast<ssize_t>(sizeof ev) ? 1 : -1;
}

extern "C" int fake_gpiod_output_history(unsigned chip, unsigned offset, int64_t* t_ns, int* values, int max) {
  std::lock_guard lock(g_mutex);
  gpiod_line* l = find_line(chip, offset);
  if (l == nullptr) return -1;
  for (int i = 0; i < l->out_n && i < max; ++i) {
    t_ns[i] = l->out_t[static_cast<std::size_t>(i)];
    values[i] = l->out_v[static_cast<std::size_t>(i)];
  }
  return l->out_n;
}

extern "C" int fake_gpiod_line_requested(unsigned chip, unsigned offset) {
  std::lock_guard lock(g_mutex);
  gpiod_line* l = find_line(chip, offset);
  if (l == nullptr) return -1;
  return l->mode != gpiod_line::Mode::Free ? 1 : 0;
}

// ---- libgpiod ----------------------------------------------------------------------------------

struct gpiod_chip* gpiod_chip_open_lookup(const char* descr) {
  std::lock_guard lock(g_mutex);
  const std::string d = descr != nullptr ? descr : "";
  for (unsigned i = 0; i < g_chips.size(); ++i) {
    const FakeChip& c = *g_chips[i];
    if (d == c.name || d == "/dev/" + c.name || d == std::to_string(i) || d == c.label) return new gpiod_chip{i};
  }
  errno = ENOENT;
  return nullptr;
}

void gpiod_chip_close(struct gpiod_chip* chip) {
  if (chip == nullptr) return;
  {
    std::lock_guard lock(g_mutex);
    if (chip->index < g_chips.size())
      for (auto& l : g_chips[chip->index]->lines) {
        if (l.owner == chip) release_locked(&l);
        if (l.fetched_by == chip) l.fetched_by = nullptr;
      }
  }
  delete chip;
}

const char* gpiod_chip_name(struct gpiod_chip* chip) {
  std::lock_guard lock(g_mutex);
  return g_chips[chip->index]->name.c_str();
}

const char* gpiod_chip_label(struct gpiod_chip* chip) {
  std::lock_guard lock(g_mutex);
  return g_chips[chip->index]->label.c_str();
}

unsigned int gpiod_chip_num_lines(struct gpiod_chip* chip) {
  std::lock_guard lock(g_mutex);
  return static_cast<unsigned>(g_chips[chip->index]->lines.size());
}

struct gpiod_line* gpiod_chip_get_line(struct gpiod_chip* chip, unsigned int offset) {
  std::lock_guard lock(g_mutex);
  gpiod_line* l = find_line(chip->index, offset);
  if (l == nullptr) {
    errno = EINVAL;
    return nullptr;
  }
  l->fetched_by = chip;
  return l;
}

int gpiod_line_request_both_edges_events_flags(struct gpiod_line* line, const char* consumer, int flags) {
  std::lock_guard lock(g_mutex);
  return request_locked(line, consumer, flags, gpiod_line::Mode::Events);
}

int gpiod_line_request_output_flags(struct gpiod_line* line, const char* consumer, int flags, int default_val) {
  std::lock_guard lock(g_mutex);
  if (request_locked(line, consumer, flags, gpiod_line::Mode::Output) != 0) return -1;
  line->out_n = 0;
  record_output(line, default_val != 0 ? 1 : 0);
  return 0;
}

int gpiod_line_request_output(struct gpiod_line* line, const char* consumer, int default_val) {
  return gpiod_line_request_output_flags(line, consumer, 0, default_val);
}

void gpiod_line_release(struct gpiod_line* line) {
  std::lock_guard lock(g_mutex);
  release_locked(line);
}

const char* gpiod_line_consumer(struct gpiod_line* line) {
  std::lock_guard lock(g_mutex);
  return line->mode == gpiod_line::Mode::Free ? nullptr : line->consumer;
}

int gpiod_line_event_get_fd(struct gpiod_line* line) {
  std::lock_guard lock(g_mutex);
  if (line->mode != gpiod_line::Mode::Events) {
    errno = EPERM;
    return -1;
  }
  return line->read_fd;
}

int gpiod_line_event_read_multiple(struct gpiod_line* line, struct gpiod_line_event* events, unsigned int num_events) {
  int fd;
  {
    std::lock_guard lock(g_mutex);
    if (line->mode != gpiod_line::Mode::Events) {
      errno = EPERM;
      return -1;
    }
    fd = line->read_fd;
  }
  // Each event went in with one write of its own size, so a read returns whole events.
  const ssize_t n = ::read(fd, events, num_events * sizeof *events);
  if (n < 0) return -1;
  return static_cast<int>(static_cast<std::size_t>(n) / sizeof *events);
}

int gpiod_line_event_read(struct gpiod_line* line, struct gpiod_line_event* event) {
  return gpiod_line_event_read_multiple(line, event, 1) == 1 ? 0 : -1;
}

int gpiod_line_get_value(struct gpiod_line* line) {
  std::lock_guard lock(g_mutex);
  switch (line->mode) {
    case gpiod_line::Mode::Free: errno = EPERM; return -1;
    case gpiod_line::Mode::Output: return line->out_value;
    case gpiod_line::Mode::Events: return line->physical ^ (line->active_low ? 1 : 0);
  }
  return -1;
}

int gpiod_line_set_value(struct gpiod_line* line, int value) {
  std::lock_guard lock(g_mutex);
  if (line->mode != gpiod_line::Mode::Output) {
    errno = EPERM;
    return -1;
  }
  record_output(line, value != 0 ? 1 : 0);
  return 0;
}

struct gpiod_chip_iter* gpiod_chip_iter_new(void) {
  std::lock_guard lock(g_mutex);
  auto* it = new gpiod_chip_iter;
  for (unsigned i = 0; i < g_chips.size(); ++i) it->chips.push_back(new gpiod_chip{i});
  return it;
}

struct gpiod_chip* gpiod_chip_iter_next(struct gpiod_chip_iter* iter) {
  if (iter->current != nullptr) gpiod_chip_close(iter->current);  // as libgpiod does
  iter->current = iter->next < iter->chips.size() ? iter->chips[iter->next++] : nullptr;
  return iter->current;
}

void gpiod_chip_iter_free(struct gpiod_chip_iter* iter) {
  if (iter == nullptr) return;
  if (iter->current != nullptr) gpiod_chip_close(iter->current);
  for (std::size_t i = iter->next; i < iter->chips.size(); ++i) delete iter->chips[i];
  delete iter;
}
