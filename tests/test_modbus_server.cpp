// The Modbus server's framing and deadlines, driven pass by pass (serve_once) over socketpairs:
// requests checked against hand-built frames of the Modbus specifications, and the CRC against
// the specification's worked example.
#include "modbus_frame.hpp"
#include "modbus_server.hpp"
#include "registers.hpp"

#include "alloc_counter.hpp"

#include <gtest/gtest.h>

#include <poll.h>
#include <sys/socket.h>
#include <unistd.h>

#include <array>
#include <chrono>
#include <thread>
#include <vector>

using namespace palvol::daemon;
using palvol::UniqueFd;
using Bytes = std::vector<std::uint8_t>;

namespace {

// Input registers 0..22 read as 100 + address; commands and acks recorded.
class FakeRegisters : public RegisterHandler {
 public:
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
  std::vector<std::uint16_t> commands;
  std::vector<std::uint32_t> acks;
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
  const Bytes mei = {1, 0x2B, 0x0E};
  EXPECT_EQ(frame::rtu_size(mei.data(), 3), frame::kUnsized);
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
  send(other, mbap({0x2B, 0x0E, 1, 0}));  // device identification: not sized, refused with exception 1
  s->serve_once(std::chrono::milliseconds(50));
  EXPECT_EQ(reply(other), (Bytes{0, 7, 0, 0, 0, 3, 1, 0xAB, 1}));
  const auto st = s->stats();
  EXPECT_EQ(st.other_unit, 1u);
  EXPECT_EQ(st.dropped_requests, 1u);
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
