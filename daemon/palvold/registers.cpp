#include "registers.hpp"

#include "palvol/base/version.hpp"
#include "palvol/platform/clock.hpp"
#include "palvol/platform/log.hpp"

#include <sys/eventfd.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cstdio>
#include <cstring>
#include <mutex>

namespace palvol::daemon {

namespace {
std::uint16_t hi(std::uint32_t v) { return static_cast<std::uint16_t>(v >> 16); }
std::uint16_t lo(std::uint32_t v) { return static_cast<std::uint16_t>(v & 0xFFFFu); }
std::uint32_t u32(const InputImage& r, int at) { return (static_cast<std::uint32_t>(r[at]) << 16) | r[at + 1]; }
}  // namespace

bool load_id_from_registers(std::span<const std::uint16_t> regs, LoadId& out) {
  if (regs.size() > static_cast<std::size_t>(reg::kLoadIdCount)) return false;
  LoadId id{};
  bool ended = false;
  for (std::size_t i = 0; i < 2 * regs.size(); ++i) {
    const auto c = static_cast<unsigned char>(i % 2 == 0 ? regs[i / 2] >> 8 : regs[i / 2] & 0xFFu);
    if (c == 0) {
      ended = true;
      continue;
    }
    if (ended || c < 0x20 || c > 0x7E) return false;
    id[i] = static_cast<char>(c);
  }
  out = id;
  return true;
}

void load_id_to_registers(const LoadId& id, std::span<std::uint16_t> regs) {
  for (std::size_t i = 0; i < regs.size() && 2 * i + 1 < id.size(); ++i)
    regs[i] =
        static_cast<std::uint16_t>((static_cast<unsigned char>(id[2 * i]) << 8) | static_cast<unsigned char>(id[2 * i + 1]));
}

const std::string* DeviceIdentity::object(int id) const {
  switch (id) {
    case 0x00: return &vendor;
    case 0x01: return &product_code;
    case 0x02: return &revision;
    case 0x03: return &vendor_url;
    case 0x04: return &product_name;
    case 0x05: return &model_name;
    case 0x06: return &application_name;
    case 0x80: return &checksum;
    default: return nullptr;
  }
}

DeviceIdentity device_identity(const std::string& model, std::uint32_t software_checksum) {
  DeviceIdentity d;
  d.vendor = "palvol";
  d.product_code = "palvold";
  d.revision = kVersion;
  d.vendor_url = "";  // no public site
  d.product_name = "palvol pallet dimensioner";
  d.model_name = model;
  d.application_name = "palvold";
  char text[96];
  std::snprintf(text, sizeof text, "crc32=%08x commit=%s", software_checksum, kBuildCommit);
  d.checksum = text;
  return d;
}

Result<> RegisterBoard::open() {
  event_.reset(::eventfd(0, EFD_CLOEXEC | EFD_NONBLOCK));
  if (!event_) return fail(std::string("modbus: eventfd: ") + std::strerror(errno));
  return {};
}

void RegisterBoard::publish(const InputImage& image) {
  std::lock_guard lock(mutex_);
  image_ = image;
}

bool RegisterBoard::take(RegisterWrite& w) {
  std::lock_guard lock(mutex_);
  if (count_ == 0) {
    std::uint64_t n = 0;
    (void)!::read(event_.get(), &n, sizeof n);  // emptied: the next post wakes the loop again
    return false;
  }
  w = mailbox_[head_];
  head_ = (head_ + 1) % mailbox_.size();
  --count_;
  return true;
}

LoadId RegisterBoard::take_load_id() {
  std::lock_guard lock(mutex_);
  const LoadId id = load_id_;
  load_id_ = LoadId{};
  return id;
}

void RegisterBoard::fill_load_id(std::span<std::uint16_t, reg::kLoadIdCount> regs) {
  std::lock_guard lock(mutex_);
  load_id_to_registers(load_id_, regs);
}

std::uint8_t RegisterBoard::write_load_id(std::span<const std::uint16_t> regs) {
  LoadId id;
  if (!load_id_from_registers(regs, id)) return kExIllegalValue;
  std::lock_guard lock(mutex_);
  load_id_ = id;
  return 0;
}

void RegisterBoard::fill_input(std::span<std::uint16_t, reg::kInputCount> regs) {
  std::lock_guard lock(mutex_);
  std::copy(image_.begin(), image_.end(), regs.begin());
}

std::uint8_t RegisterBoard::post(const RegisterWrite& w) {
  {
    std::lock_guard lock(mutex_);
    if (count_ == mailbox_.size()) return kExServerBusy;
    mailbox_[(head_ + count_++) % mailbox_.size()] = w;
  }
  const std::uint64_t one = 1;
  (void)!::write(event_.get(), &one, sizeof one);
  return 0;
}

std::uint8_t RegisterBoard::command(std::uint16_t value) {
  if (value == reg::kCommandTrigger) return post({RegisterWrite::Kind::Trigger, 0, monotonic_ns()});
  if (value == reg::kCommandClearFault) return post({RegisterWrite::Kind::ClearFault, 0, monotonic_ns()});
  return kExIllegalValue;
}

std::uint8_t RegisterBoard::acknowledge(std::uint32_t sequence) {
  bool published = false;
  {
    std::lock_guard lock(mutex_);
    const bool available = (image_[reg::kStatus] & kStatusResultAvailable) != 0;
    // The published result, or one taken already (a PLC that repeats its write because its reply
    // was lost must not get an error for it).
    published =
        (available && sequence == u32(image_, reg::kSequenceHi)) || (sequence != 0 && sequence <= u32(image_, reg::kLastAckedHi));
  }
  return published ? post({RegisterWrite::Kind::Ack, sequence, monotonic_ns()}) : kExIllegalValue;
}

CycleRegisters::CycleRegisters(Cycle& cycle, SoftwareTrigger& software, RegisterBoard& board, const LegalSettings& legal,
                               std::uint32_t software_checksum)
    : cycle_(cycle), software_(software), board_(board) {
  InputImage& d = device_;
  d[reg::kScaleInterval] = static_cast<std::uint16_t>(legal.enabled ? legal.scale_interval_mm : 0);
  for (int i = 0; i < 3; ++i) {
    d[reg::kMinDims + i] = static_cast<std::uint16_t>(legal.enabled ? legal.min_mm[i] : 0);
    d[reg::kMaxDims + i] = static_cast<std::uint16_t>(legal.enabled ? legal.max_mm[i] : 0);
  }
  d[reg::kChecksumHi] = hi(software_checksum);
  d[reg::kChecksumLo] = lo(software_checksum);
  d[reg::kSoftwareVersion] = static_cast<std::uint16_t>(kVersionMajor);
  d[reg::kSoftwareVersion + 1] = static_cast<std::uint16_t>(kVersionMinor);
  d[reg::kSoftwareVersion + 2] = static_cast<std::uint16_t>(kVersionPatch);
  d[reg::kMapVersion] = reg::kMapRevision;
}

void CycleRegisters::publish() {
  InputImage r = device_;
  r[reg::kStatus] = cycle_.status_word();
  r[reg::kFaultCode] = static_cast<std::uint16_t>(cycle_.fault());
  r[reg::kHeartbeat] = heartbeat;
  r[reg::kState] = static_cast<std::uint16_t>(cycle_.state());
  r[reg::kQueued] = static_cast<std::uint16_t>(cycle_.queued());
  r[reg::kOverruns] = static_cast<std::uint16_t>(std::min<std::uint32_t>(cycle_.overruns(), 65535));
  r[reg::kLastAckedHi] = hi(cycle_.last_acked());
  r[reg::kLastAckedLo] = lo(cycle_.last_acked());
  r[reg::kTriggerCount] = static_cast<std::uint16_t>(cycle_.triggers() & 0xFFFFu);
  r[reg::kRefusal] = static_cast<std::uint16_t>(cycle_.refused());
  const auto i16 = [](std::int16_t v) { return static_cast<std::uint16_t>(v); };  // two's complement; 0x8000 not known
  for (int i = reg::kSpeed; i < reg::kTimeMs; ++i) r[i] = i16(kNotKnown);
  if (const JournalRecord* p = cycle_.published()) {
    r[reg::kSequenceHi] = hi(p->sequence);
    r[reg::kSequenceLo] = lo(p->sequence);
    r[reg::kVolumeHi] = hi(p->volume_cm3);
    r[reg::kVolumeLo] = lo(p->volume_cm3);
    r[reg::kLength] = p->length_mm;
    r[reg::kWidth] = p->width_mm;
    r[reg::kHeight] = p->height_mm;
    r[reg::kValidity] = p->valid;
    r[reg::kReason] = static_cast<std::uint16_t>(p->reasons & 0xFFFFu);
    r[reg::kMethod] = p->method;
    r[reg::kComputeTime] = p->compute_time_100us;
    const auto secs = static_cast<std::uint32_t>(p->time_ns / 1'000'000'000);
    r[reg::kTimeHi] = hi(secs);
    r[reg::kTimeLo] = lo(secs);
    r[reg::kCalibrationHi] = hi(p->calibration_id);
    r[reg::kCalibrationLo] = lo(p->calibration_id);
    load_id_to_registers(p->load_id, std::span(r).subspan(reg::kLoadId, reg::kLoadIdCount));
    r[reg::kSpeed] = i16(p->speed_mm_s);
    r[reg::kOffsetX] = i16(p->offset_mm[0]);
    r[reg::kOffsetY] = i16(p->offset_mm[1]);
    r[reg::kRotation] = i16(p->rotation_01deg);
    for (int i = 0; i < 4; ++i) r[reg::kOverhang + i] = i16(p->overhang_mm[i]);
    const auto ms = static_cast<std::uint64_t>(p->time_ns / 1'000'000);
    for (int i = 0; i < 4; ++i) r[reg::kTimeMs + i] = static_cast<std::uint16_t>(ms >> (48 - 16 * i));
    r[reg::kLegal] = p->legal;
    r[reg::kLegalWhyNot] = p->legal_why_not;
    for (int i = 0; i < 3; ++i) r[reg::kRounded + i] = p->rounded_mm[i];
  }
  board_.publish(r);
}

void CycleRegisters::apply_writes() {
  bool any = false;
  for (RegisterWrite w; board_.take(w); any = true) {
    switch (w.kind) {
      case RegisterWrite::Kind::Trigger:
        // The software trigger: measured like a barrier's edge, through the same event path.
        if (!software_.fire(TriggerEvent::Kind::PalletPresent, w.at_ns))
          log(LogCategory::Modbus, LogLevel::Warning,
              "the trigger command was not taken (the software trigger is stopped or its queue is full)");
        break;
      case RegisterWrite::Kind::ClearFault: cycle_.clear_fault(Cycle::Clock::now()); break;
      case RegisterWrite::Kind::Ack:
        (void)cycle_.ack(w.sequence);  // checked against the image it was answered from; a repeat is AlreadyTaken
        break;
    }
  }
  if (any) publish();
}

}  // namespace palvol::daemon
