// Modbus TCP (several clients at once) and Modbus RTU for the PLC, served from a thread of its
// own. The register map is docs/modbus.md; what the registers hold is the RegisterHandler's
// (registers.hpp: an image the cycle publishes, a mailbox for the writes), so an answer never
// waits for a measurement, a capture or a disk write.
//
// The server frames requests itself on non-blocking descriptors, one poll() over the listening
// socket, the clients and the serial line: a request must arrive whole within
// modbus.request_timeout_s of its first byte (RTU: and each byte within byte_timeout_s of the
// one before), so a slow or stalled client costs the others nothing. libmodbus composes the
// replies, but function 43's (Read Device Identification, modbus_ident.hpp).
#pragma once

#include "config.hpp"

#include "palvol/base/result.hpp"
#include "palvol/platform/unique_fd.hpp"

#include <chrono>
#include <cstdint>
#include <memory>
#include <span>
#include <string>

namespace palvol::daemon {

// Input registers (function 04), 0-based addresses. 32- and 64-bit values: high word first.
namespace reg {
inline constexpr int kStatus = 0, kFaultCode = 1, kHeartbeat = 2, kState = 3, kSequenceHi = 4, kSequenceLo = 5, kVolumeHi = 6,
                     kVolumeLo = 7, kLength = 8, kWidth = 9, kHeight = 10, kValidity = 11, kReason = 12, kMethod = 13,
                     kComputeTime = 14, kQueued = 15, kOverruns = 16, kTimeHi = 17, kTimeLo = 18, kCalibrationHi = 19,
                     kCalibrationLo = 20, kLastAckedHi = 21, kLastAckedLo = 22;
// Map v2, appended: the trigger's bookkeeping, the published result's load ID, placement, time in
// ms and legal-for-trade verdict, then the device's legal-for-trade block.
inline constexpr int kTriggerCount = 23, kRefusal = 24, kLoadId = 25, kSpeed = 35, kOffsetX = 36, kOffsetY = 37, kRotation = 38,
                     kOverhang = 39, kTimeMs = 43, kLegal = 47, kLegalWhyNot = 48, kRounded = 49, kScaleInterval = 52,
                     kMinDims = 53, kMaxDims = 56, kChecksumHi = 59, kChecksumLo = 60, kSoftwareVersion = 61, kMapVersion = 64;
inline constexpr int kInputCount = 65;
inline constexpr std::uint16_t kMapRevision = 2;
// Holding registers (functions 03, 06, 16).
inline constexpr int kCommand = 0, kAckHi = 1, kAckLo = 2, kLoadIdHolding = 3;
inline constexpr int kLoadIdCount = 10;  // 20 characters, 2 a register, high byte first
inline constexpr int kHoldingCount = 13;
inline constexpr std::uint16_t kCommandTrigger = 1, kCommandClearFault = 2;
}  // namespace reg

// What function 43 / MEI type 14 (Read Device Identification) answers: objects 0x00-0x06 (basic
// and regular) and the private 0x80.
struct DeviceIdentity {
  std::string vendor, product_code, revision;                          // 0x00-0x02, basic
  std::string vendor_url, product_name, model_name, application_name;  // 0x03-0x06, regular
  std::string checksum;                                                // 0x80: the software's CRC-32 and build commit
  [[nodiscard]] const std::string* object(int id) const;               // nullptr: no such object
};

// Modbus exception codes the server answers with.
inline constexpr std::uint8_t kExIllegalFunction = 1, kExIllegalAddress = 2, kExIllegalValue = 3, kExServerBusy = 6;

// What the registers mean. Called from the server's thread.
class RegisterHandler {
 public:
  virtual ~RegisterHandler() = default;
  virtual void fill_input(std::span<std::uint16_t, reg::kInputCount> regs) = 0;
  // 0 when accepted, else the exception code to answer with.
  virtual std::uint8_t command(std::uint16_t value) = 0;
  virtual std::uint8_t acknowledge(std::uint32_t sequence) = 0;
  // The load ID the PLC wrote (holding registers 3-12), read back.
  virtual void fill_load_id(std::span<std::uint16_t, reg::kLoadIdCount> regs) = 0;
  // A write at holding register 3 of 1 to 10 registers: the ID becomes their characters.
  virtual std::uint8_t write_load_id(std::span<const std::uint16_t> regs) = 0;
  [[nodiscard]] virtual const DeviceIdentity& identity() const = 0;
};

struct ServerStats {
  std::uint64_t requests = 0, exceptions = 0, dropped_requests = 0, clients_accepted = 0, clients_refused = 0;
  std::uint64_t other_unit = 0;  // requests for another unit id, left unanswered
  std::uint64_t writes_refused = 0, clients_evicted = 0, clients_idle = 0;
};

class ModbusServer {
 public:
  // Binds the TCP port and opens the serial line as configured. Start-up only.
  [[nodiscard]] static Result<ModbusServer> open(const ModbusSettings& settings, RegisterHandler& handler);

  // The server's thread, serving until stop(). Start-up only.
  [[nodiscard]] Result<> start();
  // Stops and joins the thread (also done by the destructor). The stats are final after it.
  void stop();

  // One pass of the thread's loop: waits at most `timeout` and serves what came. For the tests
  // and the fuzzer, which drive the server without its thread; not while it runs.
  void serve_once(std::chrono::milliseconds timeout);
  // Takes a connected stream socket as a TCP client, as if accepted (a test's socketpair).
  void adopt_client(UniqueFd fd);

  [[nodiscard]] int tcp_port() const;
  [[nodiscard]] ServerStats stats() const;

  ModbusServer(ModbusServer&&) noexcept;
  ModbusServer& operator=(ModbusServer&&) noexcept;
  ~ModbusServer();

 private:
  struct Impl;
  explicit ModbusServer(std::unique_ptr<Impl> impl);
  std::unique_ptr<Impl> impl_;
};

}  // namespace palvol::daemon
