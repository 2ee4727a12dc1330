// The Modbus server's framing and deadlines, driven pass by pass (serve_once) over socketpairs:
// requests checked against hand-built frames of the Modbus specifications, and the CRC against
// the specification's worked example.
#include "modbus_frame.hpp"
#include "modbus_ident.hpp"
#include "modbus_server.hpp"
#include "registers.hpp"

#include "alloc_counter.hpp"

#include <gtest/gtest.h>

#include <poll.h>
#include <pty.h>
#include <sys/socket.h>
#include <unistd.h>

#include <array>
#include <chrono>
#include <string>
#include <thread>
#include <vector>

using namespace palvol::daemon;
using palvol::UniqueFd;
using Bytes = std::vector<std::uint8_t>;

namespace {

// Input registers read as 100 + address; commands, acks and load IDs recorded.
class FakeRegisters : public RegisterHandler {
 public:
  FakeRegisters() {
    id.vendor = "V";
    id.product_code = "P";
    id.revision = "1.0";
    id.vendor_url = "";
    id.product_name = "Name";
    id.model_name = "M";
    id.application_name = "App";
    id.checksum = "crc32=0badf00d";
  }
  void fill_input(std::span<std::uint16_t, reg::kInputCount> r) override {
    for (int i = 0; i < reg::kInputCount; ++i) r[i] = static_cast<std::uint16_t>(100 + i);
  }
  std::uint8_t command(std::uint16_t value) override {
    commands.push_back(value);
    return value == 1 || value == 2 ? 0 : kExIllegalValue;
  }
  std::uint8_t acknowledge(std::uint32_t sequence) override {
    acks.push_back(sequence);
    return 0;
  }
  void fill_load_id(std::span<std::uint16_t, reg::kLoadIdCount> r) override {
    for (int i = 0; i < reg::kLoadIdCount; ++i) r[i] = static_cast<std::uint16_t>(200 + i);
  }
  std::uint8_t write_load_id(std::span<const std::uint16_t> r) override {
    load_ids.emplace_back(r.begin(), r.end());
    return 0;
  }
  const DeviceIdentity& identity() const override { return id; }
  std::vector<std::uint16_t> commands;
  std::vector<std::uint32_t> acks;
  std::vector<std::vector<std::uint16_t>> load_ids;
  DeviceIdentity id;
};

ModbusSettings tcp_settings() {
  ModbusSettings m;
  m.tcp.enabled = true;
  m.tcp.bind = "127.0.0.1";
  m.tcp.port = 0;
  m.tcp.max_clients = 4;
  m.request_timeout_s = 0.2;
  return m;
}

// A client connected to the server by a socketpair: our end.
UniqueFd connect(ModbusServer& s) {
  int sv[2];
  EXPECT_EQ(::socketpair(AF_UNIX, SOCK_STREAM | SOCK_CLOEXEC, 0, sv), 0);
  s.adopt_client(UniqueFd(sv[1]));
  return UniqueFd(sv[0]);
}

void send(const UniqueFd& fd, const Bytes& b) {
  ASSERT_EQ(::write(fd.get(), b.data(), b.size()), static_cast<ssize_t>(b.size()));
}

// What the server sent back, after one pass; empty when nothing.
Bytes reply(const UniqueFd& fd) {
  Bytes out(300);
  pollfd p{fd.get(), POLLIN, 0};
  if (::poll(&p, 1, 0) <= 0 || !(p.revents & POLLIN)) return {};
  const ssize_t n = ::read(fd.get(), out.data(), out.size());
  out.resize(n > 0 ? static_cast<std::size_t>(n) : 0);
  return out;
}

bool closed(const UniqueFd& fd) {
  std::uint8_t b;
  pollfd p{fd.get(), POLLIN, 0};
  return ::poll(&p, 1, 0) == 1 && ::recv(fd.get(), &b, 1, MSG_DONTWAIT) <= 0;  // EOF, or reset (unread bytes)
}

// A Modbus TCP request: transaction id 7, protocol 0, the length, unit 1, the PDU.
Bytes mbap(const Bytes& pdu, std::uint8_t unit = 1) {
  Bytes b = {0, 7, 0, 0, 0, static_cast<std::uint8_t>(pdu.size() + 1), unit};
  b.insert(b.end(), pdu.begin(), pdu.end());
  return b;
}

// One request over TCP, served, and its reply.
Bytes request(ModbusServer& s, const UniqueFd& c, const Bytes& pdu) {
  send(c, mbap(pdu));
  s.serve_once(std::chrono::milliseconds(50));
  return reply(c);
}

}  // namespace

