// systemd's readiness/watchdog notification, spoken directly over $NOTIFY_SOCKET (a datagram
// AF_UNIX socket; "@" at the start means the abstract namespace), as sd_notify(3) documents it,
// so the appliance needs no libsystemd. Without $NOTIFY_SOCKET every call is a no-op.
#pragma once

#include "palvol/platform/unique_fd.hpp"

#include <chrono>
#include <string_view>

namespace palvol {

class SystemdNotifier {
 public:
  // Reads $NOTIFY_SOCKET and $WATCHDOG_USEC (honouring $WATCHDOG_PID) once, at start-up.
  static SystemdNotifier from_environment();

  SystemdNotifier() = default;

  [[nodiscard]] bool enabled() const { return fd_.valid(); }
  // The service's watchdog period (0 when none is configured); feed it at least twice per period.
  [[nodiscard]] std::chrono::microseconds watchdog_period() const { return watchdog_; }

  // Sends one message ("READY=1", "WATCHDOG=1", "STOPPING=1", "RELOADING=1", "STATUS=...").
  // Returns false if it could not be sent; never blocks (MSG_DONTWAIT), never allocates.
  bool notify(std::string_view message) const;

 private:
  UniqueFd fd_;
  char address_[108] = {};  // sockaddr_un::sun_path
  unsigned address_len_ = 0;
  std::chrono::microseconds watchdog_{0};
};

}  // namespace palvol
