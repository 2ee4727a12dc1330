// The light barrier through libgpiod 1.6 (the v1 character-device API). The kernel's v1 line
// events have no debounce, so the debounce is done here, from the events' own timestamps: a level
// counts once the line has held it for `debounce`, and the event carries the first edge of the
// burst. There is no thread: wait() reads the edges and confirms them, and shortens its poll so a
// confirmation that falls due inside its timeout is made on time. Nothing allocates after start().
#include "palvol/hal/gpiod_trigger.hpp"

#include "palvol/platform/clock.hpp"
#include "palvol/platform/log.hpp"
#include "palvol/platform/unique_fd.hpp"

#include <gpiod.h>
#include <poll.h>
#include <sys/epoll.h>
#include <sys/timerfd.h>
#include <unistd.h>

#include <algorithm>
#include <array>
#include <cerrno>
#include <cmath>
#include <cstdlib>
#include <cstring>
#include <limits>
#include <string>
#include <utility>

namespace palvol {
namespace {

constexpr std::int64_t kMaxOutputPulseNs = 100'000'000;  // wait() blocks for the pulse: keep it short
constexpr unsigned kEventBatch = 16;                     // the v1 kernel queue holds 16 events per line
constexpr std::size_t kQueueCapacity = 16;
constexpr std::int64_t kNever = std::numeric_limits<std::int64_t>::max();

std::int64_t to_ns(std::chrono::nanoseconds d) { return d.count(); }

// One requested line and the chip handle it came from (libgpiod owns the line through the chip).
struct Line {
  gpiod_chip* chip = nullptr;
  gpiod_line* line = nullptr;
  int fd = -1;       // event fd; -1 for the output line
  std::string name;  // "gpiochip0:17", for log lines

  void release() {
    if (line != nullptr) gpiod_line_release(line);
    if (chip != nullptr) gpiod_chip_close(chip);
    line = nullptr;
    chip = nullptr;
    fd = -1;
  }
};

// The debounce of one line, in logical levels (active = barrier interrupted).
struct Debouncer {
  bool stable = false;        // the confirmed level
  bool pending = false;       // edges seen since, not yet confirmed
  bool level = false;         // the level after the latest edge
  std::int64_t first_ns = 0;  // the burst's first edge
  std::int64_t last_ns = 0;   // its latest edge

  // An edge to `to` at `t`. When it ends a burst that had held its level for the debounce time
  // (the burst is confirmed before this edge starts a new one) returns true with the change.
  bool on_edge(bool to, std::int64_t t, std::int64_t debounce_ns, bool& changed_to, std::int64_t& changed_at) {
    bool confirmed = false;
    if (pending && t - last_ns >= debounce_ns) confirmed = settle(changed_to, changed_at);
    if (!pending) {
      if (to == stable) return confirmed;  // a repeated edge of the level we are at
      pending = true;
      first_ns = t;
    }
    level = to;
    last_ns = t;
    return confirmed;
  }

  // The time has passed `now`: a burst whose last edge is a debounce time old is confirmed.
  bool on_time(std::int64_t now, std::int64_t debounce_ns, bool& changed_to, std::int64_t& changed_at) {
    if (!pending || now - last_ns < debounce_ns) return false;
    return settle(changed_to, changed_at);
  }

  [[nodiscard]] std::int64_t due_ns(std::int64_t debounce_ns) const { return pending ? last_ns + debounce_ns : kNever; }

