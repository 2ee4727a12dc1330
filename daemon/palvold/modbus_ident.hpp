// Read Device Identification: function 43, MEI type 14 (Modbus Application Protocol v1.1b3,
// 6.21), which libmodbus does not answer. The server composes its reply from the device's
// identity (modbus_server.hpp, DeviceIdentity).
#pragma once

#include "modbus_server.hpp"

#include <cstdint>
#include <span>

namespace palvol::daemon::ident {

inline constexpr std::uint8_t kFunction = 0x2B, kMeiType = 0x0E;
// Basic, regular and extended identification, stream and individual access.
inline constexpr std::uint8_t kConformity = 0x83;
inline constexpr int kMaxPdu = 253;

// The reply's PDU to the request PDU `pdu` (function code first) in `out` (kMaxPdu bytes at
// least): its length, or the exception code as a negative number: 1 for another MEI type, 3 for
// a read device id code other than 1-4 or a request of another size, 2 for an object that code 4
// (one object) names and the device does not have. Codes 1-3 stream the objects of their
// category and those below it from the object named (from object 0 when it is none of them),
// as many as fit, then "more follows" with the next one's id.
[[nodiscard]] int reply(const DeviceIdentity& d, std::span<const std::uint8_t> pdu, std::span<std::uint8_t> out);

}  // namespace palvol::daemon::ident
