// palvold's configuration: the shipped example is valid, and each class of mistake is refused with
// a message naming the file, the line, the field and what was expected.
#include "assembly.hpp"
#include "config.hpp"

#include "palvol/platform/files.hpp"

#include <gtest/gtest.h>

#include <unistd.h>

#include <filesystem>
#include <fstream>
#include <regex>
#include <tuple>

using namespace palvol::daemon;

namespace {
const std::filesystem::path kSource = PALVOL_SOURCE_DIR;

std::string example() {
  std::ifstream f(kSource / "etc/palvol-sim.toml");
  return std::string(std::istreambuf_iterator<char>(f), {});
}

// Writes `text` beside the example (so its relative paths still resolve) and loads it.
palvol::Result<DaemonConfig> load_text(const std::string& text) {
  const auto p = kSource / "etc" / (".test-config-" + std::to_string(::getpid()) + ".toml");
  std::ofstream(p) << text;
  auto r = load_config(p);
  std::filesystem::remove(p);
  return r;
}

// load_text() that must succeed.
DaemonConfig example_config(const std::string& text) {
  auto c = load_text(text);
  EXPECT_TRUE(c) << c.error().message;
  return c ? *c : DaemonConfig{};
}

std::string replaced(std::string s, const std::string& from, const std::string& to) {
  const auto at = s.find(from);
  EXPECT_NE(at, std::string::npos) << from;
  return s.replace(at, from.size(), to);
}

void expect_error(const std::string& text, const std::string& pattern) {
  auto r = load_text(text);
  ASSERT_FALSE(r) << "accepted; expected " << pattern;
  EXPECT_TRUE(std::regex_search(r.error().message, std::regex(pattern))) << r.error().message << "\n  expected " << pattern;
}
}  // namespace

// The real arch's example: every hardware table as documented. /var/lib/palvol does not exist on
// the build machine, so the state paths move to a temporary directory; nothing else changes.
TEST(DaemonConfig, ShippedSiteExampleIsValid) {
  auto text = palvol::read_text_file(kSource / "etc/palvol-site.example.toml");
  ASSERT_TRUE(text);
  const auto dir = std::filesystem::temp_directory_path() / ("palvol-site-" + std::to_string(::getpid()));
  std::filesystem::create_directories(dir / "arch");
  std::filesystem::copy_file(kSource / "etc/arch/paper.toml", dir / "arch/paper.toml",
                             std::filesystem::copy_options::overwrite_existing);
  std::string t = *text;
  for (std::size_t at; (at = t.find("/var/lib/palvol")) != std::string::npos;) t.replace(at, 15, dir.string());
  ASSERT_TRUE(palvol::write_file_atomic(dir / "palvold.toml", t));
  auto c = load_config(dir / "palvold.toml");
  ASSERT_TRUE(c) << c.error().message;
  EXPECT_EQ(c->camera.backend, CameraBackend::Devices);
  ASSERT_EQ(c->camera.devices.size(), 3u);
  EXPECT_EQ(c->camera.devices[0].usb.serial, "1206240116");
  EXPECT_EQ(c->camera.devices[1].usb.port_path, "1-1.3");
  EXPECT_EQ(c->camera.devices[0].formats, (std::vector<std::string>{"Z16", "Y16"}));
  EXPECT_EQ(c->trigger.backend, TriggerBackend::Gpiod);
  EXPECT_TRUE(c->trigger.gpiod.barrier.active_low);
  ASSERT_TRUE(c->trigger.gpiod.second_barrier.has_value());
  EXPECT_EQ(c->trigger.gpiod.second_barrier->offset, 27u);
  EXPECT_DOUBLE_EQ(c->trigger.gpiod.barrier_spacing_m, 0.45);
  EXPECT_TRUE(c->realtime.lock_memory);
  EXPECT_EQ(c->realtime.priority, 20);
  EXPECT_EQ(c->capture.ring_frames, 8);
  EXPECT_EQ(c->camera.pass_interval_s, 0.0);  // devices: triggered, not timed
  std::filesystem::remove_all(dir);
}