 private:
  // A burst that ends where it started (a pulse shorter than the debounce time) changes nothing.
  bool settle(bool& changed_to, std::int64_t& changed_at) {
    pending = false;
    if (level == stable) return false;
    stable = level;
    changed_to = level;
    changed_at = first_ns;
    return true;
  }
};

std::string list_chips() {
  gpiod_chip_iter* it = gpiod_chip_iter_new();
  if (it == nullptr) return std::string("cannot list the GPIO chips: ") + std::strerror(errno);
  std::string found;
  for (gpiod_chip* c = gpiod_chip_iter_next(it); c != nullptr; c = gpiod_chip_iter_next(it)) {
    if (!found.empty()) found += ", ";
    found +=
        std::string(gpiod_chip_name(c)) + " [" + gpiod_chip_label(c) + ", " + std::to_string(gpiod_chip_num_lines(c)) + " lines]";
  }
  gpiod_chip_iter_free(it);
  return found.empty() ? "found no GPIO chip" : "found " + found;
}

enum class Direction : std::uint8_t { InputEvents, Output };

Result<> open_line(Line& l, const GpioLineSettings& s, const char* role, const char* consumer, Direction dir) {
  if (s.chip.empty()) return fail(std::string(role) + ": no GPIO chip given (chip = \"gpiochip0\", a path or a label)");
  errno = 0;
  l.chip = gpiod_chip_open_lookup(s.chip.c_str());
  if (l.chip == nullptr) {
    const int e = errno;
    if (e == EACCES || e == EPERM)
      return fail(std::string(role) + ": " + s.chip + ": " + std::strerror(e) +
                  " (the daemon's user needs read/write access to /dev/gpiochipN: the palvol udev rule, docs/hardware.md)");
    return fail(std::string(role) + ": " + s.chip + ": no such GPIO chip (" + list_chips() + ")");
  }
  const std::string chip_name = gpiod_chip_name(l.chip);
  const unsigned lines = gpiod_chip_num_lines(l.chip);
  if (s.offset >= lines)
    return fail(std::string(role) + ": offset " + std::to_string(s.offset) + " is out of range: " + chip_name + " [" +
                gpiod_chip_label(l.chip) + "] has " + std::to_string(lines) + " lines (offsets 0.." +
                std::to_string(lines == 0 ? 0 : lines - 1) + ")");
  l.name = chip_name + ":" + std::to_string(s.offset);
  l.line = gpiod_chip_get_line(l.chip, s.offset);
  if (l.line == nullptr) return fail(std::string(role) + ": " + l.name + ": " + std::strerror(errno));
  const int flags = s.active_low ? GPIOD_LINE_REQUEST_FLAG_ACTIVE_LOW : 0;
  const int rc = dir == Direction::InputEvents ? gpiod_line_request_both_edges_events_flags(l.line, consumer, flags)
                                               : gpiod_line_request_output_flags(l.line, consumer, flags, 0);
  if (rc != 0) {
    const int e = errno;
    gpiod_line* line = l.line;
    l.line = nullptr;  // not ours to release
    if (e == EBUSY) {
      const char* user = gpiod_line_consumer(line);
      return fail(std::string(role) + ": " + l.name + " is busy: requested by '" + (user != nullptr ? user : "?") + "'");
    }
    return fail(std::string(role) + ": " + l.name + ": cannot request the line: " + std::strerror(e));
  }
  if (dir == Direction::InputEvents) {
    l.fd = gpiod_line_event_get_fd(l.line);
    if (l.fd < 0) return fail(std::string(role) + ": " + l.name + ": no event descriptor: " + std::strerror(errno));
  }
  return {};
}

bool same_line(const GpioLineSettings& a, const GpioLineSettings& b) { return a.chip == b.chip && a.offset == b.offset; }

}  // namespace

struct GpiodTrigger::State {
  Line barrier, second, output;
  bool has_second = false, has_output = false;
  Debouncer d1, d2;
  std::int64_t debounce_ns = 0, pulse_ns = 0, second_timeout_ns = 0;
  double spacing_m = 0;
  std::int64_t stuck_ns = 0;       // stuck_after; 0 = never
  std::int64_t present_since = 0;  // the barrier's last confirmed interruption
  bool stuck_logged = false;

  UniqueFd epoll_fd;
  UniqueFd timer_fd;  // armed at the next confirmation, so poll_fd() wakes a caller that waits on it
  std::int64_t timer_armed_ns = 0;
  std::array<pollfd, 3> fds{};
  nfds_t nfds = 0;

  // v1 line events are CLOCK_MONOTONIC since Linux 5.7, CLOCK_REALTIME before: decided at the
  // first event by which clock it is near, then converted with the offset taken then.
  bool clock_known = false;
  std::int64_t clock_offset_ns = 0;

  // The PalletPresent waiting for the second barrier, and that barrier's last active edge (for
  // when its confirmation is processed before the first barrier's).
  bool held = false;
  TriggerEvent held_event{};
  std::int64_t second_active_ns = std::numeric_limits<std::int64_t>::min();

