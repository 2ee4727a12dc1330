#include "modbus_frame.hpp"

namespace palvol::daemon::frame {

namespace {
int be16(const std::uint8_t* p) { return (p[0] << 8) | p[1]; }

// The PDU size of a request of `function` (the function code included), from the PDU's first
// `have` bytes: 0 until they give it, kUnsized for a function not sized here.
int pdu_size(const std::uint8_t* pdu, int have) {
  switch (pdu[0]) {
    case 0x01:  // read coils
    case 0x02:  // read discrete inputs
    case 0x03:  // read holding registers
    case 0x04:  // read input registers
    case 0x05:  // write single coil
    case 0x06:  // write single register
      return 5;
    case 0x07:  // read exception status
    case 0x0B:  // get comm event counter
    case 0x0C:  // get comm event log
    case 0x11:  // report server id
      return 1;
    case 0x0F:  // write multiple coils: address, quantity, byte count, values
    case 0x10:  // write multiple registers
      return have < 6 ? 0 : 6 + pdu[5];
    case 0x16:  // mask write register
      return 7;
    case 0x17:  // read/write multiple registers: ..., write byte count at 9, values
      return have < 10 ? 0 : 10 + pdu[9];
    case 0x2B:  // encapsulated interface: MEI type 14 (read device identification) is code and object id
      return have < 2 ? 0 : pdu[1] == 0x0E ? 4 : kUnsized;
    default:  // diagnostics (0x08: its data depends on the sub-function), other MEI types...
      return kUnsized;
  }
}
}  // namespace

int tcp_size(const std::uint8_t* q, int have) {
  if (have < kMbapBytes) return 0;
  const int length = be16(q + 4);  // the unit id and the PDU
  if (be16(q + 2) != 0 || length < 2 || length > 254) return kNotModbus;
  return 6 + length;
}

bool tcp_consistent(const std::uint8_t* q, int size) {
  const int pdu = size - kMbapBytes;
  const int need = pdu_size(q + kMbapBytes, pdu);
  return need == kUnsized || need == pdu;
}

int rtu_size(const std::uint8_t* q, int have) {
  if (have < 2) return 0;
  const int pdu = pdu_size(q + 1, have - 1);
  return pdu > 0 ? 1 + pdu + 2 : pdu;
}

std::uint16_t crc16(const std::uint8_t* p, int n) {
  std::uint16_t crc = 0xFFFF;
  for (int i = 0; i < n; ++i) {
    crc ^= p[i];
    for (int bit = 0; bit < 8; ++bit) crc = (crc & 1) ? static_cast<std::uint16_t>((crc >> 1) ^ 0xA001) : crc >> 1;
  }
  return crc;
}

bool rtu_crc_ok(const std::uint8_t* q, int size) {
  if (size < 4) return false;
  const std::uint16_t crc = crc16(q, size - 2);
  return q[size - 2] == (crc & 0xFF) && q[size - 1] == (crc >> 8);
}

}  // namespace palvol::daemon::frame