TEST(ModbusFrame, CrcOfTheSpecificationsExample) {
  // Modbus over Serial Line v1.02, 6.2.2: read holding register 0 of unit 1 is 01 03 00 00 00 01, CRC 84 0A.
  const Bytes req = {0x01, 0x03, 0x00, 0x00, 0x00, 0x01, 0x84, 0x0A};
  EXPECT_EQ(frame::crc16(req.data(), 6), 0x0A84);
  EXPECT_TRUE(frame::rtu_crc_ok(req.data(), 8));
  Bytes bad = req;
  bad[3] = 1;
  EXPECT_FALSE(frame::rtu_crc_ok(bad.data(), 8));
}

TEST(ModbusFrame, SizesByFunction) {
  const Bytes read = mbap({0x04, 0, 0, 0, 23});
  EXPECT_EQ(frame::tcp_size(read.data(), 6), 0);
  EXPECT_EQ(frame::tcp_size(read.data(), 7), 12);
  EXPECT_TRUE(frame::tcp_consistent(read.data(), 12));
  const Bytes write = mbap({0x10, 0, 1, 0, 2, 4, 0, 0, 0, 5});
  EXPECT_EQ(frame::tcp_size(write.data(), 7), 17);
  EXPECT_TRUE(frame::tcp_consistent(write.data(), 17));
  Bytes longer = mbap({0x04, 0, 0, 0, 23, 0});  // a read with a byte too many
  EXPECT_FALSE(frame::tcp_consistent(longer.data(), 13));
  Bytes http = {'G', 'E', 'T', ' ', '/', ' ', 'H'};
  EXPECT_EQ(frame::tcp_size(http.data(), 7), frame::kNotModbus);
  Bytes zero = {0, 1, 0, 0, 0, 0, 1};  // length 0
  EXPECT_EQ(frame::tcp_size(zero.data(), 7), frame::kNotModbus);
  // RTU: address, PDU, CRC.
  const Bytes rtu_read = {1, 0x03, 0, 0, 0, 1};
  EXPECT_EQ(frame::rtu_size(rtu_read.data(), 1), 0);
  EXPECT_EQ(frame::rtu_size(rtu_read.data(), 2), 8);
  const Bytes rtu_write = {1, 0x10, 0, 1, 0, 2, 4};
  EXPECT_EQ(frame::rtu_size(rtu_write.data(), 6), 0);
  EXPECT_EQ(frame::rtu_size(rtu_write.data(), 7), 13);
  // Read device identification: function, MEI type 14, code, object id (4 bytes); other MEI types are not sized.
  const Bytes mei = {1, 0x2B, 0x0E};
  EXPECT_EQ(frame::rtu_size(mei.data(), 3), 7);
  const Bytes canopen = {1, 0x2B, 0x0D};
  EXPECT_EQ(frame::rtu_size(canopen.data(), 3), frame::kUnsized);
  const Bytes ident = mbap({0x2B, 0x0E, 1, 0});
  EXPECT_TRUE(frame::tcp_consistent(ident.data(), 11));
  const Bytes ident_long = mbap({0x2B, 0x0E, 1, 0, 0});
  EXPECT_FALSE(frame::tcp_consistent(ident_long.data(), 12));
}

