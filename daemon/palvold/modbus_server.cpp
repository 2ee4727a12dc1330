#include "modbus_server.hpp"

#include "palvol/platform/log.hpp"

#include <modbus.h>

#include <arpa/inet.h>
#include <fcntl.h>
#include <netinet/in.h>
#include <poll.h>
#include <sys/socket.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <utility>

namespace palvol::daemon {

namespace {
std::uint16_t be16(const std::uint8_t* p) { return static_cast<std::uint16_t>((p[0] << 8) | p[1]); }

// A Modbus TCP request as the specification frames it: protocol id 0 and the MBAP length field
// counting the unit id and the PDU that came (libmodbus reads the PDU by its function code and
// leaves both unchecked). Anything else is not Modbus: an HTTP line, noise.
bool mbap_ok(const std::uint8_t* q, int len) { return len >= 8 && q[2] == 0 && q[3] == 0 && be16(q + 4) == len - 6; }

// A request of a function libmodbus does not size (diagnostics 0x08, device identification 0x2B,
// file records...): it reads the header and the function code only, and the MBAP length says
// how many bytes of the PDU are still to come (at most the 253 a PDU may have). Those are read
// (within the byte timeout) so that the function can be refused, not the client dropped.
bool rest_of_unsized(int fd, const std::uint8_t* q, int len, std::chrono::milliseconds wait) {
  if (len != 8 || q[2] != 0 || q[3] != 0) return false;
  const int total = be16(q + 4);  // unit id + PDU
  if (total <= 2 || total > 254) return false;
  std::uint8_t rest[256];
  int missing = total - 2, got = 0;
  while (got < missing) {
    pollfd p{fd, POLLIN, 0};
    if (::poll(&p, 1, static_cast<int>(wait.count())) <= 0) return false;
    const ssize_t n = ::recv(fd, rest + got, static_cast<std::size_t>(missing - got), 0);
    if (n <= 0) return false;
    got += static_cast<int>(n);
  }
  return true;
}
// The unit ids a TCP request may name: the configured one, or 255 ("no sub-unit", what the
// Modbus TCP guide has a client put when the connection itself names the device).
constexpr std::uint8_t kNoSubUnit = 0xFF;

// "10.0.0.5:50122" (modbus_new_tcp listens on IPv4 only).
void peer_name(const sockaddr_in& sa, char (&out)[48]) {
  char ip[INET_ADDRSTRLEN] = "?";
  ::inet_ntop(AF_INET, &sa.sin_addr, ip, sizeof ip);
  std::snprintf(out, sizeof out, "%s:%u", ip, static_cast<unsigned>(ntohs(sa.sin_port)));
}

void split_timeout(double s, std::uint32_t& sec, std::uint32_t& usec) {
  sec = static_cast<std::uint32_t>(s);
  usec = static_cast<std::uint32_t>(std::lround((s - sec) * 1e6));
}
}  // namespace

Result<ModbusServer> ModbusServer::open(const ModbusSettings& settings, RegisterHandler& handler) {
  ModbusServer s;
  s.handler_ = &handler;
  s.query_.resize(MODBUS_MAX_ADU_LENGTH);
  s.mapping_ = modbus_mapping_new_start_address(0, 0, 0, 0, 0, reg::kHoldingCount, 0, reg::kInputCount);
  if (!s.mapping_) return fail(std::string("modbus: cannot allocate the register map: ") + modbus_strerror(errno));
  std::uint32_t sec = 0, usec = 0;
  split_timeout(settings.byte_timeout_s, sec, usec);
  if (settings.tcp.enabled) {
    const auto& t = settings.tcp;
    s.tcp_ = modbus_new_tcp(t.bind.c_str(), t.port);
    if (!s.tcp_) return fail(std::string("modbus tcp: ") + modbus_strerror(errno));
    modbus_set_byte_timeout(s.tcp_, sec, usec);
    modbus_set_indication_timeout(s.tcp_, sec, usec);
    s.listen_fd_.reset(modbus_tcp_listen(s.tcp_, t.max_clients));
    if (!s.listen_fd_)
      return fail("modbus tcp: cannot listen on " + t.bind + ":" + std::to_string(t.port) + ": " + modbus_strerror(errno));
    ::fcntl(s.listen_fd_.get(), F_SETFD, FD_CLOEXEC);
    sockaddr_in sa{};
    socklen_t len = sizeof sa;
    if (::getsockname(s.listen_fd_.get(), reinterpret_cast<sockaddr*>(&sa), &len) == 0) s.tcp_port_ = ntohs(sa.sin_port);
    s.max_clients_ = t.max_clients;
    s.idle_timeout_ =
        std::chrono::duration_cast<std::chrono::steady_clock::duration>(std::chrono::duration<double>(t.idle_timeout_s));
    s.writes_restricted_ = t.writes_restricted;
    s.write_allow_ = t.write_allow;
    s.unit_id_ = static_cast<std::uint8_t>(settings.unit_id);
    s.byte_timeout_ = std::chrono::milliseconds(std::max<long>(1, std::lround(settings.byte_timeout_s * 1000)));
    s.clients_.reserve(static_cast<std::size_t>(t.max_clients));
  }
  if (settings.rtu.enabled) {
    const auto& r = settings.rtu;
    s.rtu_ = modbus_new_rtu(r.device.c_str(), r.baud, r.parity, 8, r.stop_bits);
    if (!s.rtu_) return fail("modbus rtu: " + r.device + ": " + modbus_strerror(errno));
    modbus_set_slave(s.rtu_, r.unit_id);
    modbus_set_byte_timeout(s.rtu_, sec, usec);
    modbus_set_indication_timeout(s.rtu_, sec, usec);
    if (modbus_connect(s.rtu_) != 0) return fail("modbus rtu: cannot open " + r.device + ": " + modbus_strerror(errno));
    s.rtu_fd_ = modbus_get_socket(s.rtu_);
  }
  return s;
}

std::uint8_t ModbusServer::precheck(_modbus* ctx, const std::uint8_t* req, int len) {
  const int h = modbus_get_header_length(ctx);
  if (len < h + 1) return kExIllegalFunction;
  const std::uint8_t function = req[h];
  switch (function) {
    case MODBUS_FC_READ_HOLDING_REGISTERS:
    case MODBUS_FC_READ_INPUT_REGISTERS:
    case MODBUS_FC_READ_COILS:
    case MODBUS_FC_READ_DISCRETE_INPUTS:
    case MODBUS_FC_WRITE_SINGLE_COIL:
    case MODBUS_FC_WRITE_MULTIPLE_COILS:
      return 0;  // libmodbus checks the addresses against the map (no coils or discrete inputs)
    case MODBUS_FC_WRITE_SINGLE_REGISTER: {
      if (len < h + 5) return kExIllegalValue;
      const int addr = be16(req + h + 1);
      const std::uint16_t value = be16(req + h + 3);
      // Half of the 32-bit acknowledgement alone is meaningless: it has to come in one write.
      if (addr != reg::kCommand) return kExIllegalAddress;
      return handler_->command(value);
    }
    case MODBUS_FC_WRITE_MULTIPLE_REGISTERS: {
      if (len < h + 6) return kExIllegalValue;
      const int addr = be16(req + h + 1);
      const int count = be16(req + h + 3);
      const int bytes = req[h + 5];
      if (count < 1 || count > MODBUS_MAX_WRITE_REGISTERS || bytes != 2 * count || len < h + 6 + bytes) return kExIllegalValue;
      const std::uint8_t* v = req + h + 6;
      if (addr == reg::kCommand && count == 1) return handler_->command(be16(v));
      if (addr == reg::kAckHi && count == 2)
        return handler_->acknowledge((static_cast<std::uint32_t>(be16(v)) << 16) | be16(v + 2));
      return kExIllegalAddress;
    }
    default:
      // Read/write-multiple, mask-write, diagnostics...: not part of the map.
      return kExIllegalFunction;
  }
}

void ModbusServer::handle(_modbus* ctx, const std::uint8_t* req, int len, Client* client) {
  ++stats_.requests;
  const int h = modbus_get_header_length(ctx);
  const std::uint8_t function = len > h ? req[h] : 0;
  const bool writes = function == MODBUS_FC_WRITE_SINGLE_COIL || function == MODBUS_FC_WRITE_SINGLE_REGISTER ||
                      function == MODBUS_FC_WRITE_MULTIPLE_COILS || function == MODBUS_FC_WRITE_MULTIPLE_REGISTERS;
  if (writes && client && !client->may_write) {
    ++stats_.exceptions;
    ++stats_.writes_refused;
    if (!client->warned)
      log(LogCategory::Modbus, LogLevel::Warning, "client %s: a write refused (exception 1): not in modbus.tcp.write_allow",
          client->peer);
    client->warned = true;
    modbus_reply_exception(ctx, req, kExIllegalFunction);
    return;
  }
  const auto input = std::span<std::uint16_t, reg::kInputCount>(mapping_->tab_input_registers, reg::kInputCount);
  handler_->fill_input(input);
  mapping_->tab_registers[reg::kAckHi] = input[reg::kLastAckedHi];
  mapping_->tab_registers[reg::kAckLo] = input[reg::kLastAckedLo];
  if (const std::uint8_t ex = precheck(ctx, req, len); ex != 0) {
    ++stats_.exceptions;
    modbus_reply_exception(ctx, req, ex);
    return;
  }
  modbus_reply(ctx, req, len, mapping_);
  // The command register reads 0 (a command is an event, not a state); the ack reads the last taken.
  mapping_->tab_registers[reg::kCommand] = 0;
}

bool ModbusServer::serve(std::chrono::milliseconds timeout, int extra_fd) {
  fd_set rd;
  FD_ZERO(&rd);
  int maxfd = -1;
  const auto add = [&](int fd) {
    if (fd < 0) return;
    FD_SET(fd, &rd);
    maxfd = std::max(maxfd, fd);
  };
  add(listen_fd_.get());
  add(rtu_fd_);
  add(extra_fd);
  for (const Client& c : clients_) add(c.fd.get());
  timeval tv{};
  tv.tv_sec = static_cast<time_t>(timeout.count() / 1000);
  tv.tv_usec = static_cast<suseconds_t>((timeout.count() % 1000) * 1000);
  const int n = ::select(maxfd + 1, &rd, nullptr, nullptr, &tv);
  if (n <= 0) {  // timeout, or EINTR: the caller loops
    drop_idle(std::chrono::steady_clock::now());
    return false;
  }

  for (std::size_t i = 0; i < clients_.size();) {
    const int fd = clients_[i].fd.get();
    if (!FD_ISSET(fd, &rd)) {
      ++i;
      continue;
    }
    modbus_set_socket(tcp_, fd);
    const int len = modbus_receive(tcp_, query_.data());
    const bool ours = len >= 7 && (query_[6] == unit_id_ || query_[6] == kNoSubUnit);
    if (len > 0 && !mbap_ok(query_.data(), len) && rest_of_unsized(fd, query_.data(), len, byte_timeout_)) {
      if (ours) {
        clients_[i].last = std::chrono::steady_clock::now();
        ++stats_.requests;
        ++stats_.exceptions;
        modbus_reply_exception(tcp_, query_.data(), kExIllegalFunction);  // not part of the map
      } else {
        ++stats_.other_unit;
      }
      ++i;
    } else if (len > 0 && !mbap_ok(query_.data(), len)) {
      ++stats_.dropped_requests;
      log(LogCategory::Modbus, LogLevel::Warning,
          "client %s dropped: not a Modbus TCP request (protocol id %u, length %u for %d bytes)", clients_[i].peer,
          be16(query_.data() + 2), be16(query_.data() + 4), len - 6);
      clients_.erase(clients_.begin() + static_cast<std::ptrdiff_t>(i));  // closes it
    } else if (len > 0 && !ours) {
      ++stats_.other_unit;  // another device's: no answer, as on a serial line
      ++i;
    } else if (len > 0) {
      clients_[i].last = std::chrono::steady_clock::now();
      handle(tcp_, query_.data(), len, &clients_[i]);
      ++i;
    } else if (len == 0) {
      ++i;
    } else {
      // Closed (libmodbus reports ECONNRESET), stalled mid-request past the byte timeout, or bytes
      // that are not Modbus: drop this client only; the others and the cycle carry on.
      const int e = errno;
      if (e == ECONNRESET) {
        log(LogCategory::Modbus, LogLevel::Info, "client %s disconnected", clients_[i].peer);
      } else {
        ++stats_.dropped_requests;
        log(LogCategory::Modbus, LogLevel::Warning, "client %s dropped: %s", clients_[i].peer, modbus_strerror(e));
      }
      clients_.erase(clients_.begin() + static_cast<std::ptrdiff_t>(i));  // closes it
    }
  }
  if (rtu_fd_ >= 0 && FD_ISSET(rtu_fd_, &rd)) {
    const int len = modbus_receive(rtu_, query_.data());
    if (len > 0) {
      handle(rtu_, query_.data(), len, nullptr);  // the serial line is wired to the PLC: its writes are taken
    } else if (len < 0) {
      ++stats_.dropped_requests;
      // Line noise or a torn frame: counted; a line for each only when debugging.
      log(LogCategory::Modbus, LogLevel::Debug, "rtu: request dropped: %s", modbus_strerror(errno));
      modbus_flush(rtu_);  // resynchronise on the next silent interval
    }
  }
  // After the requests that came: a client whose request waited in this pass is not the silent one.
  if (listen_fd_ && FD_ISSET(listen_fd_.get(), &rd)) accept_client();
  drop_idle(std::chrono::steady_clock::now());
  return extra_fd >= 0 && FD_ISSET(extra_fd, &rd);
}

// A new client; when the table is full, the longest-silent client makes room if it has been
// silent for a second or more (a port full of dead or hostile connections never locks the PLC
// out), else the newcomer is refused (everyone is busy: refusing beats serving all late).
void ModbusServer::accept_client() {
  sockaddr_in peer{};
  socklen_t peer_len = sizeof peer;
  UniqueFd fd(::accept4(listen_fd_.get(), reinterpret_cast<sockaddr*>(&peer), &peer_len, SOCK_CLOEXEC));
  if (!fd) return;
  Client c{};
  peer_name(peer, c.peer);
  c.ip = ntohl(peer.sin_addr.s_addr);
  c.last = std::chrono::steady_clock::now();
  c.may_write = !writes_restricted_;
  for (const Ipv4Net& n : write_allow_) c.may_write = c.may_write || n.contains(c.ip);
  if (static_cast<int>(clients_.size()) >= max_clients_) {
    // The one to go: the longest silent; for a newcomer in write_allow (the PLC), the longest
    // silent of those who may not write, however active, if there is one.
    const auto silent_first = [](const Client& a, const Client& b) { return a.last < b.last; };
    auto oldest = std::min_element(clients_.begin(), clients_.end(), silent_first);
    bool outrank = false;
    if (writes_restricted_ && c.may_write) {
      auto reader = clients_.end();
      for (auto it = clients_.begin(); it != clients_.end(); ++it)
        if (!it->may_write && (reader == clients_.end() || it->last < reader->last)) reader = it;
      if (reader != clients_.end()) oldest = reader, outrank = true;
    }
    if (!outrank && c.last - oldest->last < std::chrono::seconds(1)) {
      ++stats_.clients_refused;
      log(LogCategory::Modbus, LogLevel::Warning,
          "client %s refused: %d clients are connected and active (modbus.tcp.max_clients)", c.peer, max_clients_);
      return;  // the descriptor closes here
    }
    ++stats_.clients_evicted;
    log(LogCategory::Modbus, LogLevel::Warning, "client %s dropped after %.1f s of silence, for %s%s (modbus.tcp.max_clients)",
        oldest->peer, std::chrono::duration<double>(c.last - oldest->last).count(), c.peer, outrank ? ", which may write" : "");
    clients_.erase(oldest);
  }
  // A client that stops reading must not block the loop on a full send buffer.
  timeval snd{1, 0};
  ::setsockopt(fd.get(), SOL_SOCKET, SO_SNDTIMEO, &snd, sizeof snd);
  c.fd = std::move(fd);
  clients_.push_back(std::move(c));
  ++stats_.clients_accepted;
  log(LogCategory::Modbus, LogLevel::Info, "client %s connected (%zu of %d)%s", clients_.back().peer, clients_.size(),
      max_clients_, clients_.back().may_write ? "" : ", reads only");
}

// Clients silent for longer than modbus.tcp.idle_timeout_s are disconnected.
void ModbusServer::drop_idle(std::chrono::steady_clock::time_point now) {
  for (std::size_t i = 0; i < clients_.size();) {
    if (now - clients_[i].last < idle_timeout_) {
      ++i;
      continue;
    }
    ++stats_.clients_idle;
    log(LogCategory::Modbus, LogLevel::Info, "client %s disconnected: silent for modbus.tcp.idle_timeout_s", clients_[i].peer);
    clients_.erase(clients_.begin() + static_cast<std::ptrdiff_t>(i));
  }
}

void ModbusServer::close_all() {
  clients_.clear();
  listen_fd_.reset();
  if (tcp_) {
    modbus_set_socket(tcp_, -1);
    modbus_free(tcp_);
  }
  tcp_ = nullptr;
  if (rtu_) {
    modbus_close(rtu_);
    modbus_free(rtu_);
  }
  rtu_ = nullptr;
  rtu_fd_ = -1;
  if (mapping_) modbus_mapping_free(mapping_);
  mapping_ = nullptr;
}

ModbusServer::ModbusServer(ModbusServer&& o) noexcept { *this = std::move(o); }

ModbusServer& ModbusServer::operator=(ModbusServer&& o) noexcept {
  if (this != &o) {
    close_all();
    handler_ = o.handler_;
    tcp_ = std::exchange(o.tcp_, nullptr);
    rtu_ = std::exchange(o.rtu_, nullptr);
    mapping_ = std::exchange(o.mapping_, nullptr);
    listen_fd_ = std::move(o.listen_fd_);
    rtu_fd_ = std::exchange(o.rtu_fd_, -1);
    tcp_port_ = o.tcp_port_;
    max_clients_ = o.max_clients_;
    unit_id_ = o.unit_id_;
    byte_timeout_ = o.byte_timeout_;
    idle_timeout_ = o.idle_timeout_;
    writes_restricted_ = o.writes_restricted_;
    write_allow_ = std::move(o.write_allow_);
    clients_ = std::move(o.clients_);
    query_ = std::move(o.query_);
    stats_ = o.stats_;
  }
  return *this;
}

ModbusServer::~ModbusServer() { close_all(); }

}  // namespace palvol::daemon