// Hardware tables' mistakes name the field, the line and what was expected.
TEST(DaemonConfig, HardwareTableMistakes) {
  const auto dir = std::filesystem::temp_directory_path() / ("palvol-hwcfg-" + std::to_string(::getpid()));
  std::filesystem::create_directories(dir);
  const std::string head =
      "[camera]\nbackend = \"devices\"\narch_file = \"" + (kSource / "etc/arch/paper.toml").string() + "\"\n";
  const std::string tail =
      "[calibration]\nfile = \"c.json\"\n[journal]\npath = \"" + (dir / "j.bin").string() + "\"\n[modbus.tcp]\nport = 0\n";
  struct Case {
    std::string body, expect;
  } cases[] = {
      {"[[camera.device]]\nrole = \"left\"\nnode = \"/dev/video0\"\nusb_serial = \"1\"\n",
       "expected exactly one of usb_serial, usb_port"},
      {"[[camera.device]]\nrole = \"left\"\nusb_port = \"usb3\"\n", "camera.device[0].usb_port"},
      {"[[camera.device]]\nrole = \"left\"\nnode = \"/dev/video0\"\nformats = \"Z16, MJPG\"\n", "expected Z16 and/or Y16"},
      {"[[camera.device]]\nrole = \"left\"\nnode = \"/dev/video0\"\n[[camera.device]]\nrole = \"left\"\nnode = \"/dev/video1\"\n",
       "\"left\" is bound twice"},
      {"scenes_dir = \"x\"\n[[camera.device]]\nrole = \"left\"\nnode = \"/dev/video0\"\n", "only for backend = \"sim\""},
      {"[[camera.device]]\nrole = \"left\"\nnode = \"/dev/video0\"\n[trigger]\nbackend = \"gpiod\"\nline = 3\n",
       "trigger: missing field 'chip'"},
      {"[[camera.device]]\nrole = \"left\"\nnode = \"/dev/video0\"\n[trigger]\nbackend = \"gpiod\"\nchip = \"gpiochip0\"\nline = "
       "3\nbarrier_spacing_m = 0.4\n",
       "only with second_line"},
      {"[[camera.device]]\nrole = \"left\"\nnode = \"/dev/video0\"\n[realtime]\npriority = 120\n",
       "realtime.priority: expected an integer in [0, 99]"},
      {"[[camera.device]]\nrole = \"left\"\nnode = \"/dev/video0\"\n[capture]\nring_frames = 1\n", "capture.ring_frames"},
  };
  for (const Case& k : cases) {
    ASSERT_TRUE(palvol::write_file_atomic(dir / "p.toml", head + k.body + tail));
    auto c = load_config(dir / "p.toml");
    ASSERT_FALSE(c) << k.body;
    EXPECT_NE(c.error().message.find(k.expect), std::string::npos) << c.error().message;
    EXPECT_NE(c.error().message.find("p.toml:"), std::string::npos) << c.error().message;
  }
  std::filesystem::remove_all(dir);
}

TEST(DaemonConfig, ShippedSimulatedExampleIsValid) {
  auto c = load_config(kSource / "etc/palvol-sim.toml");
  ASSERT_TRUE(c) << c.error().message;
  EXPECT_EQ(c->camera.backend, CameraBackend::Sim);
  EXPECT_EQ(c->trigger.backend, TriggerBackend::Sim);  // the simulated arch brings its own barrier
  EXPECT_EQ(c->camera.pass_interval_s, 5.0);
  EXPECT_TRUE(std::filesystem::is_directory(c->camera.scenes_dir));
  EXPECT_EQ(c->calibration.file, kSource / "etc/arch/paper.toml");
  EXPECT_EQ(c->cycle.queue_depth, 4);
  EXPECT_TRUE(c->modbus.tcp.enabled);
  EXPECT_EQ(c->modbus.tcp.port, 1502);
  EXPECT_FALSE(c->modbus.rtu.enabled);
  EXPECT_EQ(c->log.level, palvol::LogLevel::Info);  // no [log]: the default
  EXPECT_TRUE(c->legal.enabled);
  EXPECT_EQ(c->legal.scale_interval_mm, 5);
  EXPECT_EQ(c->legal.max_mm[0], 1800);
  EXPECT_FALSE(c->legal.sealed);
}

// [legal]'s maxima must fit the arch's working volume (the paper arch's: 1.9 x 1.5 x 2.0 m), which
// is known only once the arch is loaded.
TEST(DaemonConfig, LegalMaximaBeyondTheArchsWorkingVolumeAreRefusedWhenTheArchIsLoaded) {
  auto fits = assemble(example_config(replaced(example(), "max_length_mm = 1800", "max_length_mm = 1900")));
  EXPECT_TRUE(fits) << fits.error().message;
  for (const auto& [from, to, field] :
       {std::tuple{"max_length_mm = 1800", "max_length_mm = 1901", "max_length_mm: expected at most 1900 mm"},
        std::tuple{"max_width_mm = 1400", "max_width_mm = 1501", "max_width_mm: expected at most 1500 mm"},
        std::tuple{"max_height_mm = 1900", "max_height_mm = 2001", "max_height_mm: expected at most 2000 mm"}}) {
    auto a = assemble(example_config(replaced(example(), from, to)));
    ASSERT_FALSE(a) << to;
    EXPECT_NE(a.error().message.find(std::string("legal.") + field), std::string::npos) << a.error().message;
  }
}