TEST(ModbusServer, AnswersReadsAndTakesWrites) {
  FakeRegisters regs;
  auto s = ModbusServer::open(tcp_settings(), regs);
  ASSERT_TRUE(s) << s.error().message;
  UniqueFd c = connect(*s);
  send(c, mbap({0x04, 0, 2, 0, 3}));
  s->serve_once(std::chrono::milliseconds(50));
  // Transaction 7, length 9, unit 1, function 4, 6 bytes: 102, 103, 104.
  EXPECT_EQ(reply(c), (Bytes{0, 7, 0, 0, 0, 9, 1, 0x04, 6, 0, 102, 0, 103, 0, 104}));
  send(c, mbap({0x10, 0, 1, 0, 2, 4, 0x00, 0x01, 0x00, 0x02}));  // ack 0x00010002
  s->serve_once(std::chrono::milliseconds(50));
  EXPECT_EQ(reply(c), (Bytes{0, 7, 0, 0, 0, 6, 1, 0x10, 0, 1, 0, 2}));
  EXPECT_EQ(regs.acks, (std::vector<std::uint32_t>{0x10002}));
  // Two requests in one segment (pipelined): both answered, in order.
  Bytes two = mbap({0x06, 0, 0, 0, 1});
  const Bytes bad_value = mbap({0x06, 0, 0, 0, 9});
  two.insert(two.end(), bad_value.begin(), bad_value.end());
  send(c, two);
  s->serve_once(std::chrono::milliseconds(50));
  EXPECT_EQ(reply(c), (Bytes{0, 7, 0, 0, 0, 6, 1, 0x06, 0, 0, 0, 1, 0, 7, 0, 0, 0, 3, 1, 0x86, 3}));
  EXPECT_EQ(regs.commands, (std::vector<std::uint16_t>{1, 9}));
}

TEST(ModbusServer, BadCountsAreRefusedAtOnce) {
  // libmodbus would sleep for its response timeout on these; the server answers exception 3 now.
  FakeRegisters regs;
  auto s = ModbusServer::open(tcp_settings(), regs);
  ASSERT_TRUE(s);
  UniqueFd c = connect(*s);
  const auto t0 = std::chrono::steady_clock::now();
  send(c, mbap({0x04, 0, 0, 0, 0}));  // count 0
  s->serve_once(std::chrono::milliseconds(50));
  EXPECT_EQ(reply(c), (Bytes{0, 7, 0, 0, 0, 3, 1, 0x84, 3}));
  send(c, mbap({0x03, 0, 0, 0, 126}));  // count past 125
  s->serve_once(std::chrono::milliseconds(50));
  EXPECT_EQ(reply(c), (Bytes{0, 7, 0, 0, 0, 3, 1, 0x83, 3}));
  EXPECT_LT(std::chrono::steady_clock::now() - t0, std::chrono::milliseconds(400));  // libmodbus would pause 500 ms each
}

TEST(ModbusServer, SlowSenderIsDroppedAtTheRequestDeadlineWhileOthersAreServed) {
  FakeRegisters regs;
  auto s = ModbusServer::open(tcp_settings(), regs);  // request_timeout_s 0.2
  ASSERT_TRUE(s);
  UniqueFd slow = connect(*s);
  UniqueFd plc = connect(*s);
  const Bytes write = mbap({0x10, 0, 1, 0, 2, 4, 0, 0, 0, 1});
  const auto t0 = std::chrono::steady_clock::now();
  int answered = 0;
  // The slow one sends a byte every 30 ms (well inside any per-byte timeout); the PLC reads meanwhile.
  for (std::size_t i = 0; i < write.size() && !closed(slow); ++i) {
    send(slow, {write[i]});
    send(plc, mbap({0x04, 0, 0, 0, 1}));
    s->serve_once(std::chrono::milliseconds(30));
    answered += reply(plc).size() == 11;
    std::this_thread::sleep_for(std::chrono::milliseconds(30));
    s->serve_once(std::chrono::milliseconds(0));
  }
  const auto took = std::chrono::steady_clock::now() - t0;
  EXPECT_TRUE(closed(slow)) << "the slow request was not dropped";
  EXPECT_GE(took, std::chrono::milliseconds(180));
  EXPECT_LT(took, std::chrono::milliseconds(600));
  EXPECT_TRUE(regs.acks.empty()) << "a request that never came whole was taken";
  EXPECT_GE(answered, 3);
  EXPECT_FALSE(closed(plc));
  EXPECT_EQ(s->stats().dropped_requests, 1u);
}

