#include "palvol/hal/trigger.hpp"

#include "palvol/platform/clock.hpp"

#include <fcntl.h>
#include <poll.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>
#include <string>

namespace palvol {

const char* trigger_kind_name(TriggerEvent::Kind k) {
  switch (k) {
    case TriggerEvent::Kind::PalletPresent: return "pallet-present";
    case TriggerEvent::Kind::PalletGone: return "pallet-gone";
  }
  return "?";
}

namespace {

// What fire() writes: one record per event, far below PIPE_BUF, so writes from several threads
// never interleave and a read returns whole records.
struct SoftwareRecord {
  std::int64_t timestamp_ns;
  std::uint8_t kind;
};

}  // namespace

// The pipe exists for the object's whole life, so fire() on another thread never races with an
// fd being opened or closed; start()/stop() only switch it on and off.
SoftwareTrigger::SoftwareTrigger() {
  int fds[2];
  if (::pipe2(fds, O_NONBLOCK | O_CLOEXEC) != 0) {
    pipe_errno_ = errno;
    return;
  }
  read_fd_.reset(fds[0]);
  write_fd_.reset(fds[1]);
}

SoftwareTrigger::~SoftwareTrigger() = default;

Result<> SoftwareTrigger::start() {
  if (!read_fd_) return fail(std::string("software trigger: cannot create its pipe: ") + std::strerror(pipe_errno_));
  // Records fired while stopped are refused, but drop anything left from before a restart.
  SoftwareRecord r{};
  while (::read(read_fd_.get(), &r, sizeof r) == static_cast<ssize_t>(sizeof r)) {}
  present_.store(false, std::memory_order_relaxed);
  running_.store(true, std::memory_order_release);
  return {};
}

void SoftwareTrigger::stop() { running_.store(false, std::memory_order_release); }

int SoftwareTrigger::poll_fd() const { return running_.load(std::memory_order_acquire) ? read_fd_.get() : -1; }

bool SoftwareTrigger::fire(TriggerEvent::Kind kind) { return fire(kind, monotonic_ns()); }

bool SoftwareTrigger::fire(TriggerEvent::Kind kind, std::int64_t timestamp_ns) {
  if (!running_.load(std::memory_order_acquire) || !write_fd_) return false;
  const SoftwareRecord r{timestamp_ns, static_cast<std::uint8_t>(kind)};
  const int saved = errno;  // async-signal safety: a handler must leave errno as it found it
  const bool ok = ::write(write_fd_.get(), &r, sizeof r) == static_cast<ssize_t>(sizeof r);
  errno = saved;
  return ok;
}

TriggerWait SoftwareTrigger::wait(TriggerEvent& out, std::chrono::milliseconds timeout) {
  if (!running_.load(std::memory_order_acquire)) return TriggerWait::Error;
  const std::int64_t deadline = monotonic_ns() + std::chrono::nanoseconds(timeout).count();
  for (;;) {
    SoftwareRecord r{};
    const ssize_t n = ::read(read_fd_.get(), &r, sizeof r);
    if (n == static_cast<ssize_t>(sizeof r)) {
      out.kind = static_cast<TriggerEvent::Kind>(r.kind);
      out.timestamp_ns = r.timestamp_ns;
      out.source = TriggerEvent::Source::Software;
      out.speed_mps = std::numeric_limits<float>::quiet_NaN();
      present_.store(out.kind == TriggerEvent::Kind::PalletPresent, std::memory_order_relaxed);
      return TriggerWait::Event;
    }
    if (n < 0 && errno != EAGAIN && errno != EINTR) return TriggerWait::Error;
    const std::int64_t left = deadline - monotonic_ns();
    if (left <= 0) return TriggerWait::Timeout;
    pollfd p{read_fd_.get(), POLLIN, 0};
    const timespec ts{static_cast<time_t>(left / 1'000'000'000), static_cast<long>(left % 1'000'000'000)};
    if (::ppoll(&p, 1, &ts, nullptr) < 0 && errno != EINTR) return TriggerWait::Error;
  }
}

}  // namespace palvol
