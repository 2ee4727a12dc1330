// The Modbus register map (docs/modbus.md) over the measuring cycle: what the PLC reads is the
// cycle's state and its published result; its commands go to the software trigger and the cycle.
#pragma once

#include "cycle.hpp"
#include "modbus_server.hpp"

#include "palvol/hal/trigger.hpp"

#include <cstdint>

namespace palvol::daemon {

class CycleRegisters final : public RegisterHandler {
 public:
  CycleRegisters(Cycle& cycle, SoftwareTrigger& software) : cycle_(cycle), software_(software) {}
  std::uint16_t heartbeat = 0;  // counted up once a second by the daemon's loop

  void fill_input(std::span<std::uint16_t, reg::kInputCount> r) override;
  std::uint8_t command(std::uint16_t value) override;
  std::uint8_t acknowledge(std::uint32_t sequence) override;

 private:
  Cycle& cycle_;
  SoftwareTrigger& software_;
};

}  // namespace palvol::daemon
