// Modbus TCP (several clients at once) and Modbus RTU for the PLC, with libmodbus. The register
// map is docs/modbus.md. One select() covers the listening socket, every client socket and the
// serial line, so the server never waits longer than the caller's timeout, and each request's
// bytes are bounded by the byte timeout: a client that stalls mid-request is dropped, not waited for.
#pragma once

#include "config.hpp"

#include "palvol/base/result.hpp"
#include "palvol/platform/unique_fd.hpp"

#include <sys/select.h>

#include <chrono>
#include <cstdint>
#include <span>
#include <vector>

struct _modbus;
struct _modbus_mapping_t;

namespace palvol::daemon {

// Input registers (function 04), 0-based addresses. 32-bit values: high word first.
namespace reg {
inline constexpr int kStatus = 0, kFaultCode = 1, kHeartbeat = 2, kState = 3, kSequenceHi = 4, kSequenceLo = 5, kVolumeHi = 6,
                     kVolumeLo = 7, kLength = 8, kWidth = 9, kHeight = 10, kValidity = 11, kReason = 12, kMethod = 13,
                     kComputeTime = 14, kQueued = 15, kOverruns = 16, kTimeHi = 17, kTimeLo = 18, kCalibrationHi = 19,
                     kCalibrationLo = 20, kLastAckedHi = 21, kLastAckedLo = 22;
inline constexpr int kInputCount = 23;
// Holding registers (functions 03, 06, 16).
inline constexpr int kCommand = 0, kAckHi = 1, kAckLo = 2;
inline constexpr int kHoldingCount = 3;
inline constexpr std::uint16_t kCommandTrigger = 1, kCommandClearFault = 2;
}  // namespace reg

// Modbus exception codes the server answers with.
inline constexpr std::uint8_t kExIllegalFunction = 1, kExIllegalAddress = 2, kExIllegalValue = 3;

// What the registers mean: the daemon implements it over the measuring cycle.
class RegisterHandler {
 public:
  virtual ~RegisterHandler() = default;
  virtual void fill_input(std::span<std::uint16_t, reg::kInputCount> regs) = 0;
  // 0 when accepted, else the exception code to answer with.
  virtual std::uint8_t command(std::uint16_t value) = 0;
  virtual std::uint8_t acknowledge(std::uint32_t sequence) = 0;
};

struct ServerStats {
  std::uint64_t requests = 0, exceptions = 0, dropped_requests = 0, clients_accepted = 0, clients_refused = 0;
  std::uint64_t other_unit = 0;  // TCP requests for another unit id, left unanswered
  std::uint64_t writes_refused = 0, clients_evicted = 0, clients_idle = 0;
};

class ModbusServer {
 public:
  // Binds the TCP port and opens the serial line as configured. Start-up only.
  [[nodiscard]] static Result<ModbusServer> open(const ModbusSettings& settings, RegisterHandler& handler);

  // Waits at most `timeout` for requests and serves every one that arrived. `extra_fd` (e.g. a
  // signalfd) is waited on too; returns true when it became readable.
  bool serve(std::chrono::milliseconds timeout, int extra_fd);

  [[nodiscard]] int tcp_port() const { return tcp_port_; }
  [[nodiscard]] const ServerStats& stats() const { return stats_; }

  ModbusServer(ModbusServer&&) noexcept;
  ModbusServer& operator=(ModbusServer&&) noexcept;
  ModbusServer(const ModbusServer&) = delete;
  ModbusServer& operator=(const ModbusServer&) = delete;
  ~ModbusServer();

 private:
  ModbusServer() = default;
  void close_all();
  struct Client;
  // A request of `client` (nullptr: the serial line). A write from a client outside write_allow
  // gets exception 1 and is named in the log once per connection.
  void handle(_modbus* ctx, const std::uint8_t* req, int len, Client* client);
  void accept_client();
  void drop_idle(std::chrono::steady_clock::time_point now);
  [[nodiscard]] std::uint8_t precheck(_modbus* ctx, const std::uint8_t* req, int len);

  RegisterHandler* handler_ = nullptr;
  _modbus* tcp_ = nullptr;
  _modbus* rtu_ = nullptr;
  _modbus_mapping_t* mapping_ = nullptr;
  UniqueFd listen_fd_;  // ours: libmodbus made it, we close it
  int rtu_fd_ = -1;     // libmodbus's: modbus_close() closes it
  int tcp_port_ = 0;
  int max_clients_ = 0;
  std::uint8_t unit_id_ = 1;  // the one TCP answers (and 255)
  std::chrono::steady_clock::duration idle_timeout_{};
  std::chrono::milliseconds byte_timeout_{200};
  bool writes_restricted_ = false;
  std::vector<Ipv4Net> write_allow_;
  struct Client {
    UniqueFd fd;                                   // accepted by us
    char peer[48];                                 // "10.0.0.5:50122", for the log
    std::uint32_t ip = 0;                          // host order
    std::chrono::steady_clock::time_point last{};  // connected, or its last request
    bool may_write = true, warned = false;
  };
  std::vector<Client> clients_;      // capacity max_clients, reserved at open
  std::vector<std::uint8_t> query_;  // one request buffer (MODBUS_MAX_ADU_LENGTH)
  ServerStats stats_;
};

}  // namespace palvol::daemon
