// What the harnesses share: a scratch directory in /dev/shm per process, files written into it,
// and property checks that abort (libFuzzer keeps the input as a crash) with what failed.
#pragma once

#include <unistd.h>

#include <cstddef>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <string>
#include <string_view>

namespace palvol::fuzz {

// /dev/shm/palvol-fuzz-<tag>-<pid>, made on first use and removed when the process exits normally
// (a crash leaves it). The path is never destroyed, so the exit handler can still use it after
// the static destructors ran.
inline const std::filesystem::path& scratch_dir(const char* tag) {
  static const std::filesystem::path* const dir = [tag] {
    auto* d = new std::filesystem::path(std::filesystem::path("/dev/shm") /
                                        ("palvol-fuzz-" + std::string(tag) + "-" + std::to_string(::getpid())));
    std::filesystem::remove_all(*d);
    std::filesystem::create_directories(*d);
    std::atexit([] {
      std::error_code ec;
      std::filesystem::remove_all(*dir, ec);
    });
    return d;
  }();
  return *dir;
}

inline void write_file(const std::filesystem::path& path, std::string_view bytes) {
  std::ofstream f(path, std::ios::binary | std::ios::trunc);
  f.write(bytes.data(), static_cast<std::streamsize>(bytes.size()));
}

inline std::string_view as_text(const std::uint8_t* data, std::size_t size) {
  return {reinterpret_cast<const char*>(data), size};
}

// A property of the reader that the input broke: print it and abort, so libFuzzer saves the input.
[[noreturn]] inline void broken(const char* what, const std::string& detail) {
  std::fprintf(stderr, "fuzz property broken: %s\n  %s\n", what, detail.c_str());
  std::abort();
}
inline void check(bool ok, const char* what, const std::string& detail = "") {
  if (!ok) broken(what, detail);
}

// A refusal must say which file it is about.
inline void check_refusal(const std::string& message, const std::string& file) {
  check(!message.empty(), "a refusal has a message");
  check(message.find(file) != std::string::npos, "a refusal names the file", "file " + file + ", message: " + message);
}

}  // namespace palvol::fuzz
