// The owner of one file descriptor: closes it when destroyed or reset, moves but does not copy.
// A descriptor a library owns (libgpiod's line events, libmodbus's serial line) is not wrapped;
// the code borrows it as a plain int.
#pragma once

#include <unistd.h>

#include <utility>

namespace palvol {

class UniqueFd {
 public:
  constexpr UniqueFd() noexcept = default;
  // Takes `fd` (a negative one means none).
  constexpr explicit UniqueFd(int fd) noexcept : fd_(fd) {}
  UniqueFd(UniqueFd&& other) noexcept : fd_(other.release()) {}
  UniqueFd& operator=(UniqueFd&& other) noexcept {
    reset(other.release());
    return *this;
  }
  UniqueFd(const UniqueFd&) = delete;
  UniqueFd& operator=(const UniqueFd&) = delete;
  ~UniqueFd() { reset(); }

  [[nodiscard]] constexpr int get() const noexcept { return fd_; }
  [[nodiscard]] constexpr bool valid() const noexcept { return fd_ >= 0; }
  constexpr explicit operator bool() const noexcept { return valid(); }

  // Gives the descriptor up without closing it; the caller owns it.
  [[nodiscard]] constexpr int release() noexcept { return std::exchange(fd_, -1); }

  // Closes the one held (unless it is `fd`) and takes `fd`. close(2) is not retried: on Linux the
  // descriptor is released even when close reports EINTR.
  void reset(int fd = -1) noexcept {
    const int old = std::exchange(fd_, fd);
    if (old >= 0 && old != fd) ::close(old);
  }

 private:
  int fd_ = -1;
};

}  // namespace palvol
