#include "modbus_ident.hpp"

#include <algorithm>
#include <array>
#include <cstring>

namespace palvol::daemon::ident {

namespace {
// Every object, in the order a stream gives them: basic 0x00-0x02, regular 0x03-0x06, extended 0x80.
constexpr std::array<int, 8> kObjects{0x00, 0x01, 0x02, 0x03, 0x04, 0x05, 0x06, 0x80};
constexpr int kLastOf[4] = {0, 0x02, 0x7F, 0xFF};  // by read device id code 1-3: the category's last id
constexpr int kMaxValue = kMaxPdu - 7 - 2;         // one object always fits a reply
}  // namespace

int reply(const DeviceIdentity& d, std::span<const std::uint8_t> pdu, std::span<std::uint8_t> out) {
  if (pdu.size() < 2 || pdu[1] != kMeiType) return -kExIllegalFunction;
  if (pdu.size() != 4 || pdu[2] < 1 || pdu[2] > 4 || out.size() < static_cast<std::size_t>(kMaxPdu)) return -kExIllegalValue;
  const int code = pdu[2], asked = pdu[3];
  if (code == 4 && d.object(asked) == nullptr) return -kExIllegalAddress;
  out[0] = kFunction;
  out[1] = kMeiType;
  out[2] = static_cast<std::uint8_t>(code);
  out[3] = kConformity;
  out[4] = 0;  // more follows
  out[5] = 0;  // next object id
  int n = 7, count = 0;
  const auto put = [&](int id) {
    const std::string& v = *d.object(id);
    const int len = std::min(static_cast<int>(v.size()), kMaxValue);
    if (n + 2 + len > kMaxPdu) return false;
    out[static_cast<std::size_t>(n)] = static_cast<std::uint8_t>(id);
    out[static_cast<std::size_t>(n + 1)] = static_cast<std::uint8_t>(len);
    std::memcpy(out.data() + n + 2, v.data(), static_cast<std::size_t>(len));
    n += 2 + len;
    ++count;
    return true;
  };
  if (code == 4) {
    (void)put(asked);
  } else {
    const int last = kLastOf[code];
    const int first = asked <= last && d.object(asked) != nullptr ? asked : 0;  // an unknown one: from the start
    for (const int id : kObjects) {
      if (id < first || id > last) continue;
      if (!put(id)) {
        out[4] = 0xFF;
        out[5] = static_cast<std::uint8_t>(id);
        break;
      }
    }
  }
  out[6] = static_cast<std::uint8_t>(count);
  return n;
}

}  // namespace palvol::daemon::ident