TEST(ModbusServer, NotModbusAndOtherUnits) {
  FakeRegisters regs;
  auto s = ModbusServer::open(tcp_settings(), regs);
  ASSERT_TRUE(s);
  UniqueFd http = connect(*s);
  send(http, {'G', 'E', 'T', ' ', '/', ' ', 'H', 'T', 'T', 'P', '/', '1', '.', '1', '\r', '\n'});
  s->serve_once(std::chrono::milliseconds(50));
  EXPECT_TRUE(closed(http));
  UniqueFd other = connect(*s);
  send(other, mbap({0x04, 0, 0, 0, 1}, 9));  // unit 9: another device's
  s->serve_once(std::chrono::milliseconds(50));
  EXPECT_TRUE(reply(other).empty());
  send(other, mbap({0x04, 0, 0, 0, 1}, 0xFF));  // 255: "no sub-unit", answered
  s->serve_once(std::chrono::milliseconds(50));
  EXPECT_EQ(reply(other).size(), 11u);
  send(other, mbap({0x08, 0, 0, 0x12, 0x34}));  // diagnostics, echo: not part of the map, exception 1
  s->serve_once(std::chrono::milliseconds(50));
  EXPECT_EQ(reply(other), (Bytes{0, 7, 0, 0, 0, 3, 1, 0x88, 1}));
  send(other, mbap({0x04, 0, 0, 0, 1}));  // and the client stays
  s->serve_once(std::chrono::milliseconds(50));
  EXPECT_EQ(reply(other).size(), 11u);
  const auto st = s->stats();
  EXPECT_EQ(st.other_unit, 1u);
  EXPECT_EQ(st.dropped_requests, 1u);
}

// Function 43 / MEI 14 against the Modbus Application Protocol v1.1b3, 6.21: basic stream, one
// object, the regular stream from an object, refusals; the client stays connected throughout.
TEST(ModbusServer, ReadDeviceIdentification) {
  FakeRegisters regs;
  auto s = ModbusServer::open(tcp_settings(), regs);
  ASSERT_TRUE(s);
  UniqueFd c = connect(*s);
  const auto ask = [&](const Bytes& pdu) { return request(*s, c, pdu); };
  // Code 1 (basic): objects 0-2; conformity 0x83, no more, 3 objects.
  EXPECT_EQ(ask({0x2B, 0x0E, 1, 0}),
            (Bytes{0, 7, 0, 0, 0, 19, 1, 0x2B, 0x0E, 1, 0x83, 0, 0, 3, 0, 1, 'V', 1, 1, 'P', 2, 3, '1', '.', '0'}));
  // Code 4: the private object 0x80 alone.
  Bytes one = {0, 7, 0, 0, 0, 24, 1, 0x2B, 0x0E, 4, 0x83, 0, 0, 1, 0x80, 14};
  for (const char ch : std::string("crc32=0badf00d")) one.push_back(static_cast<std::uint8_t>(ch));
  EXPECT_EQ(ask({0x2B, 0x0E, 4, 0x80}), one);
  // Code 2 from object 4: 4, 5, 6.
  EXPECT_EQ(ask({0x2B, 0x0E, 2, 4}), (Bytes{0, 7, 0,   0,   0,   22,  1, 0x2B, 0x0E, 2, 0x83, 0,   0,   3,
                                            4, 4, 'N', 'a', 'm', 'e', 5, 1,    'M',  6, 3,    'A', 'p', 'p'}));
  // Code 1 naming a regular object: from the start, as if object 0 were named.
  EXPECT_EQ(ask({0x2B, 0x0E, 1, 5}).size(), 25u);
  EXPECT_EQ(ask({0x2B, 0x0E, 4, 0x42}), (Bytes{0, 7, 0, 0, 0, 3, 1, 0xAB, 2}));  // no such object
  EXPECT_EQ(ask({0x2B, 0x0E, 5, 0}), (Bytes{0, 7, 0, 0, 0, 3, 1, 0xAB, 3}));     // no such code
  EXPECT_EQ(ask({0x2B, 0x0D, 0, 0, 0}), (Bytes{0, 7, 0, 0, 0, 3, 1, 0xAB, 1}));  // CANopen: not this device's
  EXPECT_EQ(ask({0x04, 0, 0, 0, 1}).size(), 11u);                                // still connected
  EXPECT_EQ(s->stats().exceptions, 3u);
}

