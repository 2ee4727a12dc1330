// The measurement journal (format in docs/modbus.md, "Journal"): every result is appended
// as a fixed-size record with a CRC-32 and fsync'ed *before* it is published, so a result the PLC
// may have seen is never lost; acknowledgements are appended too, so a restart knows which results
// the PLC has not taken and publishes them again. Fixed-size records let a reader resynchronise
// after a damaged record and let a torn tail (power cut mid-write) be cut off exactly.
#pragma once

#include "palvol/base/result.hpp"
#include "palvol/platform/unique_fd.hpp"

#include <array>
#include <cstddef>
#include <cstdint>
#include <filesystem>
#include <limits>
#include <span>
#include <string>
#include <vector>

namespace palvol::daemon {

inline constexpr std::size_t kJournalRecordSize = 64;
inline constexpr std::uint32_t kJournalMagic = 0x314A5650;  // "PVJ1" little-endian

// Extension: the second half of a result written with it (the load ID, the placement, the
// legal-for-trade verdict); a reader merges it into its result. Event: a trigger refused.
enum class RecordKind : std::uint8_t { Result = 1, Ack = 2, Checkpoint = 3, Extension = 4, Event = 5 };

// The PLC's load ID (docs/modbus.md, holding registers 3-12): printable ASCII, NUL-padded.
inline constexpr std::size_t kLoadIdChars = 20;
using LoadId = std::array<char, kLoadIdChars>;
// The ID as a C string (its characters up to the first NUL).
void load_id_text(const LoadId& id, char (&out)[kLoadIdChars + 1]);

// Why a trigger was not taken (input register 24; an Event record's reason).
enum class TriggerRefusal : std::uint8_t {
  None = 0,
  Fault = 1,      // the cycle is in a fault: the pallet is gone by the time it clears
  Measuring = 2,  // a pallet is being measured (or a trigger waits to be taken)
  QueueFull = 3,  // an overrun: cycle.queue_depth results wait for their acknowledgement
};
[[nodiscard]] const char* refusal_name(TriggerRefusal r);

// "Not measured" / "not known" in the signed fields below (and their registers).
inline constexpr std::int16_t kNotKnown = std::numeric_limits<std::int16_t>::min();

struct JournalRecord {
  RecordKind kind = RecordKind::Result;
  std::uint32_t sequence = 0;  // Result: its number; Ack: the number taken; Checkpoint: last issued
  std::int64_t time_ns = 0;    // Unix time of the capture (Ack/Checkpoint: when written)
  std::uint32_t volume_cm3 = 0;
  std::uint16_t length_mm = 0, width_mm = 0, height_mm = 0;
  std::uint8_t valid = 0;     // 1 = the pipeline trusts the result
  std::uint8_t method = 0;    // VolumeMethod
  std::uint32_t reasons = 0;  // QualityReason bits
  std::uint16_t compute_time_100us = 0;
  std::uint32_t calibration_id = 0;  // CRC-32 of the calibration file in force
  std::uint32_t last_acked = 0;      // Checkpoint: highest sequence the PLC had taken
  // Result: the camera the pose check found furthest out of its pose, plus one (0: none
  // measured; records older than the check hold 0), and that drift's effect on the load, 0.1 mm.
  std::uint8_t drift_camera = 0;
  std::uint16_t drift_100um = 0;
  // Result: from its extension record (results older than it have none: extended false, the
  // fields as below). Event: the load ID of the refused trigger.
  bool extended = false;
  LoadId load_id{};
  std::int16_t speed_mm_s = kNotKnown;  // the load's speed under the arch (static measurement: not measured)
  // The load on the pallet (Measurement::placement), kNotKnown when no pallet was found: centre
  // offset x (along the pallet's length), y mm; rotation 0.1 degree; overhang +x, -x, +y, -y mm.
  std::int16_t offset_mm[2]{kNotKnown, kNotKnown};
  std::int16_t rotation_01deg = kNotKnown;
  std::int16_t overhang_mm[4]{kNotKnown, kNotKnown, kNotKnown, kNotKnown};
  std::uint8_t legal = 0;           // legal for trade (legal_for_trade())
  std::uint16_t legal_why_not = 0;  // LegalWhyNot bits
  std::uint16_t rounded_mm[3]{};    // L, W, H rounded to the scale interval d
  // Result and Event: the trigger counter when its trigger came (input register 23).
  std::uint32_t trigger_count = 0;
  // Event: why the trigger was refused, and the fault in force.
  TriggerRefusal refusal = TriggerRefusal::None;
  std::uint16_t fault_code = 0;
};

using RecordBytes = std::array<std::byte, kJournalRecordSize>;
// A record as the file holds it: one 64-byte record, or two for an extended result (the result,
// flagged, and its extension), written with one write(). Returns how many of `out` it filled.
using RecordPair = std::array<RecordBytes, 2>;
std::size_t encode(const JournalRecord& r, RecordPair& out);
// One 64-byte record; false when the magic, the CRC or the kind does not match (not trusted). An
// extension decodes as kind Extension with only its fields set; `follows` says whether a result
// was flagged as followed by its extension.
[[nodiscard]] bool decode(const RecordBytes& in, JournalRecord& out, bool* follows = nullptr);

struct JournalIssue {
  std::uint64_t offset = 0;
  std::string what;   // "torn record (37 of 64 bytes)", "bad checksum"
  bool torn = false;  // the tail's last write, cut short: never fsync'ed, so never published
};

struct JournalScan {
  std::vector<JournalRecord> records;  // every trusted record, in file order (an extension merged into its result)
  std::vector<JournalIssue> issues;    // records skipped
  std::uint64_t good_bytes = 0;        // length of the file up to the end of the last whole record
};

// Reads a journal file without changing it (palvol journal show/export, and the daemon's start).
[[nodiscard]] Result<JournalScan> scan_journal(const std::filesystem::path& path);

struct JournalState {
  std::uint32_t last_sequence = 0;
  std::uint32_t last_acked = 0;
  std::vector<JournalRecord> unacked;  // results after last_acked, oldest first
  // Numbering goes on above the sequence mark (a corrupt or missing journal); last_readable is
  // the journal's own last number then.
  bool above_mark = false;
  std::uint32_t last_readable = 0;
};
// Sequence numbers and unacknowledged results from a scan, and where numbering goes on given the
// sequence mark `mark` (read_sequence_mark; 0: none).
[[nodiscard]] JournalState replay(const JournalScan& scan, std::uint32_t mark = 0);

// The sequence numbers' high-water mark (docs/modbus.md, "Journal"): FILE.seq, 12 bytes (magic
// "PVS1", the highest number reserved, CRC-32 of the 8 before), replaced atomically. Numbers are
// reserved kSequenceBlock at a time before they are issued, so a restart after damage to the
// journal (a torn or corrupt record, a lost file) can start above every number it may have
// issued (palvold's open_journal).
// Absent: 0 (a new journal, or one older than the mark). Damaged: an error, since numbering can
// then not be proven.
inline constexpr std::uint32_t kSequenceBlock = 1000;
[[nodiscard]] Result<std::uint32_t> read_sequence_mark(const std::filesystem::path& journal);

enum class JournalStatus : std::uint8_t { Ok = 0, WriteFailed, SyncFailed, RotateFailed };

class Journal {
 public:
  // Opens (creates) `path` for appending. A torn tail found by `scan` is cut off so that new
  // records stay aligned; the scan's issues say what was skipped. `reserved`: the sequence mark
  // read at start (read_sequence_mark).
  [[nodiscard]] static Result<Journal> open(const std::filesystem::path& path, std::int64_t max_bytes, int keep_files,
                                            const JournalScan& scan, std::uint32_t reserved = 0);

