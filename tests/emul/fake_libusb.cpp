// A USB bus at libusb-1.0's call layer, for tests: the libusb_* functions palvol_usb calls,
// answering from a device list the test controls (fake_libusb.hpp). Loaded with LD_PRELOAD, it
// takes precedence over the real libusb, so hal/usb's own code runs unchanged against it.
// Signatures are libusb.h's (included, so a mismatch does not compile).
#include "fake_libusb.hpp"

#include <libusb.h>

#include <algorithm>
#include <chrono>
#include <condition_variable>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <deque>
#include <fstream>
#include <memory>
#include <mutex>
#include <sstream>
#include <string>
#include <vector>

struct libusb_context {
  int unused = 0;
};

struct libusb_device {
  int id = 0;
  std::uint16_t vendor_id = 0, product_id = 0;
  std::string manufacturer, product, serial;
  std::uint8_t bus = 0, address = 0;
  std::vector<std::uint8_t> ports;
  int open_error = 0;
  int resets = 0;
  bool attached = true;
};

struct libusb_device_handle {
  libusb_device* dev = nullptr;
};

namespace {

struct HotplugCallback {
  libusb_context* ctx;
  int handle;
  int events;
  libusb_hotplug_callback_fn fn;
  void* user;
};

struct PendingEvent {
  libusb_device* dev;
  libusb_hotplug_event event;
};

struct Bus {
  std::mutex mutex;
  std::condition_variable event_posted;
  std::deque<std::unique_ptr<libusb_device>> all;  // never freed before clear(): lists may still point at them
  std::vector<libusb_device*> order;               // attached, in bus order
  std::vector<HotplugCallback> callbacks;
  std::deque<PendingEvent> pending;
  int next_id = 1, next_handle = 1;
  int open_handles = 0, live_contexts = 0;
  bool hotplug_capable = true;
  bool file_loaded = false;
};

Bus& bus() {
  static Bus b;
  return b;
}

libusb_device* find_locked(Bus& b, int id) {
  for (auto& d : b.all)
    if (d->id == id) return d.get();
  return nullptr;
}

int add_locked(Bus& b, std::uint16_t vid, std::uint16_t pid, const char* m, const char* p, const char* s, std::uint8_t bus_number,
               const std::uint8_t* ports, int n_ports, std::uint8_t address) {
  auto d = std::make_unique<libusb_device>();
  d->id = b.next_id++;
  d->vendor_id = vid;
  d->product_id = pid;
  d->manufacturer = m ? m : "";
  d->product = p ? p : "";
  d->serial = s ? s : "";
  d->bus = bus_number;
  d->address = address;
  d->ports.assign(ports, ports + std::max(n_ports, 0));
  b.order.push_back(d.get());
  b.pending.push_back({d.get(), LIBUSB_HOTPLUG_EVENT_DEVICE_ARRIVED});
  b.all.push_back(std::move(d));
  b.event_posted.notify_all();
  return b.all.back()->id;
}

std::vector<std::string> split(const std::string& line, char sep) {
  std::vector<std::string> out;
  std::string field;
  std::istringstream in(line);
  while (std::getline(in, field, sep)) out.push_back(field);
  if (!line.empty() && line.back() == sep) out.emplace_back();
  return out;
}

// FAKE_LIBUSB_DEVICES: the device list for a process that cannot call the control API (the palvol tool).
void load_file_locked(Bus& b) {
  if (b.file_loaded) return;
  b.file_loaded = true;
  const char* path = std::getenv("FAKE_LIBUSB_DEVICES");
  if (!path || !*path) return;
  std::ifstream in(path);
  if (!in) {
    std::fprintf(stderr, "fake_libusb: cannot read FAKE_LIBUSB_DEVICES=%s\n", path);
    std::abort();
  }
  std::string line;
  int line_no = 0;
  while (std::getline(in, line)) {
    ++line_no;
    if (line.empty() || line[0] == '#') continue;
    const auto f = split(line, '|');
    unsigned vid = 0, pid = 0;
    if (f.size() < 7 || std::sscanf(f[0].c_str(), "%x:%x", &vid, &pid) != 2) {
      std::fprintf(stderr, "fake_libusb: %s:%d: expected vid:pid|bus|ports|address|manufacturer|product|serial[|access]\n", path,
                   line_no);
      std::abort();
    }
    std::vector<std::uint8_t> ports;
    for (const auto& p : split(f[2], '.')) ports.push_back(static_cast<std::uint8_t>(std::atoi(p.c_str())));
    const int id = add_locked(b, static_cast<std::uint16_t>(vid), static_cast<std::uint16_t>(pid), f[4].c_str(), f[5].c_str(),
                              f[6].c_str(), static_cast<std::uint8_t>(std::atoi(f[1].c_str())), ports.data(),
                              static_cast<int>(ports.size()), static_cast<std::uint8_t>(std::atoi(f[3].c_str())));
    if (f.size() > 7 && f[7] == "access") find_locked(b, id)->open_error = LIBUSB_ERROR_ACCESS;
  }
  b.pending.clear();  // the initial list is not a hot-plug event
}

}  // namespace

