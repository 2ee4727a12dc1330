#include "journal.hpp"

#include "palvol/platform/crc32.hpp"
#include "palvol/platform/log.hpp"

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <array>
#include <bit>
#include <cerrno>
#include <cstdarg>
#include <cstdio>
#include <cstring>
#include <iterator>
#include <utility>

namespace palvol::daemon {

namespace {
// The extension's fields into the result it belongs to.
void merge_extension(const JournalRecord& ext, JournalRecord& result) {
  result.extended = true;
  result.load_id = ext.load_id;
  result.speed_mm_s = ext.speed_mm_s;
  std::copy(std::begin(ext.offset_mm), std::end(ext.offset_mm), result.offset_mm);
  result.rotation_01deg = ext.rotation_01deg;
  std::copy(std::begin(ext.overhang_mm), std::end(ext.overhang_mm), result.overhang_mm);
  result.legal = ext.legal;
  result.legal_why_not = ext.legal_why_not;
  std::copy(std::begin(ext.rounded_mm), std::end(ext.rounded_mm), result.rounded_mm);
  result.trigger_count = ext.trigger_count;
}

// strerror() may format into a buffer it allocates; the description table does not.
const char* errno_text(int err) {
  const char* s = strerrordesc_np(err);
  return s != nullptr ? s : "unknown error";
}

bool write_all(int fd, const std::byte* p, std::size_t n) {
  while (n > 0) {
    const ssize_t w = ::write(fd, p, n);
    if (w < 0) {
      if (errno == EINTR) continue;
      return false;
    }
    p += w;
    n -= static_cast<std::size_t>(w);
  }
  return true;
}
}  // namespace

namespace {
// A file that is there must be a palvol journal (empty, or starting with the record magic, of
// which a torn first record holds at least a part): anything else at journal.path is refused,
// read and left as it is, never truncated or appended to.
Result<> is_journal(int fd, const std::filesystem::path& path) {
  std::array<std::byte, 4> head{};
  ssize_t n;
  do n = ::pread(fd, head.data(), head.size(), 0);
  while (n < 0 && errno == EINTR);
  if (n < 0) return fail(path.string() + ": cannot read journal: " + std::strerror(errno));
  static_assert(std::endian::native == std::endian::little);  // the records are written little-endian
  const auto magic = std::bit_cast<std::array<std::byte, 4>>(kJournalMagic);
  if (std::memcmp(head.data(), magic.data(), static_cast<std::size_t>(n)) != 0)
    return fail(path.string() +
                ": is not a palvol journal (it does not start with the record magic \"PVJ1\"); it is left untouched: move it "
                "away or set journal.path to another file");
  return {};
}
}  // namespace

// An extended result and its extension were written with one write() and fsync'ed together: a
// result whose extension is cut off at the tail is a torn record as one alone would be, and the
// file is cut back to before the result. In the middle, a result whose extension is damaged or
// missing is kept without it, and the damage reported.
Result<JournalScan> scan_journal(const std::filesystem::path& path) {
  JournalScan scan;
  const UniqueFd fd(::open(path.c_str(), O_RDONLY | O_CLOEXEC));
  if (!fd) {
    if (errno == ENOENT) return scan;  // no journal yet: nothing measured
    return fail(path.string() + ": cannot open journal: " + std::strerror(errno));
  }
  RecordBytes b;
  std::uint64_t offset = 0;
  PALVOL_CHECK(is_journal(fd.get(), path));
  bool awaiting = false;  // the last record is a result flagged as followed by its extension
  const auto orphan = [&](std::uint64_t at) {
    scan.issues.push_back({at, "result " + std::to_string(scan.records.back().sequence) +
                                   ": its extension record is missing or damaged; the result is kept without it"});
    awaiting = false;
  };
  for (;;) {
    std::size_t got = 0;
    while (got < b.size()) {
      const ssize_t n = ::read(fd.get(), b.data() + got, b.size() - got);
      if (n < 0 && errno == EINTR) continue;
      if (n <= 0) break;
      got += static_cast<std::size_t>(n);
    }
    if (got < b.size() && awaiting) {  // the pair's write torn (or ending after the result): never published
      offset -= b.size();
      scan.records.pop_back();
      scan.good_bytes = offset;
      scan.issues.push_back({offset,
                             "torn record (" + std::to_string(b.size() + got) + " of " + std::to_string(2 * b.size()) +
                                 " bytes: a result and its extension), skipped",
                             true});
      break;
    }
    if (got == 0) break;
    if (got < b.size()) {
      scan.issues.push_back(
          {offset, "torn record (" + std::to_string(got) + " of " + std::to_string(b.size()) + " bytes), skipped", true});
      break;
    }
    JournalRecord r;
    bool follows = false;
    if (!decode(b, r, &follows)) {
      if (awaiting) orphan(offset - b.size());
      scan.issues.push_back({offset, "bad checksum, record skipped"});
    } else if (r.kind == RecordKind::Extension) {
      if (awaiting && scan.records.back().sequence == r.sequence) {
        merge_extension(r, scan.records.back());
        awaiting = false;
      } else {
        if (awaiting) orphan(offset - b.size());
        scan.issues.push_back(
            {offset, "extension record of sequence " + std::to_string(r.sequence) + " without its result, skipped"});
      }
    } else {
      if (awaiting) orphan(offset - b.size());
      scan.records.push_back(r);
      awaiting = follows;
    }
    offset += b.size();
    scan.good_bytes = offset;
  }
  return scan;
}

namespace {
constexpr char kMarkMagic[4] = {'P', 'V', 'S', '1'};
constexpr std::size_t kMarkSize = 12;
}  // namespace

Result<std::uint32_t> read_sequence_mark(const std::filesystem::path& journal) {
  const std::string path = journal.string() + ".seq";
  const UniqueFd fd(::open(path.c_str(), O_RDONLY | O_CLOEXEC));
  if (!fd) {
    if (errno == ENOENT) return 0u;
    return fail(path + ": cannot open the sequence mark: " + std::strerror(errno));
  }
  std::array<std::byte, kMarkSize + 1> b{};
  ssize_t n;
  do n = ::pread(fd.get(), b.data(), b.size(), 0);
  while (n < 0 && errno == EINTR);
  if (n < 0) return fail(path + ": cannot read the sequence mark: " + std::strerror(errno));
  // Little-endian, as the records (the targets are): the u32 at byte 4, the CRC-32 of bytes 0-7 at 8.
  static_assert(std::endian::native == std::endian::little);
  std::uint32_t reserved = 0, crc = 0;
  std::memcpy(&reserved, b.data() + 4, 4);
  std::memcpy(&crc, b.data() + 8, 4);
  if (n != static_cast<ssize_t>(kMarkSize) || std::memcmp(b.data(), kMarkMagic, 4) != 0 || crc != crc32(std::span(b.data(), 8)))
    return fail(
        path +
        ": the sequence mark is damaged, so where numbering stands cannot be proven; palvold will not issue "
        "numbers it may have issued before: restore it, or remove it knowingly (numbering then goes on from the journal)");
  return reserved;
}

JournalState replay(const JournalScan& scan, std::uint32_t mark) {
  JournalState s;
  for (const auto& r : scan.records) {
    switch (r.kind) {
      case RecordKind::Extension:  // merged into its result by the scan
      case RecordKind::Event: break;
      case RecordKind::Result: s.last_sequence = std::max(s.last_sequence, r.sequence); break;
      case RecordKind::Ack: s.last_acked = std::max(s.last_acked, r.sequence); break;
      case RecordKind::Checkpoint:
        s.last_sequence = std::max(s.last_sequence, r.sequence);
        s.last_acked = std::max(s.last_acked, r.last_acked);
        break;
    }
  }
  for (const auto& r : scan.records)
    if (r.kind == RecordKind::Result && r.sequence > s.last_acked) s.unacked.push_back(r);
  // In the order they were issued, one of each: a rotation copies pending results into the new
  // file. Sorted, not searched, so that a damaged journal of 10^5 unacknowledged results starts
  // in milliseconds.
  const auto by_sequence = [](const JournalRecord& a, const JournalRecord& b) { return a.sequence < b.sequence; };
  std::stable_sort(s.unacked.begin(), s.unacked.end(), by_sequence);
  s.unacked.erase(std::unique(s.unacked.begin(), s.unacked.end(),
                              [](const JournalRecord& a, const JournalRecord& b) { return a.sequence == b.sequence; }),
                  s.unacked.end());
  // A journal read whole goes on from its last number, and so does one whose last write was torn
  // (that record was never fsync'ed, so never published). One with a corrupt whole record, or
  // gone, while the mark says numbers were issued, may have lost published ones: numbering then
  // goes on above every number the mark reserved, never below.
  const bool corrupt = std::any_of(scan.issues.begin(), scan.issues.end(), [](const JournalIssue& i) { return !i.torn; });
  if ((corrupt || scan.records.empty()) && mark > s.last_sequence) {
    s.last_readable = s.last_sequence;
    s.last_sequence = mark;
    s.above_mark = true;
  }
  return s;
}

Result<Journal> Journal::open(const std::filesystem::path& path, std::int64_t max_bytes, int keep_files, const JournalScan& scan,
                              std::uint32_t reserved) {
  Journal j;
  j.path_ = path.string();
  j.max_bytes_ = static_cast<std::uint64_t>(max_bytes);
  for (int k = 1; k <= keep_files; ++k) j.rotated_.push_back(j.path_ + "." + std::to_string(k));
  j.fresh_path_ = j.path_ + ".new";
  j.prev_path_ = j.path_ + ".prev";
  j.mark_path_ = j.path_ + ".seq";
  j.mark_tmp_ = j.path_ + ".seq.new";
  j.reserved_ = reserved;
  j.fd_.reset(::open(j.path_.c_str(), O_WRONLY | O_CREAT | O_CLOEXEC, 0640));
  if (!j.fd_) return fail(j.path_ + ": cannot open journal for writing: " + std::strerror(errno));
  const auto dir = path.parent_path().empty() ? std::filesystem::path(".") : path.parent_path();
  j.dir_fd_.reset(::open(dir.c_str(), O_RDONLY | O_DIRECTORY | O_CLOEXEC));
  if (!j.dir_fd_) return fail(dir.string() + ": cannot open journal directory: " + std::strerror(errno));
  // Cut a torn tail so that the next record starts on a record boundary.
  if (::ftruncate(j.fd_.get(), static_cast<off_t>(scan.good_bytes)) != 0 || ::fsync(j.fd_.get()) != 0)
    return fail(j.path_ + ": cannot cut the torn tail: " + std::strerror(errno));
  if (::lseek(j.fd_.get(), static_cast<off_t>(scan.good_bytes), SEEK_SET) < 0)
    return fail(j.path_ + ": seek: " + std::strerror(errno));
  j.size_ = scan.good_bytes;
  j.finish_rotation();
  return j;
}

JournalStatus Journal::failure(JournalStatus status, int err, const char* fmt, ...) {
  if (!failing_) {
    char what[256];
    va_list args;
    va_start(args, fmt);
    std::vsnprintf(what, sizeof what, fmt, args);
    va_end(args);
    log(LogCategory::Journal, LogLevel::Error, "%s: %s: %s (logged once until a record is written again)", path_.c_str(), what,
        errno_text(err));
  }
  failing_ = true;
  return status;
}

JournalStatus Journal::write_one(const JournalRecord& r) {
  RecordPair pair;
  const std::size_t bytes = encode(r, pair) * kJournalRecordSize;
  // A record that failed is cut off, so that the journal stays whole records, the next attempt
  // starts on a boundary and size_ stays the file's size: a partial one (disk full, file-size
  // limit) would misalign every record after it, and a whole one whose fsync failed was never
  // published, so its number goes to the next result, which must be the only record with it.
  const auto cut = [this] {
    if (::ftruncate(fd_.get(), static_cast<off_t>(size_)) == 0) (void)::lseek(fd_.get(), static_cast<off_t>(size_), SEEK_SET);
  };
  if (!write_all(fd_.get(), pair[0].data(), bytes)) {
    const int e = errno;
    cut();
    return failure(JournalStatus::WriteFailed, e, "write failed");
  }
  // fdatasync would do for the data, but the size changes too: fsync covers both.
  if (::fsync(fd_.get()) != 0) {
    const int e = errno;
    cut();
    return failure(JournalStatus::SyncFailed, e, "fsync failed");
  }
  size_ += bytes;
  if (failing_) log(LogCategory::Journal, LogLevel::Notice, "%s: records are written again", path_.c_str());
  failing_ = false;
  return JournalStatus::Ok;
}

// Crash-safe: the new file is written and synced whole as FILE.new; the current one gets a
// second name, FILE.prev, and one rename puts the new one in its place; only then do the rotated
// files shift and FILE.prev become FILE.1. A restart at any point finds the old journal or the
// new one at FILE, never none (open() finishes or undoes the rest); a failure before the rename
// leaves the old file in use and the rotated ones as they were, and loses nothing.
JournalStatus Journal::rotate(std::span<const JournalRecord> pending, std::uint32_t last_sequence, std::uint32_t last_acked) {
  UniqueFd fresh(::open(fresh_path_.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0640));
  if (!fresh) return failure(JournalStatus::RotateFailed, errno, "rotation: cannot create %s", fresh_path_.c_str());
  JournalRecord cp;
  cp.kind = RecordKind::Checkpoint;
  cp.sequence = last_sequence;
  cp.last_acked = last_acked;
  RecordPair pair;
  std::size_t bytes = encode(cp, pair) * kJournalRecordSize;
  bool written = write_all(fresh.get(), pair[0].data(), bytes);
  for (const auto& r : pending) {  // each with its extension
    const std::size_t n = encode(r, pair) * kJournalRecordSize;
    written = written && write_all(fresh.get(), pair[0].data(), n);
    bytes += n;
  }
  const auto undo = [&](JournalStatus st, int err, const char* what) {
    (void)::unlink(fresh_path_.c_str());
    (void)::unlink(prev_path_.c_str());
    return failure(st, err, "rotation: %s", what);
  };
  if (!written) return undo(JournalStatus::RotateFailed, errno, "cannot write the new file");
  if (::fsync(fresh.get()) != 0) return undo(JournalStatus::SyncFailed, errno, "fsync of the new file failed");
  if (::unlink(prev_path_.c_str()) != 0 && errno != ENOENT) return undo(JournalStatus::RotateFailed, errno, "cannot clear .prev");
  if (::link(path_.c_str(), prev_path_.c_str()) != 0)
    return undo(JournalStatus::RotateFailed, errno, "cannot link the journal as .prev (the directory needs hard links)");
  if (::rename(fresh_path_.c_str(), path_.c_str()) != 0)
    return undo(JournalStatus::RotateFailed, errno, "cannot put the new file in place");
  fd_ = std::move(fresh);
  size_ = bytes;
  if (::fsync(dir_fd_.get()) != 0) return failure(JournalStatus::SyncFailed, errno, "rotation: fsync of the directory failed");
  log(LogCategory::Journal, LogLevel::Info, "%s: rotated, %zu unacknowledged results carried over", path_.c_str(),
      pending.size());
  shift_rotated();
  return JournalStatus::Ok;
}

// FILE.1 ... FILE.keep move up one and FILE.prev becomes FILE.1. Failures here cost history, never
// the journal: they are logged, and the next rotation or start tries again.
void Journal::shift_rotated() {
  for (std::size_t k = rotated_.size(); k-- > 1;)
    if (::rename(rotated_[k - 1].c_str(), rotated_[k].c_str()) != 0 && errno != ENOENT)
      log(LogCategory::Journal, LogLevel::Warning, "%s: renaming %s to %s failed: %s", path_.c_str(), rotated_[k - 1].c_str(),
          rotated_[k].c_str(), errno_text(errno));
  if (::rename(prev_path_.c_str(), rotated_[0].c_str()) != 0 && errno != ENOENT)
    log(LogCategory::Journal, LogLevel::Warning, "%s: renaming %s to %s failed: %s", path_.c_str(), prev_path_.c_str(),
        rotated_[0].c_str(), errno_text(errno));
  (void)::fsync(dir_fd_.get());
}

// What a rotation cut short leaves: FILE.new (never in use: removed); FILE.prev the same file as
// FILE (the crash came before the rename: removed), or the old journal (after it: the shift is
// finished).
void Journal::finish_rotation() {
  (void)::unlink(fresh_path_.c_str());
  struct stat cur {
  }, prev{};
  if (::stat(prev_path_.c_str(), &prev) != 0) return;
  if (::fstat(fd_.get(), &cur) == 0 && cur.st_ino == prev.st_ino && cur.st_dev == prev.st_dev) {
    (void)::unlink(prev_path_.c_str());
    return;
  }
  shift_rotated();
}

JournalStatus Journal::rewrite(std::span<const JournalRecord> pending, std::uint32_t last_sequence, std::uint32_t last_acked) {
  return rotate(pending, last_sequence, last_acked);
}

// The mark replaced atomically (temporary file, fsync, rename, fsync of the directory), without
// allocating: its paths were built at open.
JournalStatus Journal::reserve(std::uint32_t through) {
  std::array<std::byte, kMarkSize> b{};
  std::memcpy(b.data(), kMarkMagic, 4);
  std::memcpy(b.data() + 4, &through, 4);
  const std::uint32_t crc = crc32(std::span(b.data(), 8));
  std::memcpy(b.data() + 8, &crc, 4);
  UniqueFd fd(::open(mark_tmp_.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0640));
  if (!fd) return failure(JournalStatus::WriteFailed, errno, "cannot create %s", mark_tmp_.c_str());
  if (!write_all(fd.get(), b.data(), b.size()))
    return failure(JournalStatus::WriteFailed, errno, "cannot write %s", mark_tmp_.c_str());
  if (::fsync(fd.get()) != 0) return failure(JournalStatus::SyncFailed, errno, "fsync of %s failed", mark_tmp_.c_str());
  if (::rename(mark_tmp_.c_str(), mark_path_.c_str()) != 0)
    return failure(JournalStatus::WriteFailed, errno, "renaming %s failed", mark_tmp_.c_str());
  if (::fsync(dir_fd_.get()) != 0) return failure(JournalStatus::SyncFailed, errno, "fsync of the directory failed");
  reserved_ = through;
  return JournalStatus::Ok;
}

JournalStatus Journal::append(const JournalRecord& r, std::span<const JournalRecord> pending, std::uint32_t last_sequence,
                              std::uint32_t last_acked) {
  // A number is reserved in the mark before it is issued.
  if (r.kind == RecordKind::Result && r.sequence > reserved_)
    if (auto s = reserve(r.sequence + kSequenceBlock - 1); s != JournalStatus::Ok) return s;
  const std::uint64_t needed = size_ + (r.kind == RecordKind::Result && r.extended ? 2 : 1) * kJournalRecordSize;
  if (needed > max_bytes_ && size_ > 0) {
    if (auto s = rotate(pending, last_sequence, last_acked); s != JournalStatus::Ok) return s;
  }
  return write_one(r);
}

// Out of line: inlined into a caller's std::expected<Journal, Error>, they make GCC 12 report a
// false -Wfree-nonheap-object (an unallocated object at address -1) in the Error's destructor.
Journal::Journal(Journal&&) noexcept = default;
Journal& Journal::operator=(Journal&&) noexcept = default;
Journal::~Journal() = default;

}  // namespace palvol::daemon
