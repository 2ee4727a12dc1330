// Where a Modbus request ends, decided from its bytes before libmodbus sees them: the server reads
// requests itself, without blocking, and needs to know when one is whole, and when bytes are not
// a request at all (Modbus Application Protocol v1.1b3 and Modbus over Serial Line v1.02).
#pragma once

#include <cstdint>

namespace palvol::daemon::frame {

inline constexpr int kMbapBytes = 7;      // transaction id, protocol id, length, unit id
inline constexpr int kMaxTcpBytes = 260;  // the MBAP header and a 253-byte PDU
inline constexpr int kMaxRtuBytes = 256;  // address, a 253-byte PDU, CRC
inline constexpr int kNotModbus = -1;     // the bytes cannot start a request
inline constexpr int kUnsized = -2;       // RTU: a function whose size the bytes do not give

// The whole size of the TCP request whose first `have` bytes are at `q`: 0 until the MBAP header
// has come; kNotModbus for a protocol id other than 0 or a length outside 2..254.
[[nodiscard]] int tcp_size(const std::uint8_t* q, int have);
// A whole TCP request whose PDU has the size its function gives it (functions this server
// does not size pass): anything else is not Modbus.
[[nodiscard]] bool tcp_consistent(const std::uint8_t* q, int size);

// The whole size of the RTU request whose first `have` bytes are at `q`: 0 until the bytes that
// give it have come; kUnsized for a function that does not give its size (the frame then ends
// at the line's silence).
[[nodiscard]] int rtu_size(const std::uint8_t* q, int have);
// CRC-16/MODBUS (polynomial 0xA001 reflected, initial 0xFFFF) of `n` bytes.
[[nodiscard]] std::uint16_t crc16(const std::uint8_t* p, int n);
// The last two bytes (low byte first) are the CRC of those before.
[[nodiscard]] bool rtu_crc_ok(const std::uint8_t* q, int size);

}  // namespace palvol::daemon::frame
