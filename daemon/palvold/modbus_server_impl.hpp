// The Modbus server's insides, shared by its TCP side (modbus_server.cpp) and its serial line
// (modbus_rtu.cpp). Everything here belongs to the server's thread, but the stats, which the
// daemon reads under their lock.
#pragma once

#include "modbus_frame.hpp"
#include "modbus_server.hpp"

#include "palvol/platform/log.hpp"

#include <modbus.h>

#include <netinet/in.h>
#include <poll.h>

#include <array>
#include <chrono>
#include <mutex>
#include <string>
#include <thread>
#include <vector>

namespace palvol::daemon {

using Clock = std::chrono::steady_clock;

struct ModbusServer::Impl {
  struct Client {
    UniqueFd fd;                  // accepted by us, non-blocking
    char peer[48]{};              // "10.0.0.5:50122", for the log
    Clock::time_point last{};     // connected, or its last request for this unit
    Clock::time_point started{};  // the first byte of the request coming in
    bool may_write = true, warned = false;
    int have = 0;  // bytes of that request so far
    std::array<std::uint8_t, frame::kMaxTcpBytes> buf{};
  };
  struct Line {  // the serial line's request coming in
    int have = 0;
    bool discarding = false;  // after a bad frame: bytes dropped until the line is silent
    Clock::time_point started{}, last_byte{};
    std::array<std::uint8_t, frame::kMaxRtuBytes> buf{};
  };

  RegisterHandler* handler = nullptr;
  modbus_t* tcp = nullptr;
  modbus_t* rtu = nullptr;
  modbus_mapping_t* mapping = nullptr;
  UniqueFd listen_fd;  // ours: libmodbus made it, we close it
  int rtu_fd = -1;     // libmodbus's: modbus_close() closes it; -1 while the line is away
  std::string rtu_device;
  Clock::time_point rtu_retry{};     // when to open a line that went away again
  Clock::time_point accept_again{};  // accept() failed (no descriptors left): paused until then
  UniqueFd stop_fd;                  // an eventfd: the thread's stop()
  int tcp_port = 0;
  int max_clients = 0;
  std::uint8_t unit_id = 1;   // the one TCP answers (and 255)
  std::uint8_t rtu_unit = 1;  // the line's address
  Clock::duration idle_timeout{}, request_timeout{}, byte_timeout{}, rtu_frame_time{};
  bool writes_restricted = false;
  std::vector<Ipv4Net> write_allow;
  std::vector<Client> clients;  // capacity max_clients, reserved at open
  std::vector<pollfd> fds;      // capacity max_clients + 3, reserved at open
  Line line;
  // Lines about clients, at most kChurnLines a window of kChurnWindow: a port under siege must not
  // flood the log (and the disk under it).
  static constexpr int kChurnLines = 50;
  static constexpr auto kChurnWindow = std::chrono::seconds(10);
  int churn_lines = 0;
  std::uint64_t churn_unlogged = 0;
  Clock::time_point churn_since{};
  mutable std::mutex stats_mutex;  // the stats, read by another thread
  ServerStats stats;
  std::thread thread;

  ~Impl() { close_all(); }
  void close_all();
  void loop();
  void serve(std::chrono::milliseconds timeout);
  [[nodiscard]] int wait_ms(Clock::time_point now, std::chrono::milliseconds most) const;
  void receive_tcp(std::size_t i, Clock::time_point now);
  enum class Answer : std::uint8_t { Sent, NotModbus, NotSent };
  [[nodiscard]] Answer tcp_request(Client& c, int size, Clock::time_point now);
  // The serial line (modbus_rtu.cpp).
  void receive_rtu(Clock::time_point now, short revents);
  [[nodiscard]] bool rtu_request(int size);
  void expire_line(Clock::time_point now);
  void line_lost(Clock::time_point now, const char* why);
  void reopen_line(Clock::time_point now);
  [[nodiscard]] bool handle(modbus_t* ctx, const std::uint8_t* req, int len, Client* client, bool reply);
  [[nodiscard]] std::uint8_t precheck(modbus_t* ctx, const std::uint8_t* req, int len);
  [[nodiscard]] bool identify(modbus_t* ctx, const std::uint8_t* req, int len, bool reply);
  void accept_client(Clock::time_point now);
  void add_client(UniqueFd fd, const sockaddr_in& peer, Clock::time_point now);
  void drop(std::size_t i, LogLevel level, const char* why);
  void expire(Clock::time_point now);
  [[nodiscard]] bool churn(Clock::time_point now);
  template <class F>
  void count(F&& f) {
    std::lock_guard lock(stats_mutex);
    f(stats);
  }
};

}  // namespace palvol::daemon
