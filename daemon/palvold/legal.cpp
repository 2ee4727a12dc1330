#include "legal.hpp"

#include "palvol/platform/files.hpp"

#include <algorithm>
#include <atomic>
#include <charconv>
#include <cmath>
#include <string>
#include <string_view>

namespace palvol::daemon {

namespace {

constexpr const char* kAxes[3] = {"length", "width", "height"};

// 1, 2 or 5 times a power of ten.
bool is_scale_interval(std::int64_t d) {
  if (d < 1) return false;
  while (d % 10 == 0) d /= 10;
  return d == 1 || d == 2 || d == 5;
}

std::atomic<std::uint32_t> g_software_checksum{0};

}  // namespace

double round_to_interval(double mm, int d) {
  const double snapped = std::round(mm * 100.0) / 100.0;
  return std::floor(snapped / d + 0.5) * d;
}

LegalVerdict legal_for_trade(const Measurement& m, VolumeMethod method, const LegalSettings& s, std::uint32_t calibration_id) {
  LegalVerdict v;
  const MethodResult& r = m.result(method);
  const float dims_m[3] = {r.dims.length_m, r.dims.width_m, r.dims.height_m};
  const int d = s.enabled && s.scale_interval_mm > 0 ? s.scale_interval_mm : 1;
  std::uint16_t why = s.enabled ? 0 : kLegalDisabled;
  for (int i = 0; i < 3; ++i) {
    const double mm = std::clamp(round_to_interval(static_cast<double>(dims_m[i]) * 1000.0, d), 0.0, 65535.0);
    v.rounded_mm[i] = static_cast<std::uint16_t>(mm);
    if (s.enabled && mm < s.min_mm[i]) why |= kLegalBelowMin;
    if (s.enabled && mm > s.max_mm[i]) why |= kLegalAboveMax;
  }
  if (!m.valid() || !r.computed) why |= kLegalInvalid;
  if (m.reasons & ~kInvalidatingReasons) why |= kLegalWarning;
  if (m.reasons & kCalibrationDrift) why |= kLegalDrift;
  if (s.sealed && calibration_id != s.calibration_id) why |= kLegalCalibration;
  if (method != VolumeMethod::HeightMap) why |= kLegalMethod;
  v.why_not = why;
  v.legal = why == 0;
  return v;
}

Result<LegalSettings> read_legal(const ConfigNode& root) {
  LegalSettings s;
  const auto t = root.optional_table("legal");
  if (!t) return s;
  PALVOL_CHECK(t->reject_unknown({"scale_interval_mm", "min_length_mm", "min_width_mm", "min_height_mm", "max_length_mm",
                                  "max_width_mm", "max_height_mm", "calibration_id"}));
  PALVOL_TRY(d, t->integer("scale_interval_mm", 1, 1000));
  if (!is_scale_interval(d))
    return fail(t->where("scale_interval_mm") + "expected 1, 2 or 5 times a power of ten (1, 2, 5, 10, 20, 50, ...), got " +
                std::to_string(d));
  s.scale_interval_mm = static_cast<int>(d);
  for (int i = 0; i < 3; ++i) {
    const std::string lo_key = std::string("min_") + kAxes[i] + "_mm", hi_key = std::string("max_") + kAxes[i] + "_mm";
    PALVOL_TRY(lo, t->integer(lo_key, 0, 65535));
    PALVOL_TRY(hi, t->integer(hi_key, 1, 65535));
    if (lo >= hi)
      return fail(t->where(lo_key) + "expected less than " + hi_key + " (" + std::to_string(hi) + "), got " + std::to_string(lo));
    s.min_mm[i] = static_cast<int>(lo);
    s.max_mm[i] = static_cast<int>(hi);
  }
  if (t->has("calibration_id")) {
    PALVOL_TRY(text, t->string("calibration_id"));
    const std::string_view digits = std::string_view(text).substr(text.starts_with("0x") || text.starts_with("0X") ? 2 : 0);
    std::uint32_t id = 0;
    const auto [end, ec] = std::from_chars(digits.data(), digits.data() + digits.size(), id, 16);
    if (digits.empty() || ec != std::errc{} || end != digits.data() + digits.size())
      return fail(t->where("calibration_id") +
                  "expected a 32-bit hexadecimal id such as \"0x1a2b3c4d\" (palvol journal export's " +
                  "calibration_id), got \"" + text + "\"");
    s.sealed = true;
    s.calibration_id = id;
  }
  s.enabled = true;
  return s;
}

Result<> check_legal_fits(const LegalSettings& s, const Box3& wv, const std::string& config_file) {
  if (!s.enabled) return {};
  const float ex = wv.max.x() - wv.min.x(), ey = wv.max.y() - wv.min.y();
  const int hold_mm[3] = {static_cast<int>(std::floor(1000.0f * std::max(ex, ey))),
                          static_cast<int>(std::floor(1000.0f * std::min(ex, ey))),
                          static_cast<int>(std::floor(1000.0f * (wv.max.z() - wv.min.z())))};
  static constexpr const char* kSide[3] = {"longer horizontal side", "shorter horizontal side", "height"};
  for (int i = 0; i < 3; ++i)
    if (s.max_mm[i] > hold_mm[i])
      return fail(config_file + ": legal.max_" + kAxes[i] + "_mm: expected at most " + std::to_string(hold_mm[i]) +
                  " mm, what the arch's working volume holds along its " + kSide[i] + ", got " + std::to_string(s.max_mm[i]));
  return {};
}

Result<std::uint32_t> init_software_checksum() {
  PALVOL_TRY(crc, file_crc32("/proc/self/exe"));
  g_software_checksum.store(crc, std::memory_order_relaxed);
  return crc;
}

std::uint32_t software_checksum() { return g_software_checksum.load(std::memory_order_relaxed); }

}  // namespace palvol::daemon
