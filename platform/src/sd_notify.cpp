#include "palvol/platform/sd_notify.hpp"

#include <sys/socket.h>
#include <sys/un.h>
#include <unistd.h>

#include <cstddef>
#include <cstdlib>
#include <cstring>

namespace palvol {

SystemdNotifier SystemdNotifier::from_environment() {
  SystemdNotifier n;
  const char* path = std::getenv("NOTIFY_SOCKET");
  if (!path || !*path) return n;
  const std::size_t len = std::strlen(path);
  if ((path[0] != '/' && path[0] != '@') || len >= sizeof n.address_) return n;
  std::memcpy(n.address_, path, len);
  // The abstract namespace is spelt with a leading NUL in sun_path and has no terminator.
  if (n.address_[0] == '@') n.address_[0] = '\0';
  n.address_len_ = static_cast<unsigned>(len);
  n.fd_.reset(::socket(AF_UNIX, SOCK_DGRAM | SOCK_CLOEXEC, 0));
  if (const char* usec = std::getenv("WATCHDOG_USEC"); usec && *usec) {
    const char* pid = std::getenv("WATCHDOG_PID");
    // WATCHDOG_PID names the process meant to feed the watchdog; another one must not.
    if (!pid || !*pid || std::strtol(pid, nullptr, 10) == static_cast<long>(::getpid()))
      n.watchdog_ = std::chrono::microseconds(std::strtoll(usec, nullptr, 10));
  }
  return n;
}

bool SystemdNotifier::notify(std::string_view message) const {
  if (!fd_) return false;
  sockaddr_un sa{};
  sa.sun_family = AF_UNIX;
  std::memcpy(sa.sun_path, address_, address_len_);
  const auto sa_len = static_cast<socklen_t>(offsetof(sockaddr_un, sun_path) + address_len_);
  const ssize_t n = ::sendto(fd_.get(), message.data(), message.size(), MSG_DONTWAIT | MSG_NOSIGNAL,
                             reinterpret_cast<const sockaddr*>(&sa), sa_len);
  return n == static_cast<ssize_t>(message.size());
}

}  // namespace palvol