  std::array<TriggerEvent, kQueueCapacity> queue{};
  std::size_t head = 0, count = 0;
  std::uint32_t dropped = 0;
  bool failed = false;
  std::atomic<bool> present{false};

  ~State() {
    if (has_output && output.line != nullptr) gpiod_line_set_value(output.line, 0);
    barrier.release();
    second.release();
    output.release();
  }

  void push(const TriggerEvent& e) {
    if (count == queue.size()) {
      ++dropped;
      log(LogCategory::Trigger, LogLevel::Warning,
          "light barrier %s: event queue full, %s dropped (%u so far): wait() is not called often enough", barrier.name.c_str(),
          trigger_kind_name(e.kind), dropped);
      return;
    }
    queue[(head + count) % queue.size()] = e;
    ++count;
  }

  bool pop(TriggerEvent& out) {
    if (count == 0) return false;
    out = queue[head];
    head = (head + 1) % queue.size();
    --count;
    return true;
  }

  std::int64_t to_monotonic(const timespec& ts) {
    const std::int64_t t = static_cast<std::int64_t>(ts.tv_sec) * 1'000'000'000 + ts.tv_nsec;
    if (!clock_known) {
      const std::int64_t mono = monotonic_ns();
      const std::int64_t real = realtime_ns();
      if (std::llabs(t - real) < std::llabs(t - mono)) {
        clock_offset_ns = real - mono;
        log(LogCategory::Trigger, LogLevel::Warning,
            "light barrier %s: the kernel stamps line events with CLOCK_REALTIME (Linux < 5.7); converting them "
            "to CLOCK_MONOTONIC (a clock step while running shifts them)",
            barrier.name.c_str());
      }
      clock_known = true;
    }
    return t - clock_offset_ns;
  }

  float speed(std::int64_t t1, std::int64_t t2) const {
    return static_cast<float>(spacing_m / (static_cast<double>(t2 - t1) * 1e-9));
  }

  // The output line: active for pulse_ns, measured on the monotonic clock. Blocks wait() for the
  // pulse (at most 100 ms, checked at start), which keeps it exact without a thread or a timer.
  void pulse_camera() {
    if (gpiod_line_set_value(output.line, 1) != 0) {
      log(LogCategory::Trigger, LogLevel::Error, "camera trigger %s: cannot set the line: %s", output.name.c_str(),
          std::strerror(errno));
      return;
    }
    const std::int64_t end = monotonic_ns() + pulse_ns;
    const timespec until{static_cast<time_t>(end / 1'000'000'000), static_cast<long>(end % 1'000'000'000)};
    while (::clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME, &until, nullptr) == EINTR) {}
    if (gpiod_line_set_value(output.line, 0) != 0)
      log(LogCategory::Trigger, LogLevel::Error, "camera trigger %s: cannot reset the line: %s", output.name.c_str(),
          std::strerror(errno));
  }

  void release_held() {
    if (!held) return;
    held = false;
    log(LogCategory::Trigger, LogLevel::Warning, "light barrier: the second barrier %s did not see the pallet in time: no speed",
        second.name.c_str());
    push(held_event);
  }

  // A beam interrupted for stuck_ns: said once, since no pallet can be seen until it clears.
  void check_stuck(std::int64_t now) {
    if (stuck_ns <= 0 || stuck_logged || !present.load(std::memory_order_relaxed) || now - present_since < stuck_ns) return;
    stuck_logged = true;
    log(LogCategory::Trigger, LogLevel::Warning,
        "light barrier %s: interrupted for %.1f s: a pallet left in it or the beam blocked; no pallet is seen until it clears",
        barrier.name.c_str(), static_cast<double>(now - present_since) * 1e-9);
  }

