#include "palvol/platform/files.hpp"

#include "palvol/platform/crc32.hpp"
#include "palvol/platform/unique_fd.hpp"

#include <fcntl.h>
#include <unistd.h>
#include <array>
#include <cerrno>
#include <cstddef>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <sstream>

namespace palvol {

Result<std::string> read_text_file(const std::filesystem::path& path) {
  std::error_code ec;
  if (std::filesystem::is_directory(path, ec)) return fail(path.string() + ": is a directory, expected a file");
  std::ifstream in(path, std::ios::binary);
  if (!in) return fail(path.string() + ": cannot open: " + std::strerror(errno));
  std::ostringstream ss;
  ss << in.rdbuf();
  if (in.bad()) return fail(path.string() + ": read error");
  return ss.str();
}

Result<std::uint32_t> file_crc32(const std::filesystem::path& path) {
  UniqueFd fd(::open(path.c_str(), O_RDONLY | O_CLOEXEC));
  if (!fd) return fail(path.string() + ": cannot open: " + std::strerror(errno));
  std::array<std::byte, 65536> buf;
  std::uint32_t crc = 0;
  for (;;) {
    const ssize_t n = ::read(fd.get(), buf.data(), buf.size());
    if (n < 0) {
      if (errno == EINTR) continue;
      return fail(path.string() + ": read error: " + std::strerror(errno));
    }
    if (n == 0) return crc;
    crc = crc32(std::span<const std::byte>(buf.data(), static_cast<std::size_t>(n)), crc);
  }
}

namespace {
Result<> write_all(int fd, std::string_view content, const std::string& name) {
  const char* p = content.data();
  std::size_t left = content.size();
  while (left > 0) {
    const ssize_t n = ::write(fd, p, left);
    if (n < 0) {
      if (errno == EINTR) continue;
      return fail(name + ": write failed: " + std::strerror(errno));
    }
    p += n;
    left -= static_cast<std::size_t>(n);
  }
  return {};
}
}  // namespace

Result<> write_file_atomic(const std::filesystem::path& path, std::string_view content) {
  const std::filesystem::path dir = path.has_parent_path() ? path.parent_path() : ".";
  // Appended piece by piece: GCC 12 at -O3 reports a false -Wrestrict overlap inside
  // `"." + std::string` (the inlined insert at position 0).
  std::string tmp_name = ".";
  tmp_name += path.filename().native();
  tmp_name += ".tmp";
  const std::string tmp = (dir / tmp_name).string();
  UniqueFd fd(::open(tmp.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0644));
  if (!fd) return fail(tmp + ": cannot create: " + std::strerror(errno));
  if (auto r = write_all(fd.get(), content, tmp); !r) {
    fd.reset();
    ::unlink(tmp.c_str());
    return r;
  }
  if (::fsync(fd.get()) != 0) {
    const int e = errno;
    fd.reset();
    ::unlink(tmp.c_str());
    return fail(tmp + ": fsync failed: " + std::strerror(e));
  }
  fd.reset();
  if (::rename(tmp.c_str(), path.c_str()) != 0) {
    const int e = errno;
    ::unlink(tmp.c_str());
    return fail(path.string() + ": rename failed: " + std::strerror(e));
  }
  // The rename is durable once the directory is: best effort, the file itself is whole already.
  if (const UniqueFd dir_fd(::open(dir.c_str(), O_RDONLY | O_DIRECTORY | O_CLOEXEC)); dir_fd) (void)::fsync(dir_fd.get());
  return {};
}

}  // namespace palvol
