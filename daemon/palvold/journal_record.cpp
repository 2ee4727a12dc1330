// The journal's records as the file holds them (docs/modbus.md, "Journal"): 64 bytes each,
// little-endian, with a CRC-32; an extended result is two of them.
#include "journal.hpp"

#include "palvol/platform/crc32.hpp"

#include <cstring>

namespace palvol::daemon {

namespace {
// Record layout, little-endian (docs/modbus.md, "Journal"): offsets into the 64 bytes.
constexpr std::size_t kOffMagic = 0, kOffKind = 4, kOffFlags = 5, kOffSeq = 8, kOffTime = 12, kOffVolume = 20, kOffLength = 24,
                      kOffWidth = 26, kOffHeight = 28, kOffValid = 30, kOffMethod = 31, kOffReasons = 32, kOffCompute = 36,
                      kOffCalibration = 40, kOffLastAcked = 44, kOffDriftCamera = 48, kOffDrift = 50, kOffCrc = 60;
static_assert(sizeof(RecordPair) == 2 * kJournalRecordSize);  // a pair is written from pair[0] in one write()
// A result's flags: its extension follows it.
constexpr std::uint8_t kFlagExtended = 1;
// The extension (kind 4), under the same sequence number.
constexpr std::size_t kOffExtLegal = 6, kOffExtLoadId = 12, kOffExtSpeed = 32, kOffExtOffset = 34, kOffExtRotation = 38,
                      kOffExtOverhang = 40, kOffExtTriggers = 48, kOffExtWhyNot = 52, kOffExtRounded = 54;
// The event (kind 5): a trigger refused.
constexpr std::size_t kOffEvReason = 5, kOffEvFault = 6, kOffEvTriggers = 20, kOffEvLoadId = 24;

template <typename T>
void put(RecordBytes& b, std::size_t off, T v) {
  std::memcpy(b.data() + off, &v, sizeof v);
}
template <typename T>
T get(const RecordBytes& b, std::size_t off) {
  T v;
  std::memcpy(&v, b.data() + off, sizeof v);
  return v;
}
void put_id(RecordBytes& b, std::size_t off, const LoadId& id) { std::memcpy(b.data() + off, id.data(), id.size()); }
void get_id(const RecordBytes& b, std::size_t off, LoadId& id) { std::memcpy(id.data(), b.data() + off, id.size()); }

void seal(RecordBytes& b) { put(b, kOffCrc, crc32(std::span(b.data(), kOffCrc))); }

void encode_extension(const JournalRecord& r, RecordBytes& b) {
  b.fill(std::byte{0});
  put(b, kOffMagic, kJournalMagic);
  put(b, kOffKind, static_cast<std::uint8_t>(RecordKind::Extension));
  put(b, kOffExtLegal, r.legal);
  put(b, kOffSeq, r.sequence);
  put_id(b, kOffExtLoadId, r.load_id);
  put(b, kOffExtSpeed, r.speed_mm_s);
  for (int i = 0; i < 2; ++i) put(b, kOffExtOffset + 2 * i, r.offset_mm[i]);
  put(b, kOffExtRotation, r.rotation_01deg);
  for (int i = 0; i < 4; ++i) put(b, kOffExtOverhang + 2 * i, r.overhang_mm[i]);
  put(b, kOffExtTriggers, r.trigger_count);
  put(b, kOffExtWhyNot, r.legal_why_not);
  for (int i = 0; i < 3; ++i) put(b, kOffExtRounded + 2 * i, r.rounded_mm[i]);
  seal(b);
}

void decode_extension(const RecordBytes& b, JournalRecord& r) {
  r.legal = get<std::uint8_t>(b, kOffExtLegal);
  get_id(b, kOffExtLoadId, r.load_id);
  r.speed_mm_s = get<std::int16_t>(b, kOffExtSpeed);
  for (int i = 0; i < 2; ++i) r.offset_mm[i] = get<std::int16_t>(b, kOffExtOffset + 2 * i);
  r.rotation_01deg = get<std::int16_t>(b, kOffExtRotation);
  for (int i = 0; i < 4; ++i) r.overhang_mm[i] = get<std::int16_t>(b, kOffExtOverhang + 2 * i);
  r.trigger_count = get<std::uint32_t>(b, kOffExtTriggers);
  r.legal_why_not = get<std::uint16_t>(b, kOffExtWhyNot);
  for (int i = 0; i < 3; ++i) r.rounded_mm[i] = get<std::uint16_t>(b, kOffExtRounded + 2 * i);
}

}  // namespace

void load_id_text(const LoadId& id, char (&out)[kLoadIdChars + 1]) {
  std::memcpy(out, id.data(), id.size());
  out[kLoadIdChars] = '\0';
}

const char* refusal_name(TriggerRefusal r) {
  switch (r) {
    case TriggerRefusal::None: return "none";
    case TriggerRefusal::Fault: return "fault";
    case TriggerRefusal::Measuring: return "measuring";
    case TriggerRefusal::QueueFull: return "queue-full";
  }
  return "?";
}

std::size_t encode(const JournalRecord& r, RecordPair& out) {
  RecordBytes& b = out[0];
  b.fill(std::byte{0});
  put(b, kOffMagic, kJournalMagic);
  put(b, kOffKind, static_cast<std::uint8_t>(r.kind));
  put(b, kOffSeq, r.sequence);
  put(b, kOffTime, r.time_ns);
  if (r.kind == RecordKind::Event) {
    put(b, kOffEvReason, static_cast<std::uint8_t>(r.refusal));
    put(b, kOffEvFault, r.fault_code);
    put(b, kOffEvTriggers, r.trigger_count);
    put_id(b, kOffEvLoadId, r.load_id);
    put(b, kOffLastAcked, r.last_acked);
    seal(b);
    return 1;
  }
  const bool extended = r.kind == RecordKind::Result && r.extended;
  put(b, kOffFlags, extended ? kFlagExtended : std::uint8_t{0});
  put(b, kOffVolume, r.volume_cm3);
  put(b, kOffLength, r.length_mm);
  put(b, kOffWidth, r.width_mm);
  put(b, kOffHeight, r.height_mm);
  put(b, kOffValid, r.valid);
  put(b, kOffMethod, r.method);
  put(b, kOffReasons, r.reasons);
  put(b, kOffCompute, r.compute_time_100us);
  put(b, kOffCalibration, r.calibration_id);
  put(b, kOffLastAcked, r.last_acked);
  put(b, kOffDriftCamera, r.drift_camera);
  put(b, kOffDrift, r.drift_100um);
  seal(b);
  if (!extended) return 1;
  encode_extension(r, out[1]);
  return 2;
}

bool decode(const RecordBytes& b, JournalRecord& r, bool* follows) {
  if (get<std::uint32_t>(b, kOffMagic) != kJournalMagic) return false;
  if (get<std::uint32_t>(b, kOffCrc) != crc32(std::span(b.data(), kOffCrc))) return false;
  const auto kind = get<std::uint8_t>(b, kOffKind);
  if (kind < 1 || kind > 5) return false;
  r = JournalRecord{};
  r.kind = static_cast<RecordKind>(kind);
  r.sequence = get<std::uint32_t>(b, kOffSeq);
  if (follows) *follows = r.kind == RecordKind::Result && (get<std::uint8_t>(b, kOffFlags) & kFlagExtended) != 0;
  if (r.kind == RecordKind::Extension) {
    decode_extension(b, r);
    return true;
  }
  r.time_ns = get<std::int64_t>(b, kOffTime);
  if (r.kind == RecordKind::Event) {
    r.refusal = static_cast<TriggerRefusal>(get<std::uint8_t>(b, kOffEvReason));
    r.fault_code = get<std::uint16_t>(b, kOffEvFault);
    r.trigger_count = get<std::uint32_t>(b, kOffEvTriggers);
    get_id(b, kOffEvLoadId, r.load_id);
    r.last_acked = get<std::uint32_t>(b, kOffLastAcked);
    return true;
  }
  r.volume_cm3 = get<std::uint32_t>(b, kOffVolume);
  r.length_mm = get<std::uint16_t>(b, kOffLength);
  r.width_mm = get<std::uint16_t>(b, kOffWidth);
  r.height_mm = get<std::uint16_t>(b, kOffHeight);
  r.valid = get<std::uint8_t>(b, kOffValid);
  r.method = get<std::uint8_t>(b, kOffMethod);
  r.reasons = get<std::uint32_t>(b, kOffReasons);
  r.compute_time_100us = get<std::uint16_t>(b, kOffCompute);
  r.calibration_id = get<std::uint32_t>(b, kOffCalibration);
  r.last_acked = get<std::uint32_t>(b, kOffLastAcked);
  r.drift_camera = get<std::uint8_t>(b, kOffDriftCamera);
  r.drift_100um = get<std::uint16_t>(b, kOffDrift);
  return true;
}

}  // namespace palvol::daemon