  void barrier_changed(bool active, std::int64_t t) {
    present.store(active, std::memory_order_relaxed);
    if (active) present_since = t;
    if (!active && stuck_logged) {
      stuck_logged = false;
      log(LogCategory::Trigger, LogLevel::Notice, "light barrier %s: clear again", barrier.name.c_str());
    }
    if (!active) {
      release_held();  // the pallet left before the second barrier saw it: deliver in order
      push(TriggerEvent{TriggerEvent::Kind::PalletGone, t, TriggerEvent::Source::Barrier,
                        std::numeric_limits<float>::quiet_NaN()});
      return;
    }
    if (has_output) pulse_camera();
    TriggerEvent e{TriggerEvent::Kind::PalletPresent, t, TriggerEvent::Source::Barrier, std::numeric_limits<float>::quiet_NaN()};
    if (!has_second) {
      push(e);
    } else if (second_active_ns > t && second_active_ns - t <= second_timeout_ns) {
      e.speed_mps = speed(t, second_active_ns);
      second_active_ns = std::numeric_limits<std::int64_t>::min();
      push(e);
    } else {
      held = true;
      held_event = e;
    }
  }

  void second_changed(bool active, std::int64_t t) {
    if (!active) return;
    if (held && t > held_event.timestamp_ns) {
      held = false;
      held_event.speed_mps = speed(held_event.timestamp_ns, t);
      push(held_event);
    } else {
      second_active_ns = t;
    }
  }

  // Reads what the kernel queued on one line into `edges` (monotonic ns, level); false on a read
  // error (logged).
  struct Edge {
    std::int64_t t;
    bool to;
  };
  using Edges = std::array<Edge, kEventBatch>;
  bool read_edges(Line& l, Edges& edges, unsigned& n) {
    std::array<gpiod_line_event, kEventBatch> ev{};
    const int got = gpiod_line_event_read_multiple(l.line, ev.data(), kEventBatch);
    if (got < 0) {
      log(LogCategory::Trigger, LogLevel::Error, "light barrier %s: cannot read line events: %s", l.name.c_str(),
          std::strerror(errno));
      return false;
    }
    n = static_cast<unsigned>(got);
    for (unsigned i = 0; i < n; ++i) edges[i] = Edge{to_monotonic(ev[i].ts), ev[i].event_type == GPIOD_LINE_EVENT_RISING_EDGE};
    return true;
  }

  // Replays both lines' edges in timestamp order, confirming whatever fell due before each one:
  // what the two barriers mean together (speed, a pallet that left before the second barrier saw
  // it) depends on the order things happened in, not on the order the descriptors were read.
  void apply(const Edges& e1, unsigned n1, const Edges& e2, unsigned n2) {
    unsigned i1 = 0, i2 = 0;
    while (i1 < n1 || i2 < n2) {
      const bool first = i2 >= n2 || (i1 < n1 && e1[i1].t <= e2[i2].t);
      const Edge& e = first ? e1[i1++] : e2[i2++];
      advance_to(e.t);
      bool changed_to = false;
      std::int64_t at = 0;
      if ((first ? d1 : d2).on_edge(e.to, e.t, debounce_ns, changed_to, at))
        first ? barrier_changed(changed_to, at) : second_changed(changed_to, at);
    }
  }

  // Confirms, in the order they fell due, every debounce and the held event's timeout up to `t`.
  void advance_to(std::int64_t t) {
    for (;;) {
      const std::int64_t due1 = d1.due_ns(debounce_ns);
      const std::int64_t due2 = has_second ? d2.due_ns(debounce_ns) : kNever;
      const std::int64_t due_held = held ? held_event.timestamp_ns + second_timeout_ns : kNever;
      const std::int64_t due = std::min({due1, due2, due_held});
      if (due == kNever || due > t) return;
      bool changed_to = false;
      std::int64_t at = 0;
      if (due == due1) {
        if (d1.on_time(due, debounce_ns, changed_to, at)) barrier_changed(changed_to, at);
      } else if (due == due2) {  // before the held timeout on a tie: the speed wins
        if (d2.on_time(due, debounce_ns, changed_to, at)) second_changed(changed_to, at);
      } else {
        release_held();
      }
    }
  }

  [[nodiscard]] std::int64_t next_due() const {
    std::int64_t due = d1.due_ns(debounce_ns);
    if (has_second) due = std::min(due, d2.due_ns(debounce_ns));
    if (held) due = std::min(due, held_event.timestamp_ns + second_timeout_ns);
    if (stuck_ns > 0 && !stuck_logged && present.load(std::memory_order_relaxed)) due = std::min(due, present_since + stuck_ns);
    return due;
  }

