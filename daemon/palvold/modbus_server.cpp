#include "modbus_ident.hpp"
#include "modbus_server_impl.hpp"

#include "palvol/platform/log.hpp"

#include <modbus.h>

#include <arpa/inet.h>
#include <fcntl.h>
#include <netinet/in.h>
#include <poll.h>
#include <sys/eventfd.h>
#include <sys/socket.h>
#include <unistd.h>

#include <algorithm>
#include <array>
#include <cerrno>
#include <cstdio>
#include <cstring>
#include <mutex>
#include <thread>
#include <utility>
#include <vector>

namespace palvol::daemon {

namespace {
std::uint16_t be16(const std::uint8_t* p) { return static_cast<std::uint16_t>((p[0] << 8) | p[1]); }

// The unit ids a TCP request may name: the configured one, or 255 ("no sub-unit", what the
// Modbus TCP guide has a client put when the connection itself names the device).
constexpr std::uint8_t kNoSubUnit = 0xFF;

// "10.0.0.5:50122" (modbus_new_tcp listens on IPv4 only).
void peer_name(const sockaddr_in& sa, char (&out)[48]) {
  char ip[INET_ADDRSTRLEN] = "?";
  ::inet_ntop(AF_INET, &sa.sin_addr, ip, sizeof ip);
  std::snprintf(out, sizeof out, "%s:%u", ip, static_cast<unsigned>(ntohs(sa.sin_port)));
}

Clock::duration seconds(double s) { return std::chrono::duration_cast<Clock::duration>(std::chrono::duration<double>(s)); }

bool is_write(std::uint8_t function) {
  return function == MODBUS_FC_WRITE_SINGLE_COIL || function == MODBUS_FC_WRITE_SINGLE_REGISTER ||
         function == MODBUS_FC_WRITE_MULTIPLE_COILS || function == MODBUS_FC_WRITE_MULTIPLE_REGISTERS;
}
}  // namespace

Result<ModbusServer> ModbusServer::open(const ModbusSettings& settings, RegisterHandler& handler) {
  auto s = std::make_unique<Impl>();
  s->handler = &handler;
  s->mapping = modbus_mapping_new_start_address(0, 0, 0, 0, 0, reg::kHoldingCount, 0, reg::kInputCount);
  if (!s->mapping) return fail(std::string("modbus: cannot allocate the register map: ") + modbus_strerror(errno));
  s->request_timeout = seconds(settings.request_timeout_s);
  s->byte_timeout = seconds(settings.byte_timeout_s);
  s->unit_id = static_cast<std::uint8_t>(settings.unit_id);
  s->stop_fd.reset(::eventfd(0, EFD_CLOEXEC | EFD_NONBLOCK));
  if (!s->stop_fd) return fail(std::string("modbus: eventfd: ") + std::strerror(errno));
  if (settings.tcp.enabled) {
    const auto& t = settings.tcp;
    s->tcp = modbus_new_tcp(t.bind.c_str(), t.port);
    if (!s->tcp) return fail(std::string("modbus tcp: ") + modbus_strerror(errno));
    s->listen_fd.reset(modbus_tcp_listen(s->tcp, t.max_clients));
    if (!s->listen_fd)
      return fail("modbus tcp: cannot listen on " + t.bind + ":" + std::to_string(t.port) + ": " + modbus_strerror(errno));
    ::fcntl(s->listen_fd.get(), F_SETFD, FD_CLOEXEC);
    ::fcntl(s->listen_fd.get(), F_SETFL, O_NONBLOCK);
    sockaddr_in sa{};
    socklen_t len = sizeof sa;
    if (::getsockname(s->listen_fd.get(), reinterpret_cast<sockaddr*>(&sa), &len) == 0) s->tcp_port = ntohs(sa.sin_port);
    s->max_clients = t.max_clients;
    s->idle_timeout = seconds(t.idle_timeout_s);
    s->writes_restricted = t.writes_restricted;
    s->write_allow = t.write_allow;
    s->clients.reserve(static_cast<std::size_t>(t.max_clients));
  }
  if (settings.rtu.enabled) {
    const auto& r = settings.rtu;
    s->rtu = modbus_new_rtu(r.device.c_str(), r.baud, r.parity, 8, r.stop_bits);
    if (!s->rtu) return fail("modbus rtu: " + r.device + ": " + modbus_strerror(errno));
    modbus_set_slave(s->rtu, r.unit_id);
    if (modbus_connect(s->rtu) != 0) return fail("modbus rtu: cannot open " + r.device + ": " + modbus_strerror(errno));
    s->rtu_fd = modbus_get_socket(s->rtu);
    ::fcntl(s->rtu_fd, F_SETFL, ::fcntl(s->rtu_fd, F_GETFL) | O_NONBLOCK);
    s->rtu_device = r.device;
    s->rtu_unit = static_cast<std::uint8_t>(r.unit_id);
    // The longest request's own time on the wire (11 bits a character) comes on top of the deadline.
    s->rtu_frame_time = seconds(frame::kMaxRtuBytes * 11.0 / r.baud);
  }
  s->fds.reserve(static_cast<std::size_t>(s->max_clients) + 3);
  return ModbusServer(std::move(s));
}

ModbusServer::ModbusServer(std::unique_ptr<Impl> impl) : impl_(std::move(impl)) {}
ModbusServer::ModbusServer(ModbusServer&&) noexcept = default;
ModbusServer& ModbusServer::operator=(ModbusServer&& o) noexcept {
  if (this != &o) {
    stop();
    impl_ = std::move(o.impl_);
  }
  return *this;
}
ModbusServer::~ModbusServer() { stop(); }

int ModbusServer::tcp_port() const { return impl_->tcp_port; }

ServerStats ModbusServer::stats() const {
  std::lock_guard lock(impl_->stats_mutex);
  return impl_->stats;
}

Result<> ModbusServer::start() {
  try {
    impl_->thread = std::thread([impl = impl_.get()] { impl->loop(); });
  } catch (const std::system_error& e) {
    return fail(std::string("modbus: cannot start the server's thread: ") + e.what());
  }
  return {};
}

void ModbusServer::stop() {
  if (!impl_ || !impl_->thread.joinable()) return;
  const std::uint64_t one = 1;
  (void)!::write(impl_->stop_fd.get(), &one, sizeof one);
  impl_->thread.join();
}

void ModbusServer::serve_once(std::chrono::milliseconds timeout) { impl_->serve(timeout); }

void ModbusServer::adopt_client(UniqueFd fd) {
  ::fcntl(fd.get(), F_SETFL, ::fcntl(fd.get(), F_GETFL) | O_NONBLOCK);
  sockaddr_in peer{};
  peer.sin_family = AF_INET;
  peer.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  impl_->add_client(std::move(fd), peer, Clock::now());
}

void ModbusServer::Impl::loop() {
  pthread_setname_np(pthread_self(), "palvold-modbus");
  while (true) {
    serve(std::chrono::milliseconds(1000));
    std::uint64_t n = 0;
    if (::read(stop_fd.get(), &n, sizeof n) == static_cast<ssize_t>(sizeof n)) return;
  }
}

// How long poll() may wait: until the first deadline of a request coming in or of an idle
// client, at most `most`.
int ModbusServer::Impl::wait_ms(Clock::time_point now, std::chrono::milliseconds most) const {
  Clock::time_point until = now + most;
  for (const Client& c : clients) {
    until = std::min(until, c.last + idle_timeout);
    if (c.have > 0) until = std::min(until, c.started + request_timeout);
  }
  if (line.have > 0 || line.discarding)
    until = std::min({until, line.last_byte + byte_timeout, line.started + request_timeout + rtu_frame_time});
  if (rtu && rtu_fd < 0) until = std::min(until, rtu_retry);
  if (accept_again > now) until = std::min(until, accept_again);
  const auto ms = std::chrono::ceil<std::chrono::milliseconds>(until - now).count();
  return static_cast<int>(std::clamp<std::int64_t>(ms, 0, most.count()));
}

void ModbusServer::Impl::serve(std::chrono::milliseconds timeout) {
  fds.clear();
  fds.push_back({stop_fd.get(), POLLIN, 0});
  // A negative descriptor is skipped by poll(): no listening socket, or accepting paused.
  fds.push_back({listen_fd && Clock::now() >= accept_again ? listen_fd.get() : -1, POLLIN, 0});
  fds.push_back({rtu_fd, POLLIN, 0});
  for (const Client& c : clients) fds.push_back({c.fd.get(), POLLIN, 0});
  const int n = ::poll(fds.data(), fds.size(), wait_ms(Clock::now(), timeout));
  const auto now = Clock::now();
  if (n > 0) {
    // Clients by index, from the back: drop() moves none of those still to be served.
    for (std::size_t i = clients.size(); i-- > 0;)
      if (fds[3 + i].revents != 0) receive_tcp(i, now);
    if (fds[2].revents != 0) receive_rtu(now, fds[2].revents);
    // After the requests that came: a client whose request waited in this pass is not the silent one.
    if (fds[1].revents != 0) accept_client(now);
  }
  if (rtu && rtu_fd < 0 && now >= rtu_retry) reopen_line(now);
  expire(Clock::now());
}

// What a client sent: read without blocking, and every request that is whole answered.
void ModbusServer::Impl::receive_tcp(std::size_t i, Clock::time_point now) {
  Client& c = clients[i];
  for (int requests = 0; requests < 8; ++requests) {  // pipelined requests, a few a pass: the others' turn comes
    const int size = frame::tcp_size(c.buf.data(), c.have);
    const int want = size > 0 ? size : frame::kMbapBytes;
    const ssize_t got = ::recv(c.fd.get(), c.buf.data() + c.have, static_cast<std::size_t>(want - c.have), 0);
    if (got == 0) return drop(i, LogLevel::Info, "disconnected");
    if (got < 0) {
      if (errno == EAGAIN || errno == EINTR) return;
      return drop(i, LogLevel::Info, errno == ECONNRESET ? "disconnected" : std::strerror(errno));
    }
    if (c.have == 0) c.started = now;
    c.have += static_cast<int>(got);
    const int whole = frame::tcp_size(c.buf.data(), c.have);
    if (whole == frame::kNotModbus) {
      count([](ServerStats& s) { ++s.dropped_requests; });
      if (churn(now))
        log(LogCategory::Modbus, LogLevel::Warning, "client %s dropped: not a Modbus TCP request (protocol id %u, length %u)",
            c.peer, be16(c.buf.data() + 2), be16(c.buf.data() + 4));
      return drop(i, LogLevel::Debug, "not Modbus");
    }
    if (whole == 0 || c.have < whole) continue;
    if (const Answer a = tcp_request(c, whole, now); a != Answer::Sent)
      return a == Answer::NotModbus ? drop(i, LogLevel::Debug, "not Modbus")
                                    : drop(i, LogLevel::Warning, "its reply could not be sent");
  }
}

// A whole request of `c`, answered (or, for another unit, not); else the client must go.
ModbusServer::Impl::Answer ModbusServer::Impl::tcp_request(Client& c, int size, Clock::time_point now) {
  c.have = 0;
  if (!frame::tcp_consistent(c.buf.data(), size)) {
    count([](ServerStats& s) { ++s.dropped_requests; });
    if (churn(now))
      log(LogCategory::Modbus, LogLevel::Warning, "client %s: function %u with a PDU of %d bytes: not Modbus, dropped", c.peer,
          c.buf[7], size - frame::kMbapBytes);
    return Answer::NotModbus;
  }
  const std::uint8_t unit = c.buf[6];
  if (unit != unit_id && unit != kNoSubUnit) {
    count([](ServerStats& s) { ++s.other_unit; });  // another device's: no answer, as on a serial line
    return Answer::Sent;
  }
  c.last = now;
  modbus_set_socket(tcp, c.fd.get());
  const bool sent = handle(tcp, c.buf.data(), size, &c, true);
  modbus_set_socket(tcp, -1);
  return sent ? Answer::Sent : Answer::NotSent;
}

// A request's reply. A write from a client outside write_allow gets exception 1 and is named
// in the log once per connection; the serial line is wired to the PLC, its writes are taken.
// False when the reply could not be sent (a client that does not read its replies).
bool ModbusServer::Impl::handle(modbus_t* ctx, const std::uint8_t* req, int len, Client* client, bool reply) {
  count([](ServerStats& s) { ++s.requests; });
  const int h = modbus_get_header_length(ctx);
  std::uint8_t ex = 0;
  if (is_write(req[h]) && client && !client->may_write) {
    ex = kExIllegalFunction;
    count([](ServerStats& s) { ++s.writes_refused; });
    if (!client->warned && churn(Clock::now()))
      log(LogCategory::Modbus, LogLevel::Warning, "client %s: a write refused (exception 1): not in modbus.tcp.write_allow",
          client->peer);
    client->warned = true;
  } else {
    const auto input = std::span<std::uint16_t, reg::kInputCount>(mapping->tab_input_registers, reg::kInputCount);
    handler->fill_input(input);
    mapping->tab_registers[reg::kCommand] = 0;  // a command is an event, not a state: it reads 0
    mapping->tab_registers[reg::kAckHi] = input[reg::kLastAckedHi];
    mapping->tab_registers[reg::kAckLo] = input[reg::kLastAckedLo];
    handler->fill_load_id(
        std::span<std::uint16_t, reg::kLoadIdCount>(mapping->tab_registers + reg::kLoadIdHolding, reg::kLoadIdCount));
    if (req[h] == ident::kFunction) return identify(ctx, req, len, reply);
    ex = precheck(ctx, req, len);
  }
  if (ex != 0) count([](ServerStats& s) { ++s.exceptions; });
  if (!reply) return true;
  return (ex != 0 ? modbus_reply_exception(ctx, req, ex) : modbus_reply(ctx, req, len, mapping)) >= 0;
}

// Function 43 / MEI 14, which libmodbus does not answer: the reply composed here (modbus_ident.hpp)
// and framed as the request came, TCP (its transaction and unit id) or RTU (address, CRC).
bool ModbusServer::Impl::identify(modbus_t* ctx, const std::uint8_t* req, int len, bool reply) {
  const int h = modbus_get_header_length(ctx);
  const bool is_tcp = ctx == tcp;
  std::array<std::uint8_t, frame::kMaxTcpBytes> out{};
  const int pdu_at = is_tcp ? frame::kMbapBytes : 1;
  const int n = ident::reply(handler->identity(), std::span(req + h, static_cast<std::size_t>(len - h - (is_tcp ? 0 : 2))),
                             std::span(out).subspan(static_cast<std::size_t>(pdu_at), ident::kMaxPdu));
  if (n < 0) {
    count([](ServerStats& s) { ++s.exceptions; });
    return !reply || modbus_reply_exception(ctx, req, static_cast<unsigned>(-n)) >= 0;
  }
  if (!reply) return true;
  int size = pdu_at + n;
  if (is_tcp) {
    std::memcpy(out.data(), req, 2);  // the transaction id; protocol id 0
    out[4] = static_cast<std::uint8_t>((n + 1) >> 8);
    out[5] = static_cast<std::uint8_t>((n + 1) & 0xFF);
    out[6] = req[6];  // unit id
  } else {
    out[0] = req[0];
    const std::uint16_t crc = frame::crc16(out.data(), size);
    out[static_cast<std::size_t>(size++)] = static_cast<std::uint8_t>(crc & 0xFF);
    out[static_cast<std::size_t>(size++)] = static_cast<std::uint8_t>(crc >> 8);
  }
  const int fd = modbus_get_socket(ctx);
  const auto bytes = static_cast<std::size_t>(size);
  const ssize_t sent = is_tcp ? ::send(fd, out.data(), bytes, MSG_NOSIGNAL) : ::write(fd, out.data(), bytes);
  return sent == size;
}

// The request checked against the map before libmodbus composes the reply: its writes go to the
// handler, and every count is checked here (libmodbus would sleep for its response timeout on a
// bad one, holding up everyone).
std::uint8_t ModbusServer::Impl::precheck(modbus_t* ctx, const std::uint8_t* req, int len) {
  const int h = modbus_get_header_length(ctx);
  const std::uint8_t* pdu = req + h;
  const int count = len >= h + 5 ? be16(pdu + 3) : 0;
  switch (pdu[0]) {
    case MODBUS_FC_READ_HOLDING_REGISTERS:
    case MODBUS_FC_READ_INPUT_REGISTERS: return count >= 1 && count <= MODBUS_MAX_READ_REGISTERS ? 0 : kExIllegalValue;
    case MODBUS_FC_READ_COILS:
    case MODBUS_FC_READ_DISCRETE_INPUTS: return count >= 1 && count <= MODBUS_MAX_READ_BITS ? 0 : kExIllegalValue;
    case MODBUS_FC_WRITE_SINGLE_COIL:
    case MODBUS_FC_WRITE_MULTIPLE_COILS: return kExIllegalAddress;  // the map has no coils
    case MODBUS_FC_WRITE_SINGLE_REGISTER: {
      // Half of the 32-bit acknowledgement alone is meaningless: it has to come in one write.
      const std::uint16_t v = be16(pdu + 3);
      if (be16(pdu + 1) == reg::kLoadIdHolding) return handler->write_load_id(std::span(&v, 1));
      if (be16(pdu + 1) != reg::kCommand) return kExIllegalAddress;
      return handler->command(v);
    }
    case MODBUS_FC_WRITE_MULTIPLE_REGISTERS: {
      const int addr = be16(pdu + 1);
      if (count < 1 || count > MODBUS_MAX_WRITE_REGISTERS || pdu[5] != 2 * count) return kExIllegalValue;
      const std::uint8_t* v = pdu + 6;
      if (addr == reg::kCommand && count == 1) return handler->command(be16(v));
      if (addr == reg::kAckHi && count == 2)
        return handler->acknowledge((static_cast<std::uint32_t>(be16(v)) << 16) | be16(v + 2));
      if (addr == reg::kLoadIdHolding && count <= reg::kLoadIdCount) {
        std::array<std::uint16_t, reg::kLoadIdCount> id{};
        for (int i = 0; i < count; ++i) id[static_cast<std::size_t>(i)] = be16(v + 2 * i);
        return handler->write_load_id(std::span(id.data(), static_cast<std::size_t>(count)));
      }
      return kExIllegalAddress;
    }
    default:
      // Read/write-multiple, mask-write, diagnostics...: not part of the map.
      return kExIllegalFunction;
  }
}

// A new client; when the table is full, the longest-silent client makes room if it has been
// silent for a second or more (a port full of dead or hostile connections never locks the PLC
// out), else the newcomer is refused (everyone is busy: refusing beats serving all late).
void ModbusServer::Impl::accept_client(Clock::time_point now) {
  for (int n = 0; n < 4; ++n) {  // a burst of connections, a few a pass
    sockaddr_in peer{};
    socklen_t peer_len = sizeof peer;
    UniqueFd fd(::accept4(listen_fd.get(), reinterpret_cast<sockaddr*>(&peer), &peer_len, SOCK_CLOEXEC | SOCK_NONBLOCK));
    if (!fd && (errno == EAGAIN || errno == EINTR || errno == ECONNABORTED)) return;
    if (!fd) {  // out of descriptors or memory: the socket stays readable, so accepting pauses
      if (churn(now)) log(LogCategory::Modbus, LogLevel::Warning, "accept failed: %s; new clients wait", std::strerror(errno));
      accept_again = now + std::chrono::milliseconds(100);
      return;
    }
    add_client(std::move(fd), peer, now);
  }
}

void ModbusServer::Impl::add_client(UniqueFd fd, const sockaddr_in& peer, Clock::time_point now) {
  Client c{};
  peer_name(peer, c.peer);
  c.last = now;
  c.may_write = !writes_restricted;
  for (const Ipv4Net& net : write_allow) c.may_write = c.may_write || net.contains(ntohl(peer.sin_addr.s_addr));
  if (static_cast<int>(clients.size()) >= max_clients) {
    // The one to go: the longest silent of those the newcomer may displace. With write_allow, a
    // reader displaces readers only (the PLC keeps its place, however long it is silent), and a
    // newcomer that may write (the PLC) the longest-silent reader, however active.
    auto oldest = clients.end();
    for (auto it = clients.begin(); it != clients.end(); ++it)
      if ((!writes_restricted || c.may_write || !it->may_write) && (oldest == clients.end() || it->last < oldest->last))
        oldest = it;
    bool outrank = false;
    if (writes_restricted && c.may_write) {
      auto reader = clients.end();
      for (auto it = clients.begin(); it != clients.end(); ++it)
        if (!it->may_write && (reader == clients.end() || it->last < reader->last)) reader = it;
      if (reader != clients.end()) oldest = reader, outrank = true;
    }
    if (oldest == clients.end() || (!outrank && c.last - oldest->last < std::chrono::seconds(1))) {
      count([](ServerStats& s) { ++s.clients_refused; });
      if (churn(now))
        log(LogCategory::Modbus, LogLevel::Warning,
            "client %s refused: %d clients are connected and active (modbus.tcp.max_clients)", c.peer, max_clients);
      return;  // the descriptor closes here
    }
    count([](ServerStats& s) { ++s.clients_evicted; });
    if (churn(now))
      log(LogCategory::Modbus, LogLevel::Warning, "client %s dropped after %.1f s of silence, for %s%s (modbus.tcp.max_clients)",
          oldest->peer, std::chrono::duration<double>(c.last - oldest->last).count(), c.peer, outrank ? ", which may write" : "");
    clients.erase(oldest);
  }
  c.fd = std::move(fd);
  clients.push_back(std::move(c));
  count([](ServerStats& s) { ++s.clients_accepted; });
  if (churn(now))
    log(LogCategory::Modbus, LogLevel::Info, "client %s connected (%zu of %d)%s", clients.back().peer, clients.size(),
        max_clients, clients.back().may_write ? "" : ", reads only");
}

void ModbusServer::Impl::drop(std::size_t i, LogLevel level, const char* why) {
  if (level != LogLevel::Debug && churn(Clock::now()))
    log(LogCategory::Modbus, level, "client %s %s%s", clients[i].peer,
        std::strcmp(why, "disconnected") == 0 ? "" : "dropped: ", why);
  clients.erase(clients.begin() + static_cast<std::ptrdiff_t>(i));  // closes it
}

// The deadlines: a request not whole within request_timeout_s of its first byte, a client
// silent for idle_timeout_s; on the line, a request cut short by a silence.
void ModbusServer::Impl::expire(Clock::time_point now) {
  for (std::size_t i = clients.size(); i-- > 0;) {
    Client& c = clients[i];
    if (c.have > 0 && now - c.started >= request_timeout) {
      count([](ServerStats& s) { ++s.dropped_requests; });
      char why[96];
      std::snprintf(why, sizeof why, "%d bytes of a request in modbus.request_timeout_s, not all of it", c.have);
      drop(i, LogLevel::Warning, why);
    } else if (now - c.last >= idle_timeout) {
      count([](ServerStats& s) { ++s.clients_idle; });
      drop(i, LogLevel::Info, "disconnected: silent for modbus.tcp.idle_timeout_s");
    }
  }
  if (rtu) expire_line(now);
}

bool ModbusServer::Impl::churn(Clock::time_point now) {
  if (now - churn_since >= kChurnWindow) {
    if (churn_unlogged > 0)
      log(LogCategory::Modbus, LogLevel::Warning, "%llu more lines about clients not logged in %lld s",
          static_cast<unsigned long long>(churn_unlogged),
          static_cast<long long>(std::chrono::duration_cast<std::chrono::seconds>(now - churn_since).count()));
    churn_since = now;
    churn_lines = 0;
    churn_unlogged = 0;
  }
  if (churn_lines < kChurnLines) return ++churn_lines, true;
  ++churn_unlogged;
  return false;
}

void ModbusServer::Impl::close_all() {
  clients.clear();
  listen_fd.reset();
  if (tcp) {
    modbus_set_socket(tcp, -1);
    modbus_free(tcp);
  }
  tcp = nullptr;
  if (rtu) {
    modbus_close(rtu);
    modbus_free(rtu);
  }
  rtu = nullptr;
  rtu_fd = -1;
  if (mapping) modbus_mapping_free(mapping);
  mapping = nullptr;
}

}  // namespace palvol::daemon