// --- control API ---------------------------------------------------------------------------------

extern "C" {

void fake_libusb_clear(void) {
  Bus& b = bus();
  std::lock_guard lock(b.mutex);
  b.all.clear();
  b.order.clear();
  b.pending.clear();
  b.open_handles = 0;
  b.hotplug_capable = true;
  b.file_loaded = true;  // the test drives the list, not a file
}

int fake_libusb_add(std::uint16_t vendor_id, std::uint16_t product_id, const char* manufacturer, const char* product,
                    const char* serial, std::uint8_t bus_number, const std::uint8_t* ports, int n_ports, std::uint8_t address) {
  Bus& b = bus();
  std::lock_guard lock(b.mutex);
  b.file_loaded = true;
  return add_locked(b, vendor_id, product_id, manufacturer, product, serial, bus_number, ports, n_ports, address);
}

int fake_libusb_remove(int id) {
  Bus& b = bus();
  std::lock_guard lock(b.mutex);
  libusb_device* d = find_locked(b, id);
  if (!d || !d->attached) return -1;
  d->attached = false;
  std::erase(b.order, d);
  b.pending.push_back({d, LIBUSB_HOTPLUG_EVENT_DEVICE_LEFT});
  b.event_posted.notify_all();
  return 0;
}

int fake_libusb_set_order(const int* ids, int n) {
  Bus& b = bus();
  std::lock_guard lock(b.mutex);
  std::vector<libusb_device*> order;
  for (int i = 0; i < n; ++i) {
    libusb_device* d = find_locked(b, ids[i]);
    if (!d || !d->attached) return -1;
    order.push_back(d);
  }
  b.order = std::move(order);
  return 0;
}

void fake_libusb_set_open_error(int id, int error) {
  Bus& b = bus();
  std::lock_guard lock(b.mutex);
  if (libusb_device* d = find_locked(b, id)) d->open_error = error;
}

int fake_libusb_reset_count(int id) {
  Bus& b = bus();
  std::lock_guard lock(b.mutex);
  libusb_device* d = find_locked(b, id);
  return d ? d->resets : -1;
}

int fake_libusb_open_handles(void) {
  Bus& b = bus();
  std::lock_guard lock(b.mutex);
  return b.open_handles;
}

int fake_libusb_live_contexts(void) {
  Bus& b = bus();
  std::lock_guard lock(b.mutex);
  return b.live_contexts;
}

void fake_libusb_set_hotplug_capable(int capable) {
  Bus& b = bus();
  std::lock_guard lock(b.mutex);
  b.hotplug_capable = capable != 0;
}

// --- libusb-1.0 ----------------------------------------------------------------------------------

int LIBUSB_CALL libusb_init(libusb_context** ctx) {
  Bus& b = bus();
  std::lock_guard lock(b.mutex);
  load_file_locked(b);
  ++b.live_contexts;
  auto* c = new libusb_context;
  if (ctx) *ctx = c;
  return 0;
}

void LIBUSB_CALL libusb_exit(libusb_context* ctx) {
  Bus& b = bus();
  std::lock_guard lock(b.mutex);
  --b.live_contexts;
  std::erase_if(b.callbacks, [ctx](const HotplugCallback& c) { return c.ctx == ctx; });
  delete ctx;
}

const char* LIBUSB_CALL libusb_error_name(int code) {
  switch (code) {
    case LIBUSB_SUCCESS: return "LIBUSB_SUCCESS";
    case LIBUSB_ERROR_IO: return "LIBUSB_ERROR_IO";
    case LIBUSB_ERROR_INVALID_PARAM: return "LIBUSB_ERROR_INVALID_PARAM";
    case LIBUSB_ERROR_ACCESS: return "LIBUSB_ERROR_ACCESS";
    case LIBUSB_ERROR_NO_DEVICE: return "LIBUSB_ERROR_NO_DEVICE";
    case LIBUSB_ERROR_NOT_FOUND: return "LIBUSB_ERROR_NOT_FOUND";
    case LIBUSB_ERROR_BUSY: return "LIBUSB_ERROR_BUSY";
    case LIBUSB_ERROR_TIMEOUT: return "LIBUSB_ERROR_TIMEOUT";
    case LIBUSB_ERROR_INTERRUPTED: return "LIBUSB_ERROR_INTERRUPTED";
    case LIBUSB_ERROR_NOT_SUPPORTED: return "LIBUSB_ERROR_NOT_SUPPORTED";
    default: return "LIBUSB_ERROR_OTHER";
  }
}

int LIBUSB_CALL libusb_has_capability(uint32_t capability) {
  Bus& b = bus();
  std::lock_guard lock(b.mutex);
  return capability == LIBUSB_CAP_HAS_HOTPLUG ? (b.hotplug_capable ? 1 : 0) : 0;
}

ssize_t LIBUSB_CALL libusb_get_device_list(libusb_context*, libusb_device*** list) {
  Bus& b = bus();
  std::lock_guard lock(b.mutex);
  auto** out = static_cast<libusb_device**>(std::calloc(b.order.size() + 1, sizeof(libusb_device*)));
  if (!out) return LIBUSB_ERROR_NO_MEM;
  std::copy(b.order.begin(), b.order.end(), out);
  *list = out;
  return static_cast<ssize_t>(b.order.size());
}

void LIBUSB_CALL libusb_free_device_list(libusb_device** list, int) { std::free(list); }
libusb_device* LIBUSB_CALL libusb_ref_device(libusb_device* dev) { return dev; }
void LIBUSB_CALL libusb_unref_device(libusb_device*) {}

int LIBUSB_CALL libusb_get_device_descriptor(libusb_device* dev, struct libusb_device_descriptor* desc) {
  std::memset(desc, 0, sizeof *desc);
  desc->bLength = LIBUSB_DT_DEVICE_SIZE;
  desc->bDescriptorType = LIBUSB_DT_DEVICE;
  desc->bcdUSB = 0x0300;
  desc->idVendor = dev->vendor_id;
  desc->idProduct = dev->product_id;
  desc->iManufacturer = dev->manufacturer.empty() ? 0 : 1;
  desc->iProduct = dev->product.empty() ? 0 : 2;
  desc->iSerialNumber = dev->serial.empty() ? 0 : 3;
  desc->bNumConfigurations = 1;
  return 0;
}

uint8_t LIBUSB_CALL libusb_get_bus_number(libusb_device* dev) { return dev->bus; }
uint8_t LIBUSB_CALL libusb_get_device_address(libusb_device* dev) { return dev->address; }

int LIBUSB_CALL libusb_get_port_numbers(libusb_device* dev, uint8_t* port_numbers, int port_numbers_len) {
  if (static_cast<int>(dev->ports.size()) > port_numbers_len) return LIBUSB_ERROR_OVERFLOW;
  std::copy(dev->ports.begin(), dev->ports.end(), port_numbers);
  return static_cast<int>(dev->ports.size());
}

int LIBUSB_CALL libusb_open(libusb_device* dev, libusb_device_handle** handle) {
  Bus& b = bus();
  std::lock_guard lock(b.mutex);
  if (!dev->attached) return LIBUSB_ERROR_NO_DEVICE;
  if (dev->open_error) return dev->open_error;
  *handle = new libusb_device_handle{dev};
  ++b.open_handles;
  return 0;
}

void LIBUSB_CALL libusb_close(libusb_device_handle* handle) {
  if (!handle) return;
  Bus& b = bus();
  std::lock_guard lock(b.mutex);
  --b.open_handles;
  delete handle;
}

int LIBUSB_CALL libusb_get_string_descriptor_ascii(libusb_device_handle* handle, uint8_t index, unsigned char* data, int length) {
  const libusb_device* d = handle->dev;
  const std::string* s = index == 1 ? &d->manufacturer : index == 2 ? &d->product : index == 3 ? &d->serial : nullptr;
  if (!s || s->empty() || length <= 0) return LIBUSB_ERROR_INVALID_PARAM;
  const int n = std::min(static_cast<int>(s->size()), length - 1);
  std::memcpy(data, s->data(), static_cast<std::size_t>(n));
  data[n] = 0;
  return n;
}

int LIBUSB_CALL libusb_reset_device(libusb_device_handle* handle) {
  Bus& b = bus();
  std::lock_guard lock(b.mutex);
  if (!handle->dev->attached) return LIBUSB_ERROR_NO_DEVICE;
  ++handle->dev->resets;
  return 0;
}

int LIBUSB_CALL libusb_hotplug_register_callback(libusb_context* ctx, int events, int, int, int, int,
                                                 libusb_hotplug_callback_fn cb_fn, void* user_data,
                                                 libusb_hotplug_callback_handle* callback_handle) {
  Bus& b = bus();
  std::lock_guard lock(b.mutex);
  if (!b.hotplug_capable) return LIBUSB_ERROR_NOT_SUPPORTED;
  const int h = b.next_handle++;
  b.callbacks.push_back({ctx, h, events, cb_fn, user_data});
  if (callback_handle) *callback_handle = h;
  return 0;
}

void LIBUSB_CALL libusb_hotplug_deregister_callback(libusb_context*, libusb_hotplug_callback_handle handle) {
  Bus& b = bus();
  std::lock_guard lock(b.mutex);
  std::erase_if(b.callbacks, [handle](const HotplugCallback& c) { return c.handle == handle; });
}

// Waits up to `tv` for a hot-plug event, then delivers the pending ones, outside the lock (a
// callback may call back into libusb), as libusb does from its event thread.
int LIBUSB_CALL libusb_handle_events_timeout_completed(libusb_context* ctx, struct timeval* tv, int*) {
  Bus& b = bus();
  std::vector<std::pair<HotplugCallback, PendingEvent>> deliver;
  {
    std::unique_lock lock(b.mutex);
    const auto timeout =
        tv ? std::chrono::seconds(tv->tv_sec) + std::chrono::microseconds(tv->tv_usec) : std::chrono::microseconds(0);
    b.event_posted.wait_for(lock, timeout, [&] { return !b.pending.empty(); });
    for (const auto& e : b.pending)
      for (const auto& c : b.callbacks)
        if (c.ctx == ctx && (c.events & e.event)) deliver.emplace_back(c, e);
    // Each context sees an event once; a second context would have needed its own queue, which
    // no test uses.
    b.pending.clear();
  }
  for (auto& [c, e] : deliver) c.fn(ctx, e.dev, e.event, c.user);
  return 0;
}

}  // extern "C"