  void arm_timer(std::int64_t due) {
    if (due == timer_armed_ns) return;
    itimerspec spec{};  // all zero disarms
    if (due != kNever) {
      const std::int64_t at = std::max<std::int64_t>(due, 1);
      spec.it_value = {static_cast<time_t>(at / 1'000'000'000), static_cast<long>(at % 1'000'000'000)};
    }
    if (::timerfd_settime(timer_fd.get(), TFD_TIMER_ABSTIME, &spec, nullptr) == 0) timer_armed_ns = due;
  }

  void fail_once(const char* what) {
    if (!failed) log(LogCategory::Trigger, LogLevel::Error, "light barrier %s: %s", barrier.name.c_str(), what);
    failed = true;
  }
};

GpiodTrigger::GpiodTrigger(GpiodTriggerSettings settings) : settings_(std::move(settings)) {}
GpiodTrigger::~GpiodTrigger() = default;

std::unique_ptr<Trigger> make_gpiod_trigger(GpiodTriggerSettings settings) {
  return std::make_unique<GpiodTrigger>(std::move(settings));
}

Result<> GpiodTrigger::start() {
  stop();
  const auto& cfg = settings_;
  if (cfg.debounce.count() < 0) return fail("light barrier: debounce must not be negative");
  if (cfg.second_barrier) {
    if (!(cfg.barrier_spacing_m > 0) || !std::isfinite(cfg.barrier_spacing_m))
      return fail(
          "light barrier: second_barrier needs barrier_spacing_m > 0 (the distance between the barriers "
          "in metres), got " +
          std::to_string(cfg.barrier_spacing_m));
    if (cfg.second_barrier_timeout.count() <= 0) return fail("light barrier: second_barrier_timeout must be positive");
    if (same_line(*cfg.second_barrier, cfg.barrier))
      return fail("light barrier: second_barrier is the same line as barrier (" + cfg.barrier.chip + ":" +
                  std::to_string(cfg.barrier.offset) + ")");
  }
  if (cfg.stuck_after.count() < 0) return fail("light barrier: stuck_after must be 0 (never) or positive");
  if (cfg.camera_output) {
    const std::int64_t pulse = to_ns(cfg.output_pulse);
    if (pulse <= 0 || pulse > kMaxOutputPulseNs)
      return fail("camera trigger: output_pulse must be within 1 us .. 100 ms, got " + std::to_string(cfg.output_pulse.count()) +
                  " us");
    if (same_line(*cfg.camera_output, cfg.barrier) || (cfg.second_barrier && same_line(*cfg.camera_output, *cfg.second_barrier)))
      return fail("camera trigger: camera_output is the same line as a barrier (" + cfg.camera_output->chip + ":" +
                  std::to_string(cfg.camera_output->offset) + ")");
  }

  auto st = std::make_unique<State>();
  st->debounce_ns = to_ns(cfg.debounce);
  st->pulse_ns = to_ns(cfg.output_pulse);
  st->second_timeout_ns = to_ns(cfg.second_barrier_timeout);
  st->stuck_ns = to_ns(cfg.stuck_after);
  st->spacing_m = cfg.barrier_spacing_m;
  PALVOL_CHECK(open_line(st->barrier, cfg.barrier, "light barrier", "palvol-barrier", Direction::InputEvents));
  if (cfg.second_barrier) {
    st->has_second = true;
    PALVOL_CHECK(open_line(st->second, *cfg.second_barrier, "second light barrier", "palvol-barrier2", Direction::InputEvents));
  }
  if (cfg.camera_output) {
    st->has_output = true;
    PALVOL_CHECK(open_line(st->output, *cfg.camera_output, "camera trigger", "palvol-camera-trigger", Direction::Output));
  }

  // The initial state: a pallet standing in the barrier at start is present, without an event
  // (it is not a new pass; the cycle decides what to do with it).
  const int v1 = gpiod_line_get_value(st->barrier.line);
  if (v1 < 0) return fail("light barrier: " + st->barrier.name + ": cannot read the line: " + std::strerror(errno));
  st->d1.stable = v1 == 1;
  st->present.store(v1 == 1);
  st->present_since = monotonic_ns();
  if (st->has_second) {
    const int v2 = gpiod_line_get_value(st->second.line);
    if (v2 < 0) return fail("second light barrier: " + st->second.name + ": cannot read the line: " + std::strerror(errno));
    st->d2.stable = v2 == 1;
  }

  st->timer_fd.reset(::timerfd_create(CLOCK_MONOTONIC, TFD_NONBLOCK | TFD_CLOEXEC));
  st->epoll_fd.reset(::epoll_create1(EPOLL_CLOEXEC));
  if (!st->timer_fd || !st->epoll_fd) return fail(std::string("light barrier: timerfd/epoll: ") + std::strerror(errno));
  for (int fd : {st->barrier.fd, st->has_second ? st->second.fd : -1, st->timer_fd.get()}) {
    if (fd < 0) continue;
    epoll_event ev{};
    ev.events = EPOLLIN;
    ev.data.fd = fd;
    if (::epoll_ctl(st->epoll_fd.get(), EPOLL_CTL_ADD, fd, &ev) != 0)
      return fail(std::string("light barrier: epoll_ctl: ") + std::strerror(errno));
    st->fds[st->nfds++] = pollfd{fd, POLLIN, 0};
  }
  log(LogCategory::Trigger, LogLevel::Info, "light barrier %s%s: started, %s; debounce %lld us%s%s", st->barrier.name.c_str(),
      cfg.barrier.active_low ? " (active low)" : "", v1 == 1 ? "pallet present" : "no pallet",
      static_cast<long long>(cfg.debounce.count()), st->has_second ? ", second barrier " : "",
      st->has_second ? st->second.name.c_str() : "");
  state_ = std::move(st);
  return {};
}

