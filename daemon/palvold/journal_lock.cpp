#include "journal_lock.hpp"

#include <fcntl.h>
#include <sys/file.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>
#include <string>

namespace palvol::daemon {

std::filesystem::path journal_lock_path(const std::filesystem::path& journal) {
  std::filesystem::path p = journal;
  p += ".lock";
  return p;
}

Result<UniqueFd> lock_journal(const std::filesystem::path& journal) {
  const std::filesystem::path path = journal_lock_path(journal);
  UniqueFd fd(::open(path.c_str(), O_RDWR | O_CREAT | O_CLOEXEC, 0640));
  if (!fd) return fail(path.string() + ": cannot open the journal's lock file: " + std::strerror(errno));
  if (::flock(fd.get(), LOCK_EX | LOCK_NB) != 0) {
    if (errno != EWOULDBLOCK) return fail(path.string() + ": cannot lock: " + std::strerror(errno));
    char pid[24] = {};
    const ssize_t n = ::pread(fd.get(), pid, sizeof pid - 1, 0);
    std::string holder = n > 0 ? std::string(pid, static_cast<std::size_t>(n)) : std::string();
    while (!holder.empty() && (holder.back() == '\n' || holder.back() == ' ')) holder.pop_back();
    return fail(path.string() + ": the journal " + journal.string() + " is in use by another palvold" +
                (holder.empty() ? std::string() : " (pid " + holder + ")") + "; refusing to start");
  }
  const std::string pid = std::to_string(::getpid()) + "\n";
  if (::ftruncate(fd.get(), 0) != 0 || ::pwrite(fd.get(), pid.data(), pid.size(), 0) != static_cast<ssize_t>(pid.size()))
    return fail(path.string() + ": cannot write the pid: " + std::strerror(errno));
  return fd;
}

}  // namespace palvol::daemon
