// palvold's configuration (docs/config.md): load_config over a file the input becomes, in a
// scratch directory where arch/ and scenes/ are the repository's etc/arch and etc/scenes, so the
// shipped files' relative paths resolve. A refusal names the file; an accepted configuration
// holds only values in the documented ranges.
#include "fuzz_support.hpp"

#include "config.hpp"
#include "journal.hpp"

#include <string>

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  using palvol::fuzz::check;
  namespace pd = palvol::daemon;
  static const std::filesystem::path path = [] {
    const auto& dir = palvol::fuzz::scratch_dir("config");
    const std::filesystem::path etc = std::filesystem::path(PALVOL_SOURCE_DIR) / "etc";
    std::filesystem::create_directory_symlink(etc / "arch", dir / "arch");
    std::filesystem::create_directory_symlink(etc / "scenes", dir / "scenes");
    return dir / "palvold.toml";
  }();
  palvol::fuzz::write_file(path, palvol::fuzz::as_text(data, size));
  auto config = pd::load_config(path);
  if (!config) {
    palvol::fuzz::check_refusal(config.error().message, path.string());
    return 0;
  }
  const pd::DaemonConfig& c = *config;
  check(c.source == path, "the configuration knows its file");
  check(!c.calibration.file.empty() && !c.journal.path.empty(), "the required paths are set");
  check(c.cycle.queue_depth >= 1, "the queue holds a result");
  check(c.journal.max_bytes >= static_cast<std::int64_t>(pd::kJournalRecordSize) * (2 * c.cycle.queue_depth + 4),
        "a rotated journal has room for the pending results");
  check(c.journal.keep_files >= 1 && c.journal.keep_files <= 100, "keep_files is within 1 to 100");
  check(c.modbus.unit_id >= 1 && c.modbus.unit_id <= 247, "the unit id is within 1 to 247");
  check(c.modbus.tcp.port >= 0 && c.modbus.tcp.port <= 65535, "the TCP port is within 0 to 65535");
  check(c.modbus.tcp.max_clients >= 1 && c.modbus.tcp.max_clients <= 64, "max_clients is within 1 to 64");
  check(c.modbus.rtu.parity == 'N' || c.modbus.rtu.parity == 'E' || c.modbus.rtu.parity == 'O', "the parity is N, E or O");
  check(c.modbus.rtu.stop_bits == 1 || c.modbus.rtu.stop_bits == 2, "1 or 2 stop bits");
  return 0;
}
