// Helpers shared by the tests: scratch files and directories that clean up after themselves.
#pragma once

#include <unistd.h>

#include <atomic>
#include <filesystem>
#include <fstream>
#include <string>

namespace palvol::testing {

// A unique path under the system's temporary directory: palvol-<tag>-<pid>-<n><suffix>.
inline std::filesystem::path unique_temp_path(const std::string& tag, const std::string& suffix = "") {
  static std::atomic<int> counter{0};
  return std::filesystem::temp_directory_path() /
         ("palvol-" + tag + "-" + std::to_string(::getpid()) + "-" + std::to_string(counter++) + suffix);
}

// A file holding `text`, removed when it goes out of scope.
class TempFile {
 public:
  explicit TempFile(const std::string& text, const std::string& suffix = ".toml") : path_(unique_temp_path("file", suffix)) {
    std::ofstream(path_) << text;
  }
  ~TempFile() {
    std::error_code ec;
    std::filesystem::remove(path_, ec);
  }
  TempFile(const TempFile&) = delete;
  TempFile& operator=(const TempFile&) = delete;
  [[nodiscard]] const std::filesystem::path& path() const { return path_; }

 private:
  std::filesystem::path path_;
};

// An empty directory, removed with its contents when it goes out of scope.
class TempDir {
 public:
  explicit TempDir(const std::string& tag = "dir") : path_(unique_temp_path(tag)) {
    std::filesystem::remove_all(path_);
    std::filesystem::create_directories(path_);
  }
  ~TempDir() {
    std::error_code ec;
    std::filesystem::remove_all(path_, ec);
  }
  TempDir(const TempDir&) = delete;
  TempDir& operator=(const TempDir&) = delete;
  [[nodiscard]] const std::filesystem::path& path() const { return path_; }

 private:
  std::filesystem::path path_;
};

}  // namespace palvol::testing
