// hal/usb against an emulated bus: tests/emul/fake_libusb.cpp (preloaded in place of libusb, driven
// through its control API) and a sysfs tree laid out as the kernel does (bus/usb/devices links to
// devices/..., interface directories with video4linux/videoN, class/video4linux links back).
// Each test places known cameras on known ports and nodes, then checks what the code finds.
#include "palvol/hal/usb_devices.hpp"

#include <gtest/gtest.h>

#include "emul/fake_libusb.hpp"
#include "test_support.hpp"

#include <dlfcn.h>
#include <libusb.h>

#include <array>
#include <chrono>
#include <cstdlib>
#include <fstream>
#include <initializer_list>
#include <map>
#include <string>
#include <vector>

namespace palvol {
namespace {

namespace fs = std::filesystem;
using palvol::testing::TempDir;

// The fake's control API, looked up in the preloaded library (not linked: without the preload a
// test must fail here rather than reach the real bus).
struct FakeBus {
  decltype(&fake_libusb_clear) clear = nullptr;
  decltype(&fake_libusb_add) add = nullptr;
  decltype(&fake_libusb_remove) remove = nullptr;
  decltype(&fake_libusb_set_order) set_order = nullptr;
  decltype(&fake_libusb_set_open_error) set_open_error = nullptr;
  decltype(&fake_libusb_reset_count) reset_count = nullptr;
  decltype(&fake_libusb_open_handles) open_handles = nullptr;
  decltype(&fake_libusb_live_contexts) live_contexts = nullptr;
  decltype(&fake_libusb_set_hotplug_capable) set_hotplug_capable = nullptr;

  template <typename F>
  static void bind(F& f, const char* name) {
    f = reinterpret_cast<F>(dlsym(RTLD_DEFAULT, name));
  }
  bool load() {
    bind(clear, "fake_libusb_clear");
    bind(add, "fake_libusb_add");
    bind(remove, "fake_libusb_remove");
    bind(set_order, "fake_libusb_set_order");
    bind(set_open_error, "fake_libusb_set_open_error");
    bind(reset_count, "fake_libusb_reset_count");
    bind(open_handles, "fake_libusb_open_handles");
    bind(live_contexts, "fake_libusb_live_contexts");
    bind(set_hotplug_capable, "fake_libusb_set_hotplug_capable");
    return clear && add && remove && set_order && set_open_error && reset_count && open_handles && live_contexts &&
           set_hotplug_capable;
  }
};

void write(const fs::path& p, const std::string& text) {
  fs::create_directories(p.parent_path());
  std::ofstream(p) << text << "\n";
}

// A sysfs tree as Linux lays it out for USB devices and their V4L2 nodes.
class Sysfs {
 public:
  struct Interface {
    std::string number;      // "1.0": configuration.interface
    std::vector<int> video;  // videoN made by the driver on this interface
  };

  const fs::path& root() const { return dir_.path(); }
  UsbEnvironment env() const { return {dir_.path(), "/dev"}; }

  // `port_path` "1-1.2"; `with_interface_dirs` false leaves only /sys/class/video4linux (the fallback).
  void add(const std::string& port_path, const std::string& serial, std::initializer_list<Interface> interfaces,
           bool with_interface_dirs = true) {
    const fs::path dev = device_dir(port_path);
    fs::create_directories(dev);
    write(dev / "serial", serial);
    write(dev / "manufacturer", "sysfs manufacturer");
    write(dev / "product", "sysfs product");
    const fs::path link = root() / "bus/usb/devices" / port_path;
    fs::create_directories(link.parent_path());
    fs::create_directory_symlink(fs::relative(dev, link.parent_path()), link);
    for (const auto& itf : interfaces) {
      const std::string itf_name = port_path + ":" + itf.number;
      fs::create_directories(dev / itf_name);
      for (int n : itf.video) {
        const std::string v = "video" + std::to_string(n);
        const fs::path cls = root() / "class/video4linux" / v;
        fs::create_directories(cls.parent_path());
        if (with_interface_dirs) {
          const fs::path node_dir = dev / itf_name / "video4linux" / v;
          write(node_dir / "dev", "81:" + std::to_string(n));
          fs::create_directory_symlink("../../../" + itf_name, node_dir / "device");
          fs::create_directory_symlink(fs::relative(node_dir, cls.parent_path()), cls);
        } else {
          write(cls / "dev", "81:" + std::to_string(n));
          fs::create_directory_symlink(fs::relative(dev / itf_name, cls), cls / "device");
        }
      }
    }
  }

