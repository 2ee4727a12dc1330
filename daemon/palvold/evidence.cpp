#include "evidence.hpp"

#include "palvol/platform/clock.hpp"
#include "palvol/platform/files.hpp"
#include "palvol/platform/log.hpp"
#include "palvol/report/picture.hpp"

#include <algorithm>
#include <cstdio>
#include <string_view>
#include <system_error>
#include <vector>

namespace palvol::daemon {

namespace {

// Only the newest `keep` evidence directories stay.
void prune(const EvidenceSettings& ev) {
  std::error_code ec;
  std::vector<std::filesystem::path> dirs;
  for (const auto& e : std::filesystem::directory_iterator(ev.dir, ec))
    if (e.is_directory(ec) && e.path().filename().string().rfind("seq-", 0) == 0) dirs.push_back(e.path());
  std::sort(dirs.begin(), dirs.end());  // zero-padded: name order is sequence order
  for (std::size_t i = 0; i + static_cast<std::size_t>(ev.keep) < dirs.size(); ++i) std::filesystem::remove_all(dirs[i], ec);
}

}  // namespace

void write_evidence(const EvidenceSettings& ev, const JournalRecord& r, const Capture& capture, const Pipeline& pipeline,
                    const Measurement& m) {
  const std::filesystem::path dir = ev.dir / sequence_dir_name(r.sequence);
  if (auto w = write_capture(capture, dir); !w) {
    log(LogCategory::Capture, LogLevel::Error, "evidence: %s", w.error().message.c_str());
    return;
  }
  // The pictures beside the frames: without them the result is still evidence.
  const std::string time = utc_iso8601(r.time_ns);
  const report::Stamp stamp{r.sequence, time, r.calibration_id, {}};
  if (auto w = report::write_result_pictures(dir, capture, pipeline, m, stamp); !w)
    log(LogCategory::Capture, LogLevel::Error, "evidence: %s", w.error().message.c_str());
  char reasons[256];
  char json[1024];
  const int n = std::snprintf(
      json, sizeof json,
      "{\n  \"sequence\": %u,\n  \"volume_cm3\": %u,\n  \"length_mm\": %u,\n  \"width_mm\": %u,\n  \"height_mm\": %u,\n"
      "  \"valid\": %s,\n  \"quality\": \"%s\",\n  \"method\": \"%s\",\n  \"deck_height_m\": %.4f,\n"
      "  \"compute_ms\": %.2f,\n  \"calibration_id\": %u,\n  \"time_utc\": \"%s\"\n}\n",
      r.sequence, r.volume_cm3, r.length_mm, r.width_mm, r.height_mm, r.valid ? "true" : "false",
      quality_text(m.reasons, reasons), method_name(static_cast<VolumeMethod>(r.method)), static_cast<double>(m.deck_height_m),
      static_cast<double>(m.times.total_ms), r.calibration_id, time.c_str());
  if (auto w = write_file_atomic(dir / "result.json", std::string_view(json, static_cast<std::size_t>(std::max(0, n)))); !w) {
    log(LogCategory::Capture, LogLevel::Error, "evidence: %s", w.error().message.c_str());
    return;
  }
  prune(ev);
}

}  // namespace palvol::daemon
