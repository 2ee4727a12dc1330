#include "calibration_watch.hpp"

#include "palvol/platform/crc32.hpp"
#include "palvol/platform/files.hpp"

#include <sys/stat.h>

#include <span>

namespace palvol::daemon {

CalibrationWatch::State CalibrationWatch::poll() {
  struct stat st {};
  if (::stat(file_.c_str(), &st) != 0 || !S_ISREG(st.st_mode)) return State::Missing;
  const long mtime = st.st_mtim.tv_sec * 1'000'000'000L + st.st_mtim.tv_nsec;
  if (mtime == mtime_ns_) return State::Unchanged;
  auto text = read_text_file(file_);
  if (!text) return State::Missing;
  text_ = std::move(*text);
  pending_id_ = crc32(std::as_bytes(std::span(text_.data(), text_.size())));
  pending_mtime_ns_ = mtime;
  return State::Changed;
}

void CalibrationWatch::accept() {
  id_ = pending_id_;
  mtime_ns_ = pending_mtime_ns_;
}

}  // namespace palvol::daemon