  // The device went away: the kernel removes its directories and its class links.
  void remove(const std::string& port_path) {
    fs::remove_all(device_dir(port_path));
    fs::remove(root() / "bus/usb/devices" / port_path);
    std::error_code ec;
    for (const auto& e : fs::directory_iterator(root() / "class/video4linux", ec)) {
      std::error_code ec2;
      if (!fs::exists(e.path() / "device", ec2)) fs::remove_all(e.path());
    }
  }

 private:
  // devices/pci0000:00/0000:00:14.0/usb1/1-1/1-1.2: each hub level nests.
  fs::path device_dir(const std::string& port_path) const {
    const std::string bus = port_path.substr(0, port_path.find('-'));
    fs::path p = root() / "devices/pci0000:00/0000:00:14.0" / ("usb" + bus);
    std::string chain = bus + "-";
    const std::string ports = port_path.substr(port_path.find('-') + 1);
    std::size_t start = 0;
    while (true) {
      const std::size_t dot = ports.find('.', start);
      chain += ports.substr(start, dot - start);
      p /= chain;
      if (dot == std::string::npos) break;
      chain += '.';
      start = dot + 1;
    }
    return p;
  }
  TempDir dir_{"sysfs"};
};

class UsbDevices : public ::testing::Test {
 protected:
  void SetUp() override {
    ASSERT_TRUE(fake.load()) << "tests/emul/fake_libusb is not preloaded: run this test through ctest "
                                "(LD_PRELOAD=libpalvol_fake_libusb.so)";
    fake.clear();
  }
  void TearDown() override {
    if (!fake.open_handles) return;
    EXPECT_EQ(fake.open_handles(), 0) << "a libusb handle was left open";
  }

  // A camera on the fake bus at "bus-ports" with its sysfs side.
  int plug(std::uint16_t vid, std::uint16_t pid, const std::string& serial, const std::string& port_path,
           std::initializer_list<Sysfs::Interface> interfaces, const char* product = "camera") {
    const std::uint8_t bus = static_cast<std::uint8_t>(std::stoi(port_path.substr(0, port_path.find('-'))));
    std::vector<std::uint8_t> ports;
    std::string rest = port_path.substr(port_path.find('-') + 1);
    for (std::size_t s = 0, d; s <= rest.size(); s = d + 1) {
      d = rest.find('.', s);
      if (d == std::string::npos) d = rest.size();
      ports.push_back(static_cast<std::uint8_t>(std::stoi(rest.substr(s, d - s))));
    }
    sysfs.add(port_path, serial, interfaces);
    return fake.add(vid, pid, "maker", product, serial.c_str(), bus, ports.data(), static_cast<int>(ports.size()),
                    static_cast<std::uint8_t>(10 + next_address++));
  }
  void unplug(int id, const std::string& port_path) {
    ASSERT_EQ(fake.remove(id), 0);
    sysfs.remove(port_path);
  }

  std::string find(DeviceLocator& loc) {
    std::array<char, 128> node{};
    return loc.find(node) ? std::string(node.data()) : std::string("(absent)");
  }

  std::unique_ptr<UsbLocator> locator(UsbBinding b) {
    auto l = UsbLocator::create(std::move(b), sysfs.env());
    EXPECT_TRUE(l.has_value()) << (l ? "" : l.error().message);
    return l ? std::move(*l) : nullptr;
  }

