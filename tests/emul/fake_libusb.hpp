// Control API of tests/emul/fake_libusb.cpp, a stand-in for libusb-1.0 at its call layer (loaded
// with LD_PRELOAD). Tests declare these through this header and look them up with dlsym, so a test
// binary run without the preload fails loudly instead of talking to the real bus.
//
// Without the API, FAKE_LIBUSB_DEVICES=FILE loads a device list at the first libusb_init, one
// device a line, fields separated by '|' ('#' starts a comment):
//   vid:pid|bus|ports|address|manufacturer|product|serial[|access]
//   8086:0b07|2|1.2|5|Intel(R) RealSense(TM)|Intel RealSense D435|8271030
// "ports" is the port chain ("1.2" for 2-1.2); a trailing "|access" makes libusb_open fail with
// LIBUSB_ERROR_ACCESS, as for a device the udev rule has not given to the user.
#pragma once

#include <cstdint>

extern "C" {
// Removes every device and zeroes the counters; hot-plug capability back to "yes".
void fake_libusb_clear(void);
// Attaches a device at the end of the bus order; returns its id (> 0). Empty strings: no descriptor.
int fake_libusb_add(std::uint16_t vendor_id, std::uint16_t product_id, const char* manufacturer, const char* product,
                    const char* serial, std::uint8_t bus, const std::uint8_t* ports, int n_ports, std::uint8_t address);
// Detaches a device (a hot-plug departure); 0, or -1 for an unknown id.
int fake_libusb_remove(int id);
// The bus order libusb_get_device_list reports: the attached devices in this order; -1 if an id is unknown.
int fake_libusb_set_order(const int* ids, int n);
// libusb_open of this device returns `error` (e.g. LIBUSB_ERROR_ACCESS); 0 to open again.
void fake_libusb_set_open_error(int id, int error);
// libusb_reset_device calls that reached this device.
int fake_libusb_reset_count(int id);
// Handles open now (libusb_open minus libusb_close) and contexts alive (init minus exit).
int fake_libusb_open_handles(void);
int fake_libusb_live_contexts(void);
// What libusb_has_capability(LIBUSB_CAP_HAS_HOTPLUG) answers.
void fake_libusb_set_hotplug_capable(int capable);
}