// Objects that do not fit one reply: "more follows" and the next object's id; asked from there,
// the rest.
TEST(ModbusIdent, LongObjectsAreStreamedInParts) {
  DeviceIdentity d;
  d.vendor = std::string(200, 'v');
  d.product_code = std::string(100, 'p');
  d.revision = "1";
  std::array<std::uint8_t, ident::kMaxPdu> out{};
  const std::array<std::uint8_t, 4> first{0x2B, 0x0E, 1, 0};
  ASSERT_EQ(ident::reply(d, first, out), 7 + 2 + 200);
  EXPECT_EQ(out[4], 0xFF);  // more follows
  EXPECT_EQ(out[5], 1);     // from object 1
  EXPECT_EQ(out[6], 1);
  const std::array<std::uint8_t, 4> rest{0x2B, 0x0E, 1, 1};
  ASSERT_EQ(ident::reply(d, rest, out), 7 + 2 + 100 + 2 + 1);
  EXPECT_EQ(out[4], 0);
  EXPECT_EQ(out[6], 2);
}

// The load ID's registers: 2 characters each, high byte first, NUL-padded; what is refused.
TEST(LoadIdRegisters, PrintableAsciiHighByteFirst) {
  LoadId id;
  const std::array<std::uint16_t, 4> pal{0x5041, 0x4C2D, 0x3030, 0x3432};  // "PAL-0042"
  ASSERT_TRUE(load_id_from_registers(pal, id));
  EXPECT_EQ(std::string(id.data(), 8), "PAL-0042");
  EXPECT_EQ(id[8], '\0');
  std::array<std::uint16_t, reg::kLoadIdCount> back{};
  load_id_to_registers(id, back);
  EXPECT_EQ(back[0], 0x5041);
  EXPECT_EQ(back[3], 0x3432);
  EXPECT_EQ(back[4], 0);
  const std::array<std::uint16_t, 2> odd{0x4142, 0x4300};  // "ABC": NUL-padded in the last register
  ASSERT_TRUE(load_id_from_registers(odd, id));
  EXPECT_EQ(std::string(id.data()), "ABC");
  const std::array<std::uint16_t, 2> gap{0x4100, 0x4300};  // a character after the NUL
  EXPECT_FALSE(load_id_from_registers(gap, id));
  const std::array<std::uint16_t, 1> control{0x410A};  // a line feed
  EXPECT_FALSE(load_id_from_registers(control, id));
  const std::array<std::uint16_t, 1> high{0x41C4};  // not ASCII
  EXPECT_FALSE(load_id_from_registers(high, id));
  std::array<std::uint16_t, 11> too_long{};
  EXPECT_FALSE(load_id_from_registers(too_long, id));
  std::array<std::uint16_t, 10> full;
  full.fill(0x7E20);  // "~ " ten times: 20 characters, the highest and lowest printable
  ASSERT_TRUE(load_id_from_registers(full, id));
  EXPECT_EQ(id[19], ' ');
}