TEST(DaemonConfig, EachMistakeNamesFileLineFieldAndExpectation) {
  const std::string t = example();
  const std::string f = R"(\.test-config-\d+\.toml:)";
  expect_error(replaced(t, "seed = 1", "seed = = 1"), f + R"(\d+:\d+: )");
  // write_allow: dotted quads and prefixes only, nothing around them.
  for (const char* bad : {"1.2.3.4x", "1.2.3.4.5", " 10.0.0.1", "10.0.0.0/ 8", "10.0.0.0/+8", "4294967306.0.0.1", "10.0.0.1/",
                          "1.2.3.4/33", "256.0.0.0", "10.0.0.1/8"})
    expect_error(replaced(t, "port = 1502", std::string("port = 1502\nwrite_allow = [\"") + bad + "\"]"),
                 f + R"(\d+: modbus\.tcp\.write_allow: expected IPv4 addresses or networks)");
  {
    auto ok =
        load_text(replaced(t, "port = 1502", "port = 1502\nwrite_allow = [\"10.0.0.0/8\", \"192.168.1.7\", \"0.0.0.0/0\"]"));
    ASSERT_TRUE(ok) << ok.error().message;
    ASSERT_EQ(ok->modbus.tcp.write_allow.size(), 3u);
    EXPECT_TRUE(ok->modbus.tcp.writes_restricted);
    EXPECT_TRUE(ok->modbus.tcp.write_allow[0].contains(0x0A010203u));   // 10.1.2.3
    EXPECT_FALSE(ok->modbus.tcp.write_allow[0].contains(0x0B000001u));  // 11.0.0.1
    EXPECT_TRUE(ok->modbus.tcp.write_allow[1].contains(0xC0A80107u));
    EXPECT_FALSE(ok->modbus.tcp.write_allow[1].contains(0xC0A80108u));
    EXPECT_TRUE(ok->modbus.tcp.write_allow[2].contains(0x01020304u));  // everyone
  }
  // Paths the OS would read otherwise than the file says, or cannot take: refused, not thrown.
  expect_error(replaced(t, "\nfile = \"arch/paper.toml\"", "\nfile = \"arch/paper.toml\\u0000.json\""),
               f + R"(\d+: calibration\.file: expected a path, got one with a NUL character)");
  expect_error(replaced(t, "scenes_dir = \"scenes\"", "scenes_dir = \"" + std::string(5000, 'a') + "\""),
               f + R"(\d+: camera\.scenes_dir: expected a path of at most 4095 bytes, got \d+)");
  expect_error(replaced(t, "path = \"/tmp/palvol-sim-journal.bin\"", "path = \"/tmp/" + std::string(300, 'j') + "\""),
               f + R"(\d+: journal\.path: expected names of at most 255 bytes, got one of 300)");
  expect_error(replaced(t, "queue_depth = 4", "queue_depht = 4"),
               f + R"(\d+: cycle\.queue_depht: unknown field \(known fields: queue_depth)");
  expect_error(replaced(t, "queue_depth = 4", "queue_depth = 0"),
               f + R"(\d+: cycle\.queue_depth: expected an integer in \[1, 64\], got 0)");
  expect_error(replaced(t, "port = 1502", "port = \"1502\""),
               f + R"(\d+: modbus\.tcp\.port: expected an integer in \[0, 65535\], got "1502")");
  expect_error(replaced(t, "pass_interval_s = 5.0", "pass_interval_s = 0.1"),
               f + R"(\d+: camera\.pass_interval_s: expected 0 \(trigger only\) or a number in \[0\.5, 3600\])");
  expect_error(replaced(t, "byte_timeout_s = 0.2", "byte_timeout_s = 0.2\nrequest_timeout_s = 0.01"),
               f + R"(\d+: modbus\.request_timeout_s: expected a number in \[0\.05, 10\], got 0\.01)");
  expect_error(replaced(t, "[journal]\npath = ", "[journal]\nfile = "), f + R"(\d+: journal\.file: unknown field)");
  expect_error(replaced(t, "path = \"/tmp/palvol-sim-journal.bin\"", "path = \"/nonexistent/dir/j.bin\""),
               f + R"(\d+: journal\.path: expected a file in an existing directory)");
  expect_error(replaced(t, "max_bytes = 1048576", "max_bytes = 10"),
               f + R"(\d+: journal\.max_bytes: expected an integer in \[1024, )");
  expect_error(replaced(t, "bind = \"127.0.0.1\"", "bind = \"127.0.0.256\""),
               f + R"(\d+: modbus\.tcp\.bind: expected an IPv4 address)");
  expect_error(replaced(t, "arch_file = \"arch/paper.toml\"", "arch_file = \"arch/nope.toml\""),
               f + R"(\d+: camera\.arch_file: expected an existing arch file)");
  expect_error(replaced(t, "[modbus.tcp]\nbind", "[modbus.tcp]\nenabled = false\nbind"),
               f + R"(\d+: modbus: expected \[modbus\.tcp\] or \[modbus\.rtu\] enabled)");
  expect_error(t + "\n[modbus.rtu]\nbaud = 9600\n", f + R"(\d+: modbus\.rtu: missing field 'device' \(expected a string\))");
  expect_error(t + "\n[modbus.rtu]\ndevice = \"/dev/ttyS0\"\nstop_bits = 3\n",
               f + R"(\d+: modbus\.rtu\.stop_bits: expected an integer in \[1, 2\], got 3)");
  expect_error(t + "\n[extra]\nx = 1\n", f + R"(\d+: extra: unknown field)");
  expect_error("[log]\nlevel = \"loud\"\n" + t,
               f + R"(2: log\.level: expected one of "error", "warning", "notice", "info", "debug", got "loud")");
  expect_error(t + "\n[trigger]\nbackend = \"gpiod\"\n",
               f + R"(\d+: trigger\.backend: expected "sim" \(or no \[trigger\] table\))");
  expect_error(replaced(replaced(t, "max_bytes = 1048576", "max_bytes = 2048"), "queue_depth = 4", "queue_depth = 64"),
               f + R"(\d+: journal\.max_bytes: expected at least 8448 bytes)");
  expect_error(replaced(t, "ground_tolerance_m = 0.015", "ground_tolerance_m = 2"),
               f + R"(\d+: pipeline\.ground_tolerance_m: expected a number in \[0\.001, 0\.1\], got 2)");
}

