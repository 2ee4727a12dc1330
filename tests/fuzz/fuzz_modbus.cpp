// The Modbus TCP request path: the input is what one client sends, byte for byte, to the real
// server (framing, unit and write checks, libmodbus's replies) over the real register board,
// whose image holds a published result. The server is driven pass by pass (serve_once) on a
// socketpair until it has dropped the client or the client's bytes are all answered.
// Checked: every reply is a whole Modbus TCP frame (protocol id 0, its length field true, the
// unit id of a request); no more replies than requests could have been;
// every write that reached the board was a command 1 or 2 or an acknowledgement the image allows;
// a load ID the board took is printable ASCII, NUL-padded.
#include "fuzz_support.hpp"

#include "modbus_server.hpp"
#include "registers.hpp"

#include "palvol/platform/log.hpp"

#include <poll.h>
#include <sys/socket.h>
#include <unistd.h>

#include <array>
#include <optional>
#include <string>

namespace {

namespace pd = palvol::daemon;

struct World {
  pd::RegisterBoard board;
  std::optional<pd::ModbusServer> server;
  World() {
    palvol::set_log_level(palvol::LogLevel::Error);
    palvol::fuzz::check(static_cast<bool>(board.open()), "the board opens");
    board.set_identity(pd::device_identity("fuzz", 0x12345678));
    pd::InputImage image{};
    image[pd::reg::kStatus] = pd::kStatusResultAvailable | pd::kStatusReady;
    image[pd::reg::kSequenceLo] = 7;
    image[pd::reg::kLastAckedLo] = 6;
    board.publish(image);
    pd::ModbusSettings m;
    m.tcp.enabled = true;
    m.tcp.bind = "127.0.0.1";
    m.tcp.port = 0;
    m.tcp.max_clients = 2;
    m.request_timeout_s = 0.05;
    auto s = pd::ModbusServer::open(m, board);
    palvol::fuzz::check(static_cast<bool>(s), "the server opens");
    server.emplace(std::move(*s));
  }
};

std::uint16_t be16(const std::uint8_t* p) { return static_cast<std::uint16_t>((p[0] << 8) | p[1]); }

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  using palvol::fuzz::check;
  static World w;
  if (size > 8192) return 0;  // a socketpair's buffer holds it whole
  int sv[2];
  check(::socketpair(AF_UNIX, SOCK_STREAM | SOCK_CLOEXEC, 0, sv) == 0, "socketpair");
  palvol::UniqueFd ours(sv[0]);
  w.server->adopt_client(palvol::UniqueFd(sv[1]));
  check(::write(ours.get(), data, size) == static_cast<ssize_t>(size), "the input written whole");
  ::shutdown(ours.get(), SHUT_WR);  // the client has said all: EOF after its bytes

  std::string replies;
  bool closed = false;
  // Each pass reads on: the server reaches the EOF and closes in a few passes.
  for (int pass = 0; pass < 10000; ++pass) {
    w.server->serve_once(std::chrono::milliseconds(0));
    std::array<char, 4096> buf;
    ssize_t n;
    while ((n = ::recv(ours.get(), buf.data(), buf.size(), MSG_DONTWAIT)) > 0)
      replies.append(buf.data(), static_cast<std::size_t>(n));
    if (n == 0) {  // the server closed its end
      closed = true;
      break;
    }
  }
  check(closed, "the server lets the client go at its EOF");
  // Replies are whole frames; at most one per 8 bytes sent (the smallest request).
  std::size_t at = 0, frames = 0;
  const auto* r = reinterpret_cast<const std::uint8_t*>(replies.data());
  while (at < replies.size()) {
    check(replies.size() - at >= 9, "a reply has a header and a PDU", std::to_string(replies.size() - at) + " bytes left");
    check(be16(r + at + 2) == 0, "a reply's protocol id is 0");
    const std::size_t len = be16(r + at + 4);
    check(len >= 2 && at + 6 + len <= replies.size(), "a reply's length field is true");
    const std::uint8_t unit = r[at + 6];
    check(unit == 1 || unit == 0xFF, "only unit 1 and 255 are answered", std::to_string(unit));
    at += 6 + len;
    ++frames;
  }
  check(frames <= size / 8, "no more replies than requests");
  // What reached the board: the cycle's side takes it as it would.
  for (pd::RegisterWrite wr; w.board.take(wr);)
    check(wr.kind != pd::RegisterWrite::Kind::Ack || wr.sequence == 7 || (wr.sequence >= 1 && wr.sequence <= 6),
          "an acknowledgement the image allows", std::to_string(wr.sequence));
  const pd::LoadId id = w.board.take_load_id();
  bool ended = false;
  for (const char ch : id) {
    const auto c = static_cast<unsigned char>(ch);
    check(c == 0 || (!ended && c >= 0x20 && c <= 0x7E), "a load ID is printable ASCII, NUL-padded");
    ended = ended || c == 0;
  }
  return 0;
}
