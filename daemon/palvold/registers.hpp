// The Modbus register map (docs/modbus.md) between the measuring cycle and the Modbus server's
// thread. The cycle publishes an image of the input registers after each of its steps; the
// server answers reads from the last image, and checks writes against it and leaves them in a
// mailbox that the cycle empties at its next turn. So no answer waits for a measurement, a
// capture or a disk write, and a write takes effect at most one cycle step after its answer.
#pragma once

#include "cycle.hpp"
#include "modbus_server.hpp"

#include "palvol/base/result.hpp"
#include "palvol/hal/trigger.hpp"
#include "palvol/platform/pi_mutex.hpp"
#include "palvol/platform/unique_fd.hpp"

#include <array>
#include <cstdint>
#include <string>
#include <utility>

namespace palvol::daemon {

using InputImage = std::array<std::uint16_t, reg::kInputCount>;

// The load ID's registers (holding 3-12, input 25-34): 2 characters a register, high byte first,
// NUL-padded. False when a character is neither printable ASCII (0x20-0x7E) nor NUL, or a
// character follows a NUL; `regs` (1 to 10 registers) gives the ID's first characters, the rest
// are NUL.
[[nodiscard]] bool load_id_from_registers(std::span<const std::uint16_t> regs, LoadId& out);
void load_id_to_registers(const LoadId& id, std::span<std::uint16_t> regs);

// What function 43 answers for this device: the version and build from palvol/base/version.hpp,
// `model` (the arch's name), the software checksum.
[[nodiscard]] DeviceIdentity device_identity(const std::string& model, std::uint32_t software_checksum);

// A write the PLC made, waiting for the cycle.
struct RegisterWrite {
  enum class Kind : std::uint8_t { Trigger, ClearFault, Ack };
  Kind kind = Kind::Trigger;
  std::uint32_t sequence = 0;  // Ack
  std::int64_t at_ns = 0;      // when it was answered, CLOCK_MONOTONIC: a trigger's moment
};

// Shared by the two threads; each call holds its lock for a copy of a few dozen bytes. The lock
// inherits priority: the cycle's thread (SCHED_FIFO under [realtime]) waiting for it never waits
// for more than the Modbus thread's copy.
class RegisterBoard final : public RegisterHandler {
 public:
  static constexpr std::size_t kMailbox = 32;  // writes waiting; a PLC writes a few per pallet

  // The eventfd that wakes the cycle's loop when a write waits. Start-up only.
  [[nodiscard]] Result<> open();
  void set_identity(DeviceIdentity identity) { identity_ = std::move(identity); }  // start-up only
  [[nodiscard]] int wake_fd() const { return event_.get(); }

  // The cycle's side.
  void publish(const InputImage& image);
  // The oldest write waiting; false when there is none.
  [[nodiscard]] bool take(RegisterWrite& w);
  // The load ID as the PLC wrote it, for the trigger taken now; the registers read empty after.
  [[nodiscard]] LoadId take_load_id();

  // The server's side. A command or acknowledgement is checked against the image (exception 3
  // for a sequence not published), then waits in the mailbox (exception 6 when it is full).
  void fill_input(std::span<std::uint16_t, reg::kInputCount> regs) override;
  std::uint8_t command(std::uint16_t value) override;
  std::uint8_t acknowledge(std::uint32_t sequence) override;
  void fill_load_id(std::span<std::uint16_t, reg::kLoadIdCount> regs) override;
  // Written at once (not through the mailbox), so that a trigger written after it finds it.
  std::uint8_t write_load_id(std::span<const std::uint16_t> regs) override;
  [[nodiscard]] const DeviceIdentity& identity() const override { return identity_; }

 private:
  [[nodiscard]] std::uint8_t post(const RegisterWrite& w);

  mutable PiMutex mutex_;
  InputImage image_{};
  std::array<RegisterWrite, kMailbox> mailbox_{};
  std::size_t head_ = 0, count_ = 0;
  LoadId load_id_{};
  DeviceIdentity identity_;
  UniqueFd event_;
};

// The cycle's side of the map: the image made from the cycle's state, the writes applied to it.
class CycleRegisters {
 public:
  // `legal` and `software_checksum`: the device's legal-for-trade block (registers 52-63).
  CycleRegisters(Cycle& cycle, SoftwareTrigger& software, RegisterBoard& board, const LegalSettings& legal = {},
                 std::uint32_t software_checksum = 0);
  std::uint16_t heartbeat = 0;  // counted up once a second by the daemon's loop

  void publish();
  // Every write waiting, applied in the order they were answered.
  void apply_writes();

 private:
  Cycle& cycle_;
  SoftwareTrigger& software_;
  RegisterBoard& board_;
  InputImage device_{};  // the registers that do not change while running: 52-64
};

}  // namespace palvol::daemon
