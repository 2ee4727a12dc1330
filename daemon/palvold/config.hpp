// palvold's configuration (docs/config.md): read and validated completely at start-up and on
// SIGHUP, so the measuring cycle never meets a bad value. Errors name file, line, field and what
// was expected (ConfigNode).
#pragma once

#include "legal.hpp"
#include "palvol/base/result.hpp"
#include "palvol/hal/gpiod_trigger.hpp"
#include "palvol/hal/usb_devices.hpp"
#include "palvol/pipeline/pipeline.hpp"
#include "palvol/platform/log.hpp"

#include <cstdint>
#include <filesystem>
#include <string>
#include <vector>

namespace palvol::daemon {

// The backends, parsed once from their names here at the config boundary (config.cpp); the
// assembly (assembly.cpp) turns them into objects. No backend name is compared anywhere else.
enum class CameraBackend : std::uint8_t {
  Sim,      // "sim": the simulated arch (hal/sim)
  Devices,  // "devices": real cameras, one [[camera.device]] each
  Replay,   // "replay": recorded captures played back (hal/replay)
};
enum class CameraDriver : std::uint8_t {
  V4l2,     // "v4l2" (hal/v4l2)
  OpenNi2,  // "openni2" (hal/openni2)
};
enum class TriggerBackend : std::uint8_t {
  None,   // "none": the PLC's trigger command (and pass_interval_s) only
  Gpiod,  // "gpiod": a light barrier on a GPIO line (hal/gpiod)
  Sim,    // "sim": the simulated arch's barrier (the default, and the only one, with camera backend "sim")
};
// The names as the file spells them, for messages.
[[nodiscard]] const char* backend_name(CameraBackend b);
[[nodiscard]] const char* driver_name(CameraDriver d);
[[nodiscard]] const char* backend_name(TriggerBackend b);

// One physical camera of a real arch ([[camera.device]], backend = "devices").
struct DeviceSettings {
  std::string role;  // the camera of the arch file it is (its name: "left", "top", ...)
  CameraDriver driver = CameraDriver::V4l2;
  // Where it is: bound by USB serial or port path (hal/usb), or a fixed node for bench set-ups.
  UsbBinding usb;                                  // usb.serial / usb.port_path / usb.node_index; role copied
  std::string node;                                // v4l2: fixed /dev/videoN instead of the USB binding
  std::string openni_uri;                          // openni2: device URI; empty with usb.serial = the device of that serial
  std::vector<std::string> formats{"Z16", "Y16"};  // v4l2: accepted depth formats, in preference order
  int fps = 30;
  int buffers = 4;              // v4l2 mmap buffers
  double depth_units_mm = 1.0;  // v4l2 Y16: millimetres per count
};

struct CameraSettings {
  CameraBackend backend = CameraBackend::Sim;
  std::filesystem::path arch_file;      // sim: empty = the built-in paper arch; devices: required
  std::filesystem::path scenes_dir;     // sim: the pallets that pass
  std::vector<std::string> scenes;      // sim: file names in scenes_dir; empty = every *.json, sorted
  double pass_interval_s = 5.0;         // sim: a pallet every this many seconds; devices, replay: a
                                        // measurement every this many; 0 = only on a trigger
  std::uint64_t seed = 1;               // sim: noise seed of the first pass (then +1 per pass)
  bool sensor_effects = true;           // sim: all sensor effects, or none (noise-free geometry)
  std::vector<DeviceSettings> devices;  // devices: one per camera of the arch file
  std::filesystem::path replay_dir;     // replay: a capture directory or a directory of them
  double replay_fps = 30.0;             // replay: frame sets per second
  bool replay_loop = true;              // replay: start again after the last capture
};

// Continuous streaming and the choice of frames for a trigger (docs/hardware.md).
struct CaptureSettings {
  int ring_frames = 8;          // frames kept per camera
  double window_ms = 25;        // a camera's frame must lie within ± this of the trigger time
  double max_wait_ms = 50;      // wait at most this for frames just after the trigger
  double trigger_delay_ms = 0;  // the load is under the cameras this long after the barrier's edge
  int stream_priority = 0;      // SCHED_FIFO priority of the streaming threads; 0 = normal
  int stream_cpu = -1;          // their CPU; -1 = any
};

// The pallet-present signal: none (Modbus command / automatic passes only) or a light barrier.
struct TriggerSettings {
  TriggerBackend backend = TriggerBackend::None;
  GpiodTriggerSettings gpiod;
};

// Real-time hygiene of the measuring thread (docs/performance.md).
struct RealtimeSettings {
  bool lock_memory = false;  // mlockall(MCL_CURRENT | MCL_FUTURE) at start; fails loudly if refused
  int priority = 0;          // SCHED_FIFO priority of the main thread; 0 = normal
  int cpu = -1;              // its CPU; -1 = any
};

struct CalibrationSettings {
  std::filesystem::path file;  // must exist while measuring: missing -> fault "calibration missing"
};

struct CycleSettings {
  int queue_depth = 4;                              // unacknowledged results kept before new pallets are an overrun
  MethodMask methods = kAllMethods;                 // methods computed per pass
  VolumeMethod reported = VolumeMethod::HeightMap;  // method published on Modbus
  double compute_budget_s = 2.0;                    // a measurement slower than this is a fault (compute overrun)
  int drift_fault_after = 3;                        // results in a row with calibration-drift that are a fault; 0 = never
  double drift_check_s = 60.0;                      // the pose check between pallets this often; 0 = never
  double fault_retry_s = 1.0;                       // how often a fault's cause is checked again
};

struct JournalSettings {
  std::filesystem::path path;                // the journal file; rotated files get .1, .2, ...
  std::int64_t max_bytes = 4 * 1024 * 1024;  // rotate when the file would grow past this
  int keep_files = 3;                        // rotated files kept besides the current one
};

// An IPv4 address or network, host byte order: `addr` masked by `mask`.
struct Ipv4Net {
  std::uint32_t addr = 0, mask = 0xFFFFFFFFu;
  [[nodiscard]] bool contains(std::uint32_t ip) const { return (ip & mask) == addr; }
};

struct ModbusTcpSettings {
  bool enabled = true;
  std::string bind = "127.0.0.1";
  int port = 502;
  int max_clients = 8;
  double idle_timeout_s = 60.0;  // a client silent this long is disconnected
  // Who may write (command, acknowledgement): with writes_restricted, only these; reads stay open.
  bool writes_restricted = false;
  std::vector<Ipv4Net> write_allow;
  std::filesystem::path port_file;  // optional: the bound port is written here (for tests)
};

struct ModbusRtuSettings {
  bool enabled = false;
  std::string device;
  int baud = 19200;
  char parity = 'E';  // 'N', 'E', 'O' (Modbus default: even)
  int stop_bits = 1;
  int unit_id = 1;
};

struct ModbusSettings {
  int unit_id = 1;                 // the unit TCP answers (and 255, "no sub-unit"); RTU's default
  double byte_timeout_s = 0.2;     // RTU: a silence this long ends a request
  double request_timeout_s = 0.5;  // a request must be whole this long after its first byte (RTU: plus its time on the wire)
  ModbusTcpSettings tcp;
  ModbusRtuSettings rtu;
};

// Pictures of the last `keep` measurements (the `palvol measure --report` set), kept as evidence
// for a disputed result. Written after the result is published, never before.
struct EvidenceSettings {
  std::filesystem::path dir;  // empty: no pictures
  int keep = 20;
};

struct LogSettings {
  LogLevel level = LogLevel::Info;  // less severe lines are not written
};

struct DaemonConfig {
  std::filesystem::path source;  // the file it was read from
  LogSettings log;
  CameraSettings camera;
  CaptureSettings capture;
  TriggerSettings trigger;
  RealtimeSettings realtime;
  CalibrationSettings calibration;
  CycleSettings cycle;
  PipelineConfig pipeline;
  JournalSettings journal;
  EvidenceSettings evidence;
  ModbusSettings modbus;
  LegalSettings legal;  // [legal] (legal.hpp)
};

// Reads and validates `path`. Relative paths inside are relative to the file's directory.
[[nodiscard]] Result<DaemonConfig> load_config(const std::filesystem::path& path);

}  // namespace palvol::daemon