TEST(DaemonConfig, TheLogLevelIsReadByItsName) {
  auto c = load_text("[log]\nlevel = \"debug\"\n" + example());
  ASSERT_TRUE(c) << c.error().message;
  EXPECT_EQ(c->log.level, palvol::LogLevel::Debug);
}

TEST(DaemonConfig, RtuSettings) {
  auto c = load_text(example() +
                     "\n[modbus.rtu]\ndevice = \"/dev/ttyS0\"\nbaud = 115200\nparity = \"none\"\nstop_bits = 2\nunit_id = 9\n");
  ASSERT_TRUE(c) << c.error().message;
  EXPECT_TRUE(c->modbus.rtu.enabled);
  EXPECT_EQ(c->modbus.rtu.baud, 115200);
  EXPECT_EQ(c->modbus.rtu.parity, 'N');
  EXPECT_EQ(c->modbus.rtu.stop_bits, 2);
  EXPECT_EQ(c->modbus.rtu.unit_id, 9);
}

// The site's pallet types, in the order given (the first of an outline is the one assumed), each
// mistake named with its field.
TEST(DaemonConfig, PalletTypesAreReadInOrderAndChecked) {
  const std::string types =
      "\n[[pipeline.pallet_type]]\nname = \"chep-1000\"\nlength_m = 1.2\nwidth_m = 1.0\nheight_m = 0.15\n"
      "\n[[pipeline.pallet_type]]\nname = \"sheet\"\nlength_m = 1.2\nwidth_m = 0.8\nheight_m = 0.002\n";
  auto c = load_text(example() + types);
  ASSERT_TRUE(c) << c.error().message;
  ASSERT_EQ(c->pipeline.pallet_type_count, 2);
  EXPECT_EQ(c->pipeline.pallet_types[0].name, "chep-1000");
  EXPECT_FLOAT_EQ(c->pipeline.pallet_types[0].width_m, 1.0f);
  EXPECT_FLOAT_EQ(c->pipeline.pallet_types[1].height_m, 0.002f);
  auto d = load_text(example());
  ASSERT_TRUE(d);
  EXPECT_EQ(d->pipeline.pallet_type_count, palvol::PipelineConfig{}.pallet_type_count) << "none listed: the defaults";
  const std::string f = R"(\.test-config-\d+\.toml:)";
  expect_error(example() + replaced(types, "width_m = 1.0", "width_m = 1.3"),
               f + R"(\d+: pipeline\.pallet_type.*width_m: expected at most length_m \(1\.2\), got 1\.3)");
  expect_error(example() + replaced(types, "height_m = 0.15\n", ""),
               f + R"(\d+: pipeline\.pallet_type.*missing field 'height_m')");
  expect_error(example() + replaced(types, "height_m = 0.15", "height_m = 0.15\nheigth_m = 1"),
               f + R"(\d+: pipeline\.pallet_type.*heigth_m: unknown field)");
  expect_error(replaced(example(), "overhang_allowance_m = 0.06", "pallet_height_m = 0.144"),
               f + R"(\d+: pipeline\.pallet_height_m: unknown field)");
}
