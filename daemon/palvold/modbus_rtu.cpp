// The Modbus server's serial line (Modbus over Serial Line v1.02): requests framed by their
// size, or by the line's silence for a function that does not give it; a bad frame dropped and
// the line read on only after a silence; a line that goes away (a USB adapter unplugged) reopened
// once a second.
#include "modbus_server_impl.hpp"

#include <fcntl.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>

namespace palvol::daemon {

void ModbusServer::Impl::receive_rtu(Clock::time_point now, short revents) {
  if (revents & (POLLERR | POLLHUP | POLLNVAL)) return line_lost(now, "the line hung up");
  const ssize_t got = ::read(rtu_fd, line.buf.data() + line.have, line.buf.size() - static_cast<std::size_t>(line.have));
  if (got < 0 && errno != EAGAIN && errno != EINTR) return line_lost(now, std::strerror(errno));
  if (got <= 0) return;
  line.last_byte = now;
  if (line.discarding) return;  // the rest of a bad frame, or another device's traffic
  if (line.have == 0) line.started = now;
  line.have += static_cast<int>(got);
  while (line.have > 0) {
    const int size = frame::rtu_size(line.buf.data(), line.have);
    if (size <= 0 || line.have < size) break;  // more to come, or the silence ends it (expire_line)
    if (!rtu_request(size)) {
      line.have = 0;
      line.discarding = true;
      break;
    }
    std::memmove(line.buf.data(), line.buf.data() + size, static_cast<std::size_t>(line.have - size));
    line.have -= size;
    line.started = now;
  }
  if (line.have == static_cast<int>(line.buf.size())) {  // longer than any request: noise
    count([](ServerStats& s) { ++s.dropped_requests; });
    line.have = 0;
    line.discarding = true;
  }
}

// A whole RTU request (its CRC included); false when its CRC is wrong.
bool ModbusServer::Impl::rtu_request(int size) {
  const std::uint8_t address = line.buf[0];
  if (!frame::rtu_crc_ok(line.buf.data(), size)) {
    count([](ServerStats& s) { ++s.dropped_requests; });
    log(LogCategory::Modbus, LogLevel::Debug, "rtu: a request of %d bytes dropped: bad CRC", size);
    return false;
  }
  if (address != rtu_unit && address != MODBUS_BROADCAST_ADDRESS) {
    count([](ServerStats& s) { ++s.other_unit; });
    return true;
  }
  // Broadcasts (unit 0) are executed and get no reply (Modbus over Serial Line 2.1). A reply the
  // line did not take is the PLC's to ask again.
  (void)handle(rtu, line.buf.data(), size, nullptr, address != MODBUS_BROADCAST_ADDRESS);
  return true;
}

// A silence of byte_timeout_s ends what came: a request of a function that does not give its
// size (not part of the map: exception 1, if whole and ours), or the rest of a bad frame.
void ModbusServer::Impl::expire_line(Clock::time_point now) {
  const bool silent = now - line.last_byte >= byte_timeout;
  if (line.discarding && silent) line.discarding = false;
  if (line.have == 0 || !(silent || now - line.started >= request_timeout + rtu_frame_time)) return;
  const bool whole =
      frame::rtu_size(line.buf.data(), line.have) == frame::kUnsized && frame::rtu_crc_ok(line.buf.data(), line.have);
  if (whole && line.buf[0] == rtu_unit) {
    count([](ServerStats& s) { ++s.requests, ++s.exceptions; });
    modbus_reply_exception(rtu, line.buf.data(), kExIllegalFunction);
  } else if (!whole) {
    count([](ServerStats& s) { ++s.dropped_requests; });
    log(LogCategory::Modbus, LogLevel::Debug, "rtu: %d bytes dropped: not a whole request", line.have);
    line.discarding = !silent;  // cut off by the deadline while still talking: wait for the silence
  }
  line.have = 0;
}

void ModbusServer::Impl::line_lost(Clock::time_point now, const char* why) {
  log(LogCategory::Modbus, LogLevel::Error, "rtu: %s: %s; opened again once a second", rtu_device.c_str(), why);
  modbus_close(rtu);
  rtu_fd = -1;
  line = Line{};
  rtu_retry = now + std::chrono::seconds(1);
}

void ModbusServer::Impl::reopen_line(Clock::time_point now) {
  rtu_retry = now + std::chrono::seconds(1);
  if (modbus_connect(rtu) != 0) return;  // still away: quietly, the loss was logged
  rtu_fd = modbus_get_socket(rtu);
  ::fcntl(rtu_fd, F_SETFL, ::fcntl(rtu_fd, F_GETFL) | O_NONBLOCK);
  log(LogCategory::Modbus, LogLevel::Notice, "rtu: %s open again", rtu_device.c_str());
}

}  // namespace palvol::daemon