void GpiodTrigger::stop() { state_.reset(); }

int GpiodTrigger::poll_fd() const { return state_ ? state_->epoll_fd.get() : -1; }

bool GpiodTrigger::pallet_present() const { return state_ && state_->present.load(std::memory_order_relaxed); }

TriggerWait GpiodTrigger::wait(TriggerEvent& out, std::chrono::milliseconds timeout) {
  if (!state_) return TriggerWait::Error;
  State& s = *state_;
  if (s.pop(out)) return TriggerWait::Event;
  if (s.failed) return TriggerWait::Error;
  const std::int64_t deadline = monotonic_ns() + to_ns(timeout);
  std::int64_t poll_ns = 0;  // the first round takes only what is already there
  for (;;) {
    for (nfds_t i = 0; i < s.nfds; ++i) s.fds[i].revents = 0;
    const timespec ts{static_cast<time_t>(poll_ns / 1'000'000'000), static_cast<long>(poll_ns % 1'000'000'000)};
    if (::ppoll(s.fds.data(), s.nfds, &ts, nullptr) < 0 && errno != EINTR) {
      s.fail_once("poll failed");
      return TriggerWait::Error;
    }
    // `now` is taken before the edges are read: an edge read below that is newer than `now`
    // then cannot be overlooked by the time confirmation.
    const std::int64_t now = monotonic_ns();
    State::Edges e1{}, e2{};
    unsigned n1 = 0, n2 = 0;
    for (nfds_t i = 0; i < s.nfds; ++i) {
      const short re = s.fds[i].revents;
      if (re == 0) continue;
      if (s.fds[i].fd == s.timer_fd.get()) {
        std::uint64_t ticks = 0;
        (void)!::read(s.timer_fd.get(), &ticks, sizeof ticks);
        s.timer_armed_ns = 0;
        continue;
      }
      if ((re & (POLLERR | POLLHUP | POLLNVAL)) != 0 && (re & POLLIN) == 0) {
        s.fail_once("the line's event descriptor failed (the GPIO chip went away?)");
        return TriggerWait::Error;
      }
      const bool first = s.fds[i].fd == s.barrier.fd;
      if (!s.read_edges(first ? s.barrier : s.second, first ? e1 : e2, first ? n1 : n2)) {
        s.failed = true;
        return TriggerWait::Error;
      }
    }
    s.apply(e1, n1, e2, n2);
    s.advance_to(now);
    s.check_stuck(now);
    const std::int64_t due = s.next_due();
    s.arm_timer(due);
    if (s.pop(out)) return TriggerWait::Event;
    const std::int64_t t = monotonic_ns();
    if (t >= deadline) return TriggerWait::Timeout;
    poll_ns = std::max<std::int64_t>(0, std::min(deadline, due) - t);
  }
}

}  // namespace palvol
