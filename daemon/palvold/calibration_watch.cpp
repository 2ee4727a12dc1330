#include "calibration_watch.hpp"

#include "palvol/platform/crc32.hpp"
#include "palvol/platform/files.hpp"
#include "palvol/platform/log.hpp"

#include <sys/stat.h>

#include <cerrno>
#include <cstring>
#include <span>

namespace palvol::daemon {

CalibrationWatch::State CalibrationWatch::poll() {
  struct stat st {};
  if (::stat(file_.c_str(), &st) != 0) {
    const char* why = strerrordesc_np(errno);  // strerror() may allocate; the table does not
    return missing(why != nullptr ? why : "cannot stat");
  }
  if (!S_ISREG(st.st_mode)) return missing("not a regular file");
  const long mtime = st.st_mtim.tv_sec * 1'000'000'000L + st.st_mtim.tv_nsec;
  if (mtime == mtime_ns_) return found(State::Unchanged);
  auto text = read_text_file(file_);
  if (!text) return missing(text.error().message.c_str(), true);
  text_ = std::move(*text);
  pending_id_ = crc32(std::as_bytes(std::span(text_.data(), text_.size())));
  pending_mtime_ns_ = mtime;
  return found(State::Changed);
}

CalibrationWatch::State CalibrationWatch::missing(const char* why, bool why_names_the_file) {
  if (!missing_)
    log(LogCategory::Calibration, LogLevel::Warning, "%s%s%s; measuring waits for the file",
        why_names_the_file ? "" : file_.c_str(), why_names_the_file ? "" : ": ", why);
  missing_ = true;
  return State::Missing;
}

CalibrationWatch::State CalibrationWatch::found(State s) {
  if (missing_) log(LogCategory::Calibration, LogLevel::Notice, "%s: readable again", file_.c_str());
  missing_ = false;
  return s;
}

bool CalibrationWatch::reject() {
  const bool first = rejected_mtime_ns_ != pending_mtime_ns_;
  rejected_mtime_ns_ = pending_mtime_ns_;
  return first;
}

void CalibrationWatch::accept() {
  id_ = pending_id_;
  mtime_ns_ = pending_mtime_ns_;
}

}  // namespace palvol::daemon
