// The calibration file as a frame source checks it before every capture (docs/config.md
// [calibration]): there or not, and when it is new or changed, its contents and identity (the
// CRC-32 recorded with every result). Reading happens only on a change, so a steady cycle reads
// and allocates nothing. Going missing is logged once, with the reason, and so is coming back.
#pragma once

#include <cstdint>
#include <filesystem>
#include <string>

namespace palvol::daemon {

class CalibrationWatch {
 public:
  explicit CalibrationWatch(std::filesystem::path file) : file_(std::move(file)) {}

  enum class State : std::uint8_t { Missing, Unchanged, Changed };
  // Missing: not a readable regular file. Changed: text() holds the new contents; they are in
  // force (id()) only after accept(), so a file the caller rejects is looked at again next time.
  [[nodiscard]] State poll();
  [[nodiscard]] const std::string& text() const { return text_; }
  void accept();
  // The caller refused the file poll() found Changed; true the first time for this version of
  // it, so that the reason is logged once, not at every check until the file is fixed.
  [[nodiscard]] bool reject();

  [[nodiscard]] std::uint32_t id() const { return id_; }
  [[nodiscard]] bool accepted_before() const { return mtime_ns_ >= 0; }
  [[nodiscard]] const std::filesystem::path& file() const { return file_; }

 private:
  State missing(const char* why, bool why_names_the_file = false);
  State found(State s);

  std::filesystem::path file_;
  std::string text_;
  std::uint32_t id_ = 0, pending_id_ = 0;
  long mtime_ns_ = -1, pending_mtime_ns_ = -1, rejected_mtime_ns_ = -1;
  bool missing_ = false;  // the last poll() found no readable file (and logged why)
};

}  // namespace palvol::daemon