// Holding registers 3-12 over the wire: a write starting at 3 replaces the ID, read back; other
// starts and non-printable characters refused; the cycle takes it and it reads empty after.
TEST(RegisterBoard, LoadIdWrittenReadBackAndTaken) {
  RegisterBoard board;
  ASSERT_TRUE(board.open());
  auto s = ModbusServer::open(tcp_settings(), board);
  ASSERT_TRUE(s);
  UniqueFd c = connect(*s);
  const auto ask = [&](const Bytes& pdu) { return request(*s, c, pdu); };
  EXPECT_EQ(ask({0x10, 0, 3, 0, 2, 4, 'A', 'B', 'C', 'D'}), (Bytes{0, 7, 0, 0, 0, 6, 1, 0x10, 0, 3, 0, 2}));
  Bytes read = ask({0x03, 0, 3, 0, 3});
  EXPECT_EQ(read, (Bytes{0, 7, 0, 0, 0, 9, 1, 0x03, 6, 'A', 'B', 'C', 'D', 0, 0}));
  EXPECT_EQ(ask({0x06, 0, 3, 'X', 0}), (Bytes{0, 7, 0, 0, 0, 6, 1, 0x06, 0, 3, 'X', 0}));  // "X": replaces all of it
  EXPECT_EQ(ask({0x03, 0, 3, 0, 2}), (Bytes{0, 7, 0, 0, 0, 7, 1, 0x03, 4, 'X', 0, 0, 0}));
  EXPECT_EQ(ask({0x10, 0, 4, 0, 1, 2, 'A', 'B'}), (Bytes{0, 7, 0, 0, 0, 3, 1, 0x90, 2}));   // not at its start
  EXPECT_EQ(ask({0x10, 0, 3, 0, 1, 2, 'A', 0x07}), (Bytes{0, 7, 0, 0, 0, 3, 1, 0x90, 3}));  // a bell
  EXPECT_EQ(ask({0x10, 0,   3,   0,   11,  22,  'A', 'B', 'C', 'D', 'E', 'F', 'G', 'H',
                 'I',  'J', 'K', 'L', 'M', 'N', 'O', 'P', 'Q', 'R', 'S', 'T', 'U', 'V'}),
            (Bytes{0, 7, 0, 0, 0, 3, 1, 0x90, 2}));  // 22 characters: past register 12
  const LoadId taken = board.take_load_id();
  EXPECT_EQ(std::string(taken.data()), "X");
  EXPECT_EQ(std::string(board.take_load_id().data()), "");
  EXPECT_EQ(ask({0x03, 0, 3, 0, 1}), (Bytes{0, 7, 0, 0, 0, 5, 1, 0x03, 2, 0, 0}));
}

TEST(RegisterBoard, WritesCheckedAgainstTheImageAndQueuedForTheCycle) {
  RegisterBoard board;
  ASSERT_TRUE(board.open());
  InputImage image{};
  image[reg::kStatus] = kStatusResultAvailable;
  image[reg::kSequenceHi] = 0;
  image[reg::kSequenceLo] = 5;
  image[reg::kLastAckedLo] = 4;
  board.publish(image);
  EXPECT_EQ(board.acknowledge(6), kExIllegalValue);  // ahead of the published one
  EXPECT_EQ(board.acknowledge(0), kExIllegalValue);
  EXPECT_EQ(board.acknowledge(5), 0);  // the published one
  EXPECT_EQ(board.acknowledge(3), 0);  // taken before: a repeat, not an error
  EXPECT_EQ(board.command(9), kExIllegalValue);
  EXPECT_EQ(board.command(reg::kCommandTrigger), 0);
  pollfd p{board.wake_fd(), POLLIN, 0};
  EXPECT_EQ(::poll(&p, 1, 0), 1) << "a waiting write wakes the cycle's loop";
  RegisterWrite w;
  ASSERT_TRUE(board.take(w));
  EXPECT_EQ(w.kind, RegisterWrite::Kind::Ack);
  EXPECT_EQ(w.sequence, 5u);
  ASSERT_TRUE(board.take(w));
  EXPECT_EQ(w.sequence, 3u);
  ASSERT_TRUE(board.take(w));
  EXPECT_EQ(w.kind, RegisterWrite::Kind::Trigger);
  EXPECT_FALSE(board.take(w));
  EXPECT_EQ(::poll(&p, 1, 0), 0) << "emptied: no wake-up left";
  for (std::size_t i = 0; i < RegisterBoard::kMailbox; ++i) EXPECT_EQ(board.command(reg::kCommandClearFault), 0);
  EXPECT_EQ(board.command(reg::kCommandClearFault), kExServerBusy);
}