  FakeBus fake;
  Sysfs sysfs;
  int next_address = 0;
};

::testing::AssertionResult contains(const std::string& haystack, const std::string& needle) {
  if (haystack.find(needle) != std::string::npos) return ::testing::AssertionSuccess();
  return ::testing::AssertionFailure() << "\"" << haystack << "\" does not contain \"" << needle << "\"";
}

TEST_F(UsbDevices, ListingMatchesTheEmulatedBus) {
  // RealSense: nodes on two interfaces, numbered against interface order to check the sort.
  plug(0x8086, 0x0b07, "8271030", "2-1", {{"1.0", {4, 5}}, {"1.3", {2, 3}}}, "Intel RealSense D435");
  plug(0x1d27, 0x0601, "1209230123", "1-1.2", {{"1.0", {0}}}, "Xtion PRO LIVE");
  plug(0x1ad2, 0x0001, "4000123", "1-1.4", {});               // MESA SwissRanger: libusb, no V4L2 node
  plug(0x046d, 0xc31c, "", "1-1.1", {});                      // a keyboard: not a camera
  plug(0x046d, 0x085e, "webcam1", "1-1.3", {{"1.0", {12}}});  // any UVC camera has a node

  auto all = list_usb_devices(sysfs.env());
  ASSERT_TRUE(all.has_value()) << all.error().message;
  ASSERT_EQ(all->size(), 5u);
  const UsbDeviceInfo& rs = (*all)[0];
  EXPECT_EQ(rs.vendor_id, 0x8086);
  EXPECT_EQ(rs.product_id, 0x0b07);
  EXPECT_EQ(rs.serial, "8271030");
  EXPECT_EQ(rs.product, "Intel RealSense D435");
  EXPECT_EQ(rs.manufacturer, "maker");
  EXPECT_EQ(rs.port_path, "2-1");
  EXPECT_EQ(rs.bus, 2);
  EXPECT_FALSE(rs.strings_from_sysfs);
  EXPECT_EQ(rs.video_nodes, (std::vector<std::string>{"/dev/video4", "/dev/video5", "/dev/video2", "/dev/video3"}));
  EXPECT_EQ((*all)[1].port_path, "1-1.2");
  EXPECT_EQ((*all)[1].video_nodes, std::vector<std::string>{"/dev/video0"});
  EXPECT_TRUE((*all)[3].video_nodes.empty());
  EXPECT_TRUE((*all)[3].serial.empty());

  auto cams = list_usb_cameras(sysfs.env());
  ASSERT_TRUE(cams.has_value()) << cams.error().message;
  std::vector<std::string> serials;
  for (const auto& c : *cams) serials.push_back(c.serial);
  EXPECT_EQ(serials, (std::vector<std::string>{"8271030", "1209230123", "4000123", "webcam1"}));
  EXPECT_EQ(fake.live_contexts(), 0) << "libusb_exit not called";
}

TEST_F(UsbDevices, NodesFoundThroughClassLinksWhenInterfacesHaveNoVideoDirectory) {
  sysfs.add("3-2", "77", {{"1.0", {6}}, {"1.1", {7}}}, /*with_interface_dirs=*/false);
  const std::uint8_t ports[] = {2};
  fake.add(0x2bc5, 0x0401, "Orbbec", "Astra", "77", 3, ports, 1, 4);
  auto all = list_usb_devices(sysfs.env());
  ASSERT_TRUE(all.has_value()) << all.error().message;
  ASSERT_EQ(all->size(), 1u);
  EXPECT_EQ((*all)[0].video_nodes, (std::vector<std::string>{"/dev/video6", "/dev/video7"}));
}

TEST_F(UsbDevices, RolesFollowSerialsAcrossNodeAndBusReordering) {
  int a = plug(0x1d27, 0x0601, "SERIAL-A", "1-1.2", {{"1.0", {0}}});
  int b = plug(0x1d27, 0x0601, "SERIAL-B", "1-1.3", {{"1.0", {1}}});
  auto left = locator({"left", "SERIAL-A", "", 0});
  auto right = locator({"right", "SERIAL-B", "", 0});
  ASSERT_TRUE(left && right);
  EXPECT_EQ(find(*left), "/dev/video0");
  EXPECT_EQ(find(*right), "/dev/video1");
  EXPECT_STREQ(left->describe(), "left: serial SERIAL-A (port 1-1.2)");

  // Next boot: the kernel probed B first (it now has video0) and lists it first on the bus.
  unplug(a, "1-1.2");
  unplug(b, "1-1.3");
  b = plug(0x1d27, 0x0601, "SERIAL-B", "1-1.3", {{"1.0", {0}}});
  a = plug(0x1d27, 0x0601, "SERIAL-A", "1-1.2", {{"1.0", {1}}});
  const int order[] = {b, a};
  ASSERT_EQ(fake.set_order(order, 2), 0);
  EXPECT_EQ(find(*left), "/dev/video1");
  EXPECT_EQ(find(*right), "/dev/video0");
}

TEST_F(UsbDevices, RolesFollowPortsWhenBoundByPort) {
  // Two cameras with the same serial (some Xtions ship so): only the port tells them apart.
  plug(0x1d27, 0x0600, "0", "1-1.2", {{"1.0", {3}}});
  plug(0x1d27, 0x0600, "0", "1-1.3", {{"1.0", {4}}});
  auto devices = list_usb_cameras(sysfs.env());
  ASSERT_TRUE(devices.has_value());
  const auto by_serial = check_bindings({{"left", "0", "", 0}}, *devices);
  ASSERT_FALSE(by_serial.has_value());
  EXPECT_TRUE(contains(by_serial.error().message, "carried by 2 attached devices (ports 1-1.2, 1-1.3)"));
  auto by_serial_loc = locator({"left", "0", "", 0});
  EXPECT_EQ(find(*by_serial_loc), "(absent)") << "an ambiguous serial must not pick one of the two";

  const std::vector<UsbBinding> by_port{{"left", "", "1-1.2", 0}, {"right", "", "1-1.3", 0}};
  EXPECT_TRUE(check_bindings(by_port, *devices).has_value());
  auto left = locator(by_port[0]);
  auto right = locator(by_port[1]);
  EXPECT_EQ(find(*left), "/dev/video3");
  EXPECT_EQ(find(*right), "/dev/video4");
  EXPECT_STREQ(left->describe(), "left: port 1-1.2 (0)");
}

TEST_F(UsbDevices, VanishedCameraIsReportedAndRebindsUnderItsNewNode) {
  const int top = plug(0x8086, 0x0b07, "8271030", "2-1", {{"1.0", {2, 3}}});
  plug(0x1d27, 0x0601, "XT1", "1-1.2", {{"1.0", {0}}});
  auto loc = locator({"top", "8271030", "", 1});
  EXPECT_EQ(find(*loc), "/dev/video3");

  unplug(top, "2-1");
  EXPECT_EQ(find(*loc), "(absent)");
  EXPECT_STREQ(loc->describe(), "top: serial 8271030 (absent)");
  auto devices = list_usb_cameras(sysfs.env());
  ASSERT_TRUE(devices.has_value());
  const std::vector<UsbBinding> bindings{{"top", "8271030", "", 1}, {"left", "XT1", "", 0}};
  EXPECT_TRUE(check_bindings(bindings, *devices).has_value()) << "an absent camera is not fatal at start";
  const auto where = match_bindings(bindings, *devices);
  EXPECT_FALSE(where[0].has_value());
  ASSERT_TRUE(where[1].has_value());
  EXPECT_EQ((*devices)[*where[1]].serial, "XT1");

  // Plugged back into another port; the kernel hands out new numbers.
  plug(0x8086, 0x0b07, "8271030", "2-2", {{"1.0", {7, 8}}});
  EXPECT_EQ(find(*loc), "/dev/video8");
  EXPECT_STREQ(loc->describe(), "top: serial 8271030 (port 2-2)");
}

TEST_F(UsbDevices, AttachedWithoutTheBoundNodeIsNotFound) {
  plug(0x8086, 0x0b07, "8271030", "2-1", {});  // USB arrival before the driver made its nodes
  auto loc = locator({"top", "8271030", "", 0});
  EXPECT_EQ(find(*loc), "(absent)");
}

TEST_F(UsbDevices, ResetReachesTheBoundDeviceOnly) {
  const int a = plug(0x1d27, 0x0601, "A", "1-1.2", {{"1.0", {0}}});
  const int b = plug(0x1d27, 0x0601, "B", "1-1.3", {{"1.0", {1}}});
  auto right = locator({"right", "B", "", 0});
  EXPECT_TRUE(right->reset());
  EXPECT_EQ(fake.reset_count(b), 1);
  EXPECT_EQ(fake.reset_count(a), 0);

  auto by_port = locator({"left", "", "1-1.2", 0});
  EXPECT_TRUE(by_port->reset());
  EXPECT_EQ(fake.reset_count(a), 1);

  fake.set_open_error(b, LIBUSB_ERROR_ACCESS);
  EXPECT_FALSE(right->reset()) << "a reset that could not open the device succeeded";
  EXPECT_EQ(fake.reset_count(b), 1);
  unplug(b, "1-1.3");
  EXPECT_FALSE(right->reset());
  EXPECT_EQ(fake.reset_count(b), 1);
}

TEST_F(UsbDevices, DuplicateBindingsRefusedNamingBothRoles) {
  const std::vector<UsbDeviceInfo> none;
  auto same_serial = check_bindings({{"left", "8271030", "", 0}, {"right", "8271030", "", 0}}, none);
  ASSERT_FALSE(same_serial.has_value());
  EXPECT_TRUE(contains(same_serial.error().message, "'left' and 'right' are both bound to serial 8271030"));

  auto same_port = check_bindings({{"left", "", "1-1.2", 0}, {"top", "", "1-1.2", 1}}, none);
  ASSERT_FALSE(same_port.has_value());
  EXPECT_TRUE(contains(same_port.error().message, "'left' and 'top' are both bound to port 1-1.2"));

  auto same_role = check_bindings({{"left", "A", "", 0}, {"left", "B", "", 0}}, none);
  ASSERT_FALSE(same_role.has_value());
  EXPECT_TRUE(contains(same_role.error().message, "camera role 'left' is bound twice"));

  // By serial and by port, the same attached camera.
  plug(0x1d27, 0x0601, "XT1", "1-1.2", {{"1.0", {0}}});
  auto devices = list_usb_cameras(sysfs.env());
  ASSERT_TRUE(devices.has_value());
  auto same_device = check_bindings({{"left", "XT1", "", 0}, {"right", "", "1-1.2", 0}}, *devices);
  ASSERT_FALSE(same_device.has_value());
  EXPECT_TRUE(contains(same_device.error().message, "'left' and 'right' name the same camera"));
  // The node index must exist on an attached camera.
  auto bad_node = check_bindings({{"left", "XT1", "", 2}}, *devices);
  ASSERT_FALSE(bad_node.has_value());
  EXPECT_TRUE(contains(bad_node.error().message, "usb_node 2 but the camera at port 1-1.2 has 1 video nodes"));
}

TEST_F(UsbDevices, BindingsValidatedWithClearErrors) {
  EXPECT_TRUE(contains(validate({"left", "", "", 0}).error().message, "neither usb_serial nor usb_port"));
  EXPECT_TRUE(contains(validate({"left", "S", "1-1", 0}).error().message, "both usb_serial and usb_port"));
  for (const char* bad : {"1-", "-1", "1.2", "1-1..2", "1-1.", "usb1", "1-a"})
    EXPECT_FALSE(validate({"left", "", bad, 0}).has_value()) << bad;
  for (const char* good : {"1-1", "2-1.4.3", "10-12"}) EXPECT_TRUE(validate({"left", "", good, 0}).has_value()) << good;
  EXPECT_TRUE(contains(validate({"", "S", "", 0}).error().message, "without a role"));
  auto create = UsbLocator::create({"top", "", "", 0}, sysfs.env());
  ASSERT_FALSE(create.has_value());
  EXPECT_TRUE(contains(create.error().message, "camera binding 'top'"));
}

TEST_F(UsbDevices, UnreadableStringsFallBackToSysfs) {
  // libusb's descriptor and sysfs are given different serials so the test sees which was read.
  sysfs.add("1-1.2", "SYSFS-SERIAL", {{"1.0", {0}}});
  const std::uint8_t ports[] = {1, 2};
  const int id = fake.add(0x1d27, 0x0601, "PrimeSense", "PrimeSense Device", "USB-SERIAL", 1, ports, 2, 5);
  auto open = list_usb_devices(sysfs.env());
  ASSERT_TRUE(open.has_value());
  EXPECT_EQ((*open)[0].serial, "USB-SERIAL");

  fake.set_open_error(id, LIBUSB_ERROR_ACCESS);
  auto denied = list_usb_devices(sysfs.env());
  ASSERT_TRUE(denied.has_value());
  ASSERT_EQ(denied->size(), 1u) << "a device that cannot be opened is still listed";
  EXPECT_EQ((*denied)[0].serial, "SYSFS-SERIAL");
  EXPECT_EQ((*denied)[0].product, "sysfs product");
  EXPECT_TRUE((*denied)[0].strings_from_sysfs);
  auto loc = locator({"left", "SYSFS-SERIAL", "", 0});
  EXPECT_EQ(find(*loc), "/dev/video0");
}

TEST_F(UsbDevices, HotplugMonitorCountsArrivalsAndDeparturesWithEvents) {
  const int left = plug(0x1d27, 0x0601, "XT1", "1-1.2", {{"1.0", {0}}});
  auto m = HotplugMonitor::create({{"left", "XT1", "", 0}, {"top", "8271030", "", 0}}, sysfs.env(), std::chrono::seconds(60));
  ASSERT_TRUE(m.has_value()) << m.error().message;
  HotplugMonitor& mon = **m;
  EXPECT_TRUE(mon.uses_hotplug_events());
  EXPECT_TRUE(mon.roles()[0].present);
  EXPECT_FALSE(mon.roles()[1].present);

  // No event, next scan a minute away: poll returns at its timeout with nothing changed.
  const auto t0 = std::chrono::steady_clock::now();
  EXPECT_EQ(mon.poll(std::chrono::milliseconds(50)), 0);
  EXPECT_LT(std::chrono::steady_clock::now() - t0, std::chrono::milliseconds(1000));

  unplug(left, "1-1.2");
  EXPECT_EQ(mon.poll(std::chrono::milliseconds(1000)), 1);
  EXPECT_FALSE(mon.roles()[0].present);
  EXPECT_EQ(mon.roles()[0].departures, 1u);
  plug(0x8086, 0x0b07, "8271030", "2-1", {{"1.0", {2}}});
  EXPECT_EQ(mon.poll(std::chrono::milliseconds(1000)), 1);
  EXPECT_TRUE(mon.roles()[1].present);
  EXPECT_EQ(mon.roles()[1].arrivals, 1u);
  EXPECT_EQ(mon.roles()[0].arrivals, 0u);
}

TEST_F(UsbDevices, HotplugMonitorRescansPeriodicallyWithoutEvents) {
  fake.set_hotplug_capable(0);
  const int left = plug(0x1d27, 0x0601, "XT1", "1-1.2", {{"1.0", {0}}});
  auto m = HotplugMonitor::create({{"left", "XT1", "", 0}}, sysfs.env(), std::chrono::milliseconds(20));
  ASSERT_TRUE(m.has_value()) << m.error().message;
  HotplugMonitor& mon = **m;
  EXPECT_FALSE(mon.uses_hotplug_events());
  unplug(left, "1-1.2");
  int changed = 0;
  for (int i = 0; i < 10 && changed == 0; ++i) changed = mon.poll(std::chrono::milliseconds(10));
  EXPECT_EQ(changed, 1);
  EXPECT_EQ(mon.roles()[0].departures, 1u);
  plug(0x1d27, 0x0601, "XT1", "1-1.3", {{"1.0", {5}}});
  changed = 0;
  for (int i = 0; i < 10 && changed == 0; ++i) changed = mon.poll(std::chrono::milliseconds(10));
  EXPECT_EQ(changed, 1);
  EXPECT_EQ(mon.roles()[0].arrivals, 1u);
}

}  // namespace
}  // namespace palvol
