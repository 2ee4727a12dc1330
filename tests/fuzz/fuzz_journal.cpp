// The measurement journal and its sequence mark (docs/modbus.md, "Journal"): scan_journal,
// read_sequence_mark and replay over a file the input makes. The first byte chooses how:
//   bit 0: give every whole record a valid magic and CRC-32 (else a random record is refused by
//          its checksum and the fields behind it are never reached);
//   bit 1: write a sequence mark (FILE.seq) from the next 12 bytes; bit 2: make that mark's magic
//          and CRC valid.
// The rest is the journal. Checked: a refusal names the file; the scan accounts for every byte
// (whole records trusted, merged into their result as its extension, or skipped; at most one
// torn tail, last, shorter than a result and its extension); a decoded record encodes to the
// same fields, an extended result to its two records; replay's unacknowledged results are
// unique and above the last acknowledged.
#include "fuzz_support.hpp"

#include "journal.hpp"
#include "palvol/platform/crc32.hpp"

#include <algorithm>
#include <array>
#include <bit>
#include <cstring>
#include <set>
#include <span>
#include <string>

namespace {

using palvol::daemon::kJournalRecordSize;

void put_u32(std::string& s, std::size_t off, std::uint32_t v) { std::memcpy(s.data() + off, &v, 4); }
std::uint32_t crc_of(const std::string& s, std::size_t off, std::size_t n) {
  return palvol::crc32(std::span(reinterpret_cast<const std::byte*>(s.data() + off), n));
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  using palvol::fuzz::check;
  namespace pd = palvol::daemon;
  if (size == 0) return 0;
  const std::uint8_t flags = data[0];
  std::string rest(palvol::fuzz::as_text(data + 1, size - 1));
  const auto& dir = palvol::fuzz::scratch_dir("journal");
  const auto path = dir / "journal.bin";
  const std::string mark_path = path.string() + ".seq";
  std::filesystem::remove(mark_path);
  if (flags & 2) {
    std::string mark = rest.substr(0, 12);
    rest.erase(0, mark.size());
    if ((flags & 4) && mark.size() == 12) {
      std::memcpy(mark.data(), "PVS1", 4);
      put_u32(mark, 8, crc_of(mark, 0, 8));
    }
    palvol::fuzz::write_file(mark_path, mark);
  }
  if (flags & 1) {
    for (std::size_t off = 0; off + kJournalRecordSize <= rest.size(); off += kJournalRecordSize) {
      put_u32(rest, off, pd::kJournalMagic);
      put_u32(rest, off + 60, crc_of(rest, off, 60));
    }
  }
  palvol::fuzz::write_file(path, rest);

  auto scan = pd::scan_journal(path);
  if (!scan) {
    palvol::fuzz::check_refusal(scan.error().message, path.string());
    const auto magic = std::bit_cast<std::array<char, 4>>(pd::kJournalMagic);
    check(std::memcmp(rest.data(), magic.data(), std::min<std::size_t>(4, rest.size())) != 0,
          "only a file that does not start with the magic is refused");
    return 0;
  }
  std::size_t torn = 0, skipped = 0;
  for (std::size_t i = 0; i < scan->issues.size(); ++i) {
    const auto& issue = scan->issues[i];
    check(!issue.what.empty(), "an issue says what it is");
    if (issue.torn) {
      ++torn;
      check(i + 1 == scan->issues.size(), "a torn record is the last issue");
      check(issue.offset == scan->good_bytes, "a torn record starts where the whole ones end");
    } else if (issue.what.find("its extension record is missing") == std::string::npos) {
      ++skipped;  // a result that lost its extension is kept: it skips nothing
    }
  }
  const auto extended = static_cast<std::size_t>(
      std::count_if(scan->records.begin(), scan->records.end(), [](const pd::JournalRecord& r) { return r.extended; }));
  check(scan->good_bytes % kJournalRecordSize == 0, "whole records end on a record boundary");
  check(scan->good_bytes == (scan->records.size() + extended + skipped) * kJournalRecordSize,
        "every whole record is trusted, an extension or skipped");
  const std::size_t tail = rest.size() - scan->good_bytes;
  check(torn == (tail > 0 ? 1u : 0u) && tail < 2 * kJournalRecordSize, "the torn tail is what is left, less than a pair",
        std::to_string(tail) + " bytes left, " + std::to_string(torn) + " torn");

  for (const auto& r : scan->records) {
    check(r.kind != pd::RecordKind::Extension, "an extension is merged into its result, never a record of its own");
    pd::RecordPair pair;
    const std::size_t n = pd::encode(r, pair);
    check(n == (r.extended ? 2u : 1u), "an extended result is two records, anything else one");
    pd::JournalRecord back;
    bool follows = false;
    check(pd::decode(pair[0], back, &follows), "an encoded record decodes");
    check(follows == r.extended, "the result's flag says whether its extension follows");
    if (n == 2) {
      pd::JournalRecord ext;
      check(pd::decode(pair[1], ext) && ext.kind == pd::RecordKind::Extension && ext.sequence == r.sequence &&
                ext.load_id == r.load_id && ext.trigger_count == r.trigger_count && ext.legal == r.legal,
            "an extension decodes to its result's fields");
    } else {
      pd::RecordPair again;
      (void)pd::encode(back, again);
      check(pair[0] == again[0], "a decoded record encodes to the same bytes");
    }
  }

  auto mark = pd::read_sequence_mark(path);
  if (!mark) palvol::fuzz::check_refusal(mark.error().message, mark_path);
  check(mark.has_value() || (flags & 2), "no mark file reads as 0, not an error");
  const auto state = pd::replay(*scan, mark.value_or(0));
  std::set<std::uint32_t> seen;
  for (const auto& r : state.unacked) {
    check(r.kind == pd::RecordKind::Result, "only results are unacknowledged");
    check(r.sequence > state.last_acked, "an unacknowledged result is above the last acknowledged");
    check(r.sequence <= state.last_sequence, "an unacknowledged result is not above the last number");
    check(seen.insert(r.sequence).second, "each unacknowledged result once");
  }
  if (state.above_mark) check(state.last_sequence == *mark && state.last_readable < *mark, "above the mark means from the mark");
  return 0;
}