TEST(ModbusServer, ServesWithoutAllocating) {
  RegisterBoard board;
  ASSERT_TRUE(board.open());
  InputImage image{};
  image[reg::kStatus] = kStatusResultAvailable;
  image[reg::kSequenceLo] = 1;
  board.publish(image);
  auto s = ModbusServer::open(tcp_settings(), board);
  ASSERT_TRUE(s);
  UniqueFd c = connect(*s);
  const Bytes read = mbap({0x04, 0, 0, 0, 23});
  const Bytes ack = mbap({0x10, 0, 1, 0, 2, 4, 0, 0, 0, 1});
  send(c, read);
  s->serve_once(std::chrono::milliseconds(50));
  ASSERT_EQ(reply(c).size(), 9u + 46u);
  std::array<std::uint8_t, 512> buf;
  int answered = 0;
  RegisterWrite w;
  const palvol::testing::AllocationCounter count;
  for (int i = 0; i < 100; ++i) {
    (void)!::write(c.get(), (i % 2 ? ack : read).data(), (i % 2 ? ack : read).size());
    s->serve_once(std::chrono::milliseconds(50));
    answered += ::recv(c.get(), buf.data(), buf.size(), MSG_DONTWAIT) > 0;
    while (board.take(w)) board.publish(image);
  }
  EXPECT_EQ(count.count(), 0) << "allocations in 100 requests answered";
  EXPECT_EQ(answered, 100);
}

// Function 43 over a serial line (a pty pair): the reply framed as RTU, the unit's address first
// and the CRC-16 last, low byte first (Modbus over Serial Line v1.02, 2.5.1).
TEST(ModbusServer, ReadDeviceIdentificationOverRtu) {
  int master = -1, slave = -1;
  char name[64];
  ASSERT_EQ(::openpty(&master, &slave, name, nullptr, nullptr), 0);
  const UniqueFd m(master), keep(slave);
  FakeRegisters regs;
  ModbusSettings settings;
  settings.rtu.enabled = true;
  settings.rtu.device = name;
  settings.rtu.unit_id = 7;
  settings.byte_timeout_s = 0.02;
  auto s = ModbusServer::open(settings, regs);
  ASSERT_TRUE(s) << s.error().message;
  Bytes req = {7, 0x2B, 0x0E, 1, 0};
  const std::uint16_t crc = frame::crc16(req.data(), static_cast<int>(req.size()));
  req.push_back(static_cast<std::uint8_t>(crc & 0xFF));
  req.push_back(static_cast<std::uint8_t>(crc >> 8));
  send(m, req);
  Bytes got;
  for (int pass = 0; pass < 20 && got.size() < 21; ++pass) {
    s->serve_once(std::chrono::milliseconds(30));
    const Bytes part = reply(m);
    got.insert(got.end(), part.begin(), part.end());
  }
  const Bytes pdu = {0x2B, 0x0E, 1, 0x83, 0, 0, 3, 0, 1, 'V', 1, 1, 'P', 2, 3, '1', '.', '0'};
  ASSERT_EQ(got.size(), 1 + pdu.size() + 2);
  EXPECT_EQ(got[0], 7);
  EXPECT_EQ(Bytes(got.begin() + 1, got.end() - 2), pdu);
  EXPECT_TRUE(frame::rtu_crc_ok(got.data(), static_cast<int>(got.size())));
}