  // Appends and fsyncs one record. When the file would pass max_bytes it is rotated first and the
  // new file starts with a checkpoint and `pending` (the unacknowledged results), so the current
  // file alone always holds what a restart needs. No allocation.
  [[nodiscard]] JournalStatus append(const JournalRecord& r, std::span<const JournalRecord> pending, std::uint32_t last_sequence,
                                     std::uint32_t last_acked);

  // The journal started over as a rotation starts it: a checkpoint and `pending`, the current
  // file becoming FILE.1. After a restart that found a corrupt record, so the next one reads a
  // whole journal.
  [[nodiscard]] JournalStatus rewrite(std::span<const JournalRecord> pending, std::uint32_t last_sequence,
                                      std::uint32_t last_acked);

  [[nodiscard]] std::uint64_t size() const { return size_; }

  Journal(Journal&&) noexcept;
  Journal& operator=(Journal&&) noexcept;
  Journal(const Journal&) = delete;
  Journal& operator=(const Journal&) = delete;
  ~Journal();

 private:
  Journal() = default;
  [[nodiscard]] JournalStatus write_one(const JournalRecord& r);
  [[nodiscard]] JournalStatus reserve(std::uint32_t through);  // writes the sequence mark
  void shift_rotated();
  void finish_rotation();
  [[nodiscard]] JournalStatus rotate(std::span<const JournalRecord> pending, std::uint32_t last_sequence,
                                     std::uint32_t last_acked);
  // Logs the first failure of a run of them, with errno `err`'s text, and returns `status`.
  JournalStatus failure(JournalStatus status, int err, const char* fmt, ...) __attribute__((format(printf, 4, 5)));
  UniqueFd fd_;
  UniqueFd dir_fd_;
  std::uint64_t size_ = 0;
  std::uint64_t max_bytes_ = 0;
  std::string path_;
  std::vector<std::string> rotated_;  // path.1 ... path.keep, built once so rotation allocates nothing
  std::string fresh_path_;            // path.new: the next file while rotation writes it
  std::string prev_path_;             // path.prev: the old one's second name until the shift
  std::string mark_path_, mark_tmp_;  // path.seq and its temporary
  std::uint32_t reserved_ = 0;        // the highest sequence number the mark covers
  bool failing_ = false;              // the last append failed (and was logged)
};

}  // namespace palvol::daemon
