// Legal for trade (OIML R 129, MID; docs/legal-for-trade.md): a result's L, W, H rounded to the
// scale interval d, and the verdict whether it may be used for trade (billing by dimensions).
// legal_for_trade() is on the measuring cycle: it allocates nothing and reads no file. The
// software checksum is computed once at start-up (init_software_checksum()).
#pragma once

#include "palvol/base/result.hpp"
#include "palvol/pipeline/pipeline.hpp"
#include "palvol/platform/config_reader.hpp"

#include <cstdint>
#include <string>

namespace palvol::daemon {

// The [legal] section (docs/config.md). Absent: enabled = false, and no result is ever legal.
struct LegalSettings {
  bool enabled = false;
  int scale_interval_mm = 0;         // d: 1, 2 or 5 × 10^n mm
  int min_mm[3]{};                   // smallest L, W, H that may be legal
  int max_mm[3]{};                   // largest
  bool sealed = false;               // a calibration id was sealed with the device
  std::uint32_t calibration_id = 0;  // the calibration verified when the device was sealed
};

// Why a result is not legal for trade (bits of LegalVerdict::why_not).
enum LegalWhyNot : std::uint16_t {
  kLegalDisabled = 1u << 0,     // no [legal] section: the device is not set up for trade
  kLegalInvalid = 1u << 1,      // the result is not valid (an invalidating quality reason, or the method not computed)
  kLegalWarning = 1u << 2,      // a warning: deck assumed, footprint partly unseen, ambiguous load
  kLegalBelowMin = 1u << 3,     // L, W or H below its minimum
  kLegalAboveMax = 1u << 4,     // L, W or H above its maximum
  kLegalCalibration = 1u << 5,  // the calibration in use is not the sealed one
  kLegalDrift = 1u << 6,        // a camera has drifted from its calibrated pose (calibration-drift)
  kLegalMethod = 1u << 7,       // the method is not the height map, the only one verified for trade
};

struct LegalVerdict {
  bool legal = false;
  std::uint16_t rounded_mm[3]{};  // L, W, H rounded half up to d (to 1 mm without [legal])
  std::uint16_t why_not = 0;      // LegalWhyNot bits; 0 when legal
};

// `m`'s result by `method` against `s`, with `calibration_id` the id of the calibration it was
// measured with. No allocation.
[[nodiscard]] LegalVerdict legal_for_trade(const Measurement& m, VolumeMethod method, const LegalSettings& s,
                                           std::uint32_t calibration_id);

// `mm` rounded half up to a multiple of `d`, after snapping it to 0.01 mm (what a float in metres
// carries of a decimal millimetre value: 1.2025 m is 1202.49998 mm as a float).
[[nodiscard]] double round_to_interval(double mm, int d);

// Reads [legal] (absent: disabled).
[[nodiscard]] Result<LegalSettings> read_legal(const ConfigNode& root);
// The maxima against what the arch's working volume can hold (L and W within its horizontal
// extent, H within its height), once the arch is known (assembly.cpp); `config_file` for the message.
[[nodiscard]] Result<> check_legal_fits(const LegalSettings& s, const Box3& working_volume, const std::string& config_file);

// Reads this executable (/proc/self/exe) and keeps its CRC-32 for software_checksum(). Called
// once at start-up, never on the measuring cycle; an error names the file.
[[nodiscard]] Result<std::uint32_t> init_software_checksum();
// The CRC-32 init_software_checksum() kept (0 before it ran).
[[nodiscard]] std::uint32_t software_checksum();

}  // namespace palvol::daemon
