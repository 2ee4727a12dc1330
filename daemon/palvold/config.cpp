#include "config.hpp"

#include "journal.hpp"

#include "palvol/base/numeric.hpp"
#include "palvol/platform/config_reader.hpp"

#include <arpa/inet.h>

#include <algorithm>
#include <climits>
#include <cstdio>
#include <system_error>

namespace palvol::daemon {

namespace {

// The one table per enum that spells its values (docs/config.md).
constexpr std::array<Named<CameraBackend>, 3> kCameraBackends{
    {{"sim", CameraBackend::Sim}, {"devices", CameraBackend::Devices}, {"replay", CameraBackend::Replay}}};
constexpr std::array<Named<CameraDriver>, 2> kCameraDrivers{{{"v4l2", CameraDriver::V4l2}, {"openni2", CameraDriver::OpenNi2}}};
constexpr std::array<Named<TriggerBackend>, 3> kTriggerBackends{
    {{"none", TriggerBackend::None}, {"gpiod", TriggerBackend::Gpiod}, {"sim", TriggerBackend::Sim}}};

template <typename E, std::size_t N>
const char* spelled(const std::array<Named<E>, N>& names, E v) {
  for (const auto& n : names)
    if (n.value == v) return n.name.data();
  return "?";
}

// The path in field `key` of `t` (Required, or Optional: absent, empty), relative to the
// configuration file's directory `base` (an empty base: as written). Refused: a NUL (the OS would
// read a shorter path than the file says), over PATH_MAX bytes, a name over NAME_MAX.
enum class Need : std::uint8_t { Required, Optional };
Result<std::filesystem::path> path_field(const ConfigNode& t, std::string_view key, const std::filesystem::path& base,
                                         Need need) {
  Result<std::string> text = need == Need::Required ? t.string(key) : t.string_or(key, "");
  if (!text) return std::unexpected(text.error());
  const std::string& p = *text;
  if (p.empty()) return std::filesystem::path{};
  if (p.find('\0') != std::string::npos) return fail(t.where(key) + "expected a path, got one with a NUL character");
  const std::filesystem::path path = std::filesystem::path(p).is_absolute() ? std::filesystem::path(p) : base / p;
  if (path.native().size() >= PATH_MAX)
    return fail(t.where(key) + "expected a path of at most " + std::to_string(PATH_MAX - 1) + " bytes, got " +
                std::to_string(path.native().size()));
  for (const auto& part : path)
    if (part.native().size() > NAME_MAX)
      return fail(t.where(key) + "expected names of at most " + std::to_string(NAME_MAX) + " bytes, got one of " +
                  std::to_string(part.native().size()));
  return path;
}

// The file system's answers without exceptions: a path it cannot look at is neither.
bool is_file(const std::filesystem::path& p) {
  std::error_code ec;
  return std::filesystem::is_regular_file(p, ec);
}
bool is_dir(const std::filesystem::path& p) {
  std::error_code ec;
  return std::filesystem::is_directory(p, ec);
}

// [[camera.device]]: each names its role, driver and where the device is.
Result<> read_devices(const ConfigNode& t, std::vector<DeviceSettings>& out) {
  if (!t.has("device")) return fail(t.where("device") + "expected [[camera.device]] tables, one per camera of the arch file");
  PALVOL_TRY(tables, t.tables("device"));
  out.clear();
  for (std::size_t i = 0; i < tables.size(); ++i) {
    const ConfigNode& d = tables[i];
    PALVOL_CHECK(d.reject_unknown({"role", "driver", "usb_serial", "usb_port", "usb_node", "node", "openni_uri", "formats", "fps",
                                   "buffers", "depth_units_mm"}));
    DeviceSettings dev;
    PALVOL_TRY(role, d.string("role"));
    dev.role = role;
    for (const DeviceSettings& other : out)
      if (other.role == role) return fail(d.where("role") + "expected each role once, \"" + role + "\" is bound twice");
    PALVOL_TRY(driver, d.choice_or("driver", CameraDriver::V4l2, kCameraDrivers));
    dev.driver = driver;
    PALVOL_TRY(node, d.string_or("node", ""));
    dev.node = node;
    PALVOL_TRY(uri, d.string_or("openni_uri", ""));
    dev.openni_uri = uri;
    const bool usb = d.has("usb_serial") || d.has("usb_port");
    if (driver == CameraDriver::V4l2 && usb == !node.empty())
      return fail(d.where("node") + "expected exactly one of usb_serial, usb_port (a real arch) or node (a bench set-up)");
    if (driver == CameraDriver::OpenNi2 && !node.empty())
      return fail(d.where("node") + "expected usb_serial or openni_uri for an openni2 camera, not a video node");
    dev.usb.role = role;
    if (usb) {
      PALVOL_TRY(serial, d.string_or("usb_serial", ""));
      PALVOL_TRY(port, d.string_or("usb_port", ""));
      PALVOL_TRY(index, d.integer_or("usb_node", 0, 0, 63));
      dev.usb.serial = serial;
      dev.usb.port_path = port;
      dev.usb.node_index = static_cast<int>(index);
      // hal/usb's rules, the ones `palvol devices --config` applies.
      if (auto v = validate(dev.usb); !v) return fail(d.where(serial.empty() ? "usb_port" : "usb_serial") + v.error().message);
    } else if (d.has("usb_node")) {
      return fail(d.where("usb_node") + "only with usb_serial or usb_port");
    }
    if (d.has("formats")) {
      // ConfigNode reads no string arrays; a comma-separated string keeps to its checked getters.
      PALVOL_TRY(list, d.string("formats"));
      dev.formats.clear();
      std::size_t start = 0;
      while (start <= list.size()) {
        std::size_t comma = list.find(',', start);
        if (comma == std::string::npos) comma = list.size();
        std::string f = list.substr(start, comma - start);
        f.erase(0, f.find_first_not_of(' '));
        f.erase(f.find_last_not_of(' ') + 1);
        if (f != "Z16" && f != "Y16")
          return fail(d.where("formats") + "expected Z16 and/or Y16, comma-separated, got \"" + f + "\"");
        dev.formats.push_back(f);
        start = comma + 1;
      }
    }
    PALVOL_TRY(fps, d.integer_or("fps", 30, 1, 120));
    dev.fps = static_cast<int>(fps);
    PALVOL_TRY(buffers, d.integer_or("buffers", 4, 2, 8));
    dev.buffers = static_cast<int>(buffers);
    PALVOL_TRY(units, d.number_or("depth_units_mm", 1.0, 0.01, 100.0));
    dev.depth_units_mm = units;
    out.push_back(std::move(dev));
  }
  return {};
}

Result<> read_camera(const ConfigNode& root, const std::filesystem::path& base, CameraSettings& c) {
  PALVOL_TRY(t, root.table("camera"));
  PALVOL_CHECK(t.reject_unknown({"backend", "arch_file", "scenes_dir", "scenes", "pass_interval_s", "seed", "sensor_effects",
                                 "device", "replay_dir", "replay_fps", "replay_loop"}));
  PALVOL_TRY(backend, t.choice("backend", kCameraBackends));
  c.backend = backend;
  PALVOL_TRY(arch_path, path_field(t, "arch_file", base, Need::Optional));
  c.arch_file = arch_path;
  if (!c.arch_file.empty() && !is_file(c.arch_file))
    return fail(t.where("arch_file") + "expected an existing arch file (docs/arch-format.md), got \"" + c.arch_file.string() +
                "\"");
  auto only_for = [&](std::initializer_list<std::string_view> keys, CameraBackend which) -> Result<> {
    for (std::string_view k : keys)
      if (t.has(k))
        return fail(t.where(k) + "only for backend = \"" + backend_name(which) + "\", this is \"" + backend_name(backend) + "\"");
    return {};
  };
  if (backend == CameraBackend::Devices) {
    if (c.arch_file.empty()) return fail(t.where("arch_file") + "expected the arch file: the cameras' names and intrinsics");
    PALVOL_CHECK(only_for({"scenes_dir", "scenes", "seed", "sensor_effects"}, CameraBackend::Sim));
    PALVOL_CHECK(only_for({"replay_dir", "replay_fps", "replay_loop"}, CameraBackend::Replay));
    PALVOL_CHECK(read_devices(t, c.devices));
  }
  if (backend == CameraBackend::Replay) {
    PALVOL_CHECK(only_for({"scenes_dir", "scenes", "seed", "sensor_effects"}, CameraBackend::Sim));
    PALVOL_CHECK(only_for({"device"}, CameraBackend::Devices));
    PALVOL_TRY(dir_path, path_field(t, "replay_dir", base, Need::Required));
    c.replay_dir = dir_path;
    if (!is_dir(c.replay_dir))
      return fail(t.where("replay_dir") + "expected a capture directory or a directory of captures, got \"" +
                  c.replay_dir.string() + "\"");
    PALVOL_TRY(fps, t.number_or("replay_fps", 30.0, 0.1, 120.0));
    c.replay_fps = fps;
    PALVOL_TRY(loop, t.boolean_or("replay_loop", true));
    c.replay_loop = loop;
  }
  if (backend != CameraBackend::Sim) {
    PALVOL_TRY(interval, t.number_or("pass_interval_s", 0.0, 0.0, 3600.0));
    if (interval > 0 && interval < 0.5)
      return fail(t.where("pass_interval_s") + "expected 0 (trigger only) or a number in [0.5, 3600], got " +
                  std::to_string(interval));
    c.pass_interval_s = interval;
    return {};
  }
  PALVOL_CHECK(only_for({"device"}, CameraBackend::Devices));
  PALVOL_CHECK(only_for({"replay_dir", "replay_fps", "replay_loop"}, CameraBackend::Replay));
  PALVOL_TRY(scenes_path, path_field(t, "scenes_dir", base, Need::Required));
  c.scenes_dir = scenes_path;
  if (!is_dir(c.scenes_dir))
    return fail(t.where("scenes_dir") + "expected an existing directory of scene files, got \"" + c.scenes_dir.string() + "\"");
  c.scenes.clear();
  if (t.has("scenes")) {
    // ConfigNode reads no string arrays; a comma-separated string keeps to its checked getters.
    PALVOL_TRY(list, t.string("scenes"));
    std::size_t start = 0;
    while (start <= list.size()) {
      std::size_t comma = list.find(',', start);
      if (comma == std::string::npos) comma = list.size();
      std::string name = list.substr(start, comma - start);
      name.erase(0, name.find_first_not_of(' '));
      name.erase(name.find_last_not_of(' ') + 1);
      if (name.empty() || name.find('\0') != std::string::npos || name.size() > NAME_MAX || !is_file(c.scenes_dir / name))
        return fail(t.where("scenes") + "expected comma-separated scene files in " + c.scenes_dir.string() + ", \"" + name +
                    "\" is not one");
      c.scenes.push_back(name);
      start = comma + 1;
    }
  }
  PALVOL_TRY(interval, t.number_or("pass_interval_s", 5.0, 0.0, 3600.0));
  if (interval > 0 && interval < 0.5)
    return fail(t.where("pass_interval_s") + "expected 0 (trigger only) or a number in [0.5, 3600], got " +
                std::to_string(interval));
  c.pass_interval_s = interval;
  PALVOL_TRY(seed, t.integer_or("seed", 1, 0, 1'000'000'000));
  c.seed = static_cast<std::uint64_t>(seed);
  PALVOL_TRY(effects, t.boolean_or("sensor_effects", true));
  c.sensor_effects = effects;
  return {};
}

Result<> read_capture(const ConfigNode& root, CaptureSettings& c) {
  auto t = root.optional_table("capture");
  if (!t) return {};
  PALVOL_CHECK(
      t->reject_unknown({"ring_frames", "window_ms", "max_wait_ms", "trigger_delay_ms", "stream_priority", "stream_cpu"}));
  PALVOL_TRY(ring, t->integer_or("ring_frames", c.ring_frames, 2, 64));
  c.ring_frames = static_cast<int>(ring);
  PALVOL_TRY(window, t->number_or("window_ms", c.window_ms, 1.0, 1000.0));
  c.window_ms = window;
  PALVOL_TRY(wait, t->number_or("max_wait_ms", c.max_wait_ms, 0.0, 2000.0));
  c.max_wait_ms = wait;
  PALVOL_TRY(delay, t->number_or("trigger_delay_ms", c.trigger_delay_ms, 0.0, 10000.0));
  c.trigger_delay_ms = delay;
  PALVOL_TRY(prio, t->integer_or("stream_priority", 0, 0, 99));
  c.stream_priority = static_cast<int>(prio);
  PALVOL_TRY(cpu, t->integer_or("stream_cpu", -1, -1, 1023));
  c.stream_cpu = static_cast<int>(cpu);
  return {};
}

Result<GpioLineSettings> read_line(const ConfigNode& t, const char* chip_key, const char* line_key, const char* low_key) {
  GpioLineSettings l;
  PALVOL_TRY(chip, t.string(chip_key));
  l.chip = chip;
  PALVOL_TRY(line, t.integer(line_key, 0, 1023));
  l.offset = static_cast<unsigned>(line);
  PALVOL_TRY(low, t.boolean_or(low_key, false));
  l.active_low = low;
  return l;
}

// The simulated arch comes with its own barrier, and only it has one of that kind.
Result<> read_trigger(const ConfigNode& root, CameraBackend camera, TriggerSettings& c) {
  const bool sim = camera == CameraBackend::Sim;
  c.backend = sim ? TriggerBackend::Sim : TriggerBackend::None;
  auto t = root.optional_table("trigger");
  if (!t) return {};
  PALVOL_CHECK(t->reject_unknown({"backend", "chip", "line", "active_low", "debounce_ms", "second_chip", "second_line",
                                  "second_active_low", "barrier_spacing_m", "second_timeout_ms", "output_chip", "output_line",
                                  "output_active_low", "output_pulse_ms"}));
  PALVOL_TRY(backend, t->choice_or("backend", c.backend, kTriggerBackends));
  c.backend = backend;
  if (sim != (backend == TriggerBackend::Sim))
    return fail(t->where("backend") + (sim ? "expected \"sim\" (or no [trigger] table): camera.backend = \"sim\" is reported by "
                                             "the simulated arch's own barrier"
                                           : "\"sim\" is the simulated arch's barrier: only with camera.backend = \"sim\""));
  if (backend != TriggerBackend::Gpiod) {
    for (const char* k :
         {"chip", "line", "active_low", "debounce_ms", "second_chip", "second_line", "second_active_low", "barrier_spacing_m",
          "second_timeout_ms", "output_chip", "output_line", "output_active_low", "output_pulse_ms"})
      if (t->has(k)) return fail(t->where(k) + "only for backend = \"gpiod\", this is \"" + backend_name(backend) + "\"");
    return {};
  }
  GpiodTriggerSettings& g = c.gpiod;
  PALVOL_TRY(barrier, read_line(*t, "chip", "line", "active_low"));
  g.barrier = barrier;
  PALVOL_TRY(debounce, t->number_or("debounce_ms", 5.0, 0.0, 1000.0));
  g.debounce = std::chrono::microseconds(static_cast<std::int64_t>(debounce * 1000.0));
  if (t->has("second_line")) {
    GpioLineSettings second;
    PALVOL_TRY(chip, t->string_or("second_chip", g.barrier.chip));
    second.chip = chip;
    PALVOL_TRY(line, t->integer("second_line", 0, 1023));
    second.offset = static_cast<unsigned>(line);
    PALVOL_TRY(low, t->boolean_or("second_active_low", g.barrier.active_low));
    second.active_low = low;
    g.second_barrier = second;
    PALVOL_TRY(spacing, t->number("barrier_spacing_m", 0.01, 10.0));
    g.barrier_spacing_m = spacing;
    PALVOL_TRY(timeout, t->number_or("second_timeout_ms", 2000.0, 10.0, 60000.0));
    g.second_barrier_timeout = std::chrono::milliseconds(static_cast<std::int64_t>(timeout));
  } else {
    for (const char* k : {"second_chip", "second_active_low", "barrier_spacing_m", "second_timeout_ms"})
      if (t->has(k)) return fail(t->where(k) + "only with second_line (the second barrier)");
  }
  if (t->has("output_line")) {
    GpioLineSettings out;
    PALVOL_TRY(chip, t->string_or("output_chip", g.barrier.chip));
    out.chip = chip;
    PALVOL_TRY(line, t->integer("output_line", 0, 1023));
    out.offset = static_cast<unsigned>(line);
    PALVOL_TRY(low, t->boolean_or("output_active_low", false));
    out.active_low = low;
    g.camera_output = out;
    PALVOL_TRY(pulse, t->number_or("output_pulse_ms", 1.0, 0.001, 100.0));
    g.output_pulse = std::chrono::microseconds(static_cast<std::int64_t>(pulse * 1000.0));
  } else {
    for (const char* k : {"output_chip", "output_active_low", "output_pulse_ms"})
      if (t->has(k)) return fail(t->where(k) + "only with output_line (the camera trigger output)");
  }
  return {};
}

Result<> read_realtime(const ConfigNode& root, RealtimeSettings& c) {
  auto t = root.optional_table("realtime");
  if (!t) return {};
  PALVOL_CHECK(t->reject_unknown({"lock_memory", "priority", "cpu"}));
  PALVOL_TRY(lock, t->boolean_or("lock_memory", false));
  c.lock_memory = lock;
  PALVOL_TRY(prio, t->integer_or("priority", 0, 0, 99));
  c.priority = static_cast<int>(prio);
  PALVOL_TRY(cpu, t->integer_or("cpu", -1, -1, 1023));
  c.cpu = static_cast<int>(cpu);
  return {};
}

Result<> read_cycle(const ConfigNode& root, CycleSettings& c) {
  auto t = root.optional_table("cycle");
  if (!t) return {};
  PALVOL_CHECK(t->reject_unknown(
      {"queue_depth", "methods", "reported_method", "compute_budget_s", "fault_retry_s", "drift_fault_after", "drift_check_s"}));
  PALVOL_TRY(depth, t->integer_or("queue_depth", 4, 1, 64));
  c.queue_depth = static_cast<int>(depth);
  PALVOL_TRY(methods, t->choice_or("methods", "all", {"all", "voxel", "planes", "heightmap"}));
  c.methods = methods == "all"      ? kAllMethods
              : methods == "voxel"  ? method_bit(VolumeMethod::Voxel)
              : methods == "planes" ? method_bit(VolumeMethod::Planes)
                                    : method_bit(VolumeMethod::HeightMap);
  PALVOL_TRY(reported, t->choice_or("reported_method", "heightmap", {"voxel", "planes", "heightmap"}));
  c.reported = reported == "voxel" ? VolumeMethod::Voxel : reported == "planes" ? VolumeMethod::Planes : VolumeMethod::HeightMap;
  if ((c.methods & method_bit(c.reported)) == 0)
    return fail(t->where("reported_method") + "expected a method that `methods` computes (" + methods + "), got \"" + reported +
                "\"");
  PALVOL_TRY(budget, t->number_or("compute_budget_s", 2.0, 0.01, 60.0));
  c.compute_budget_s = budget;
  PALVOL_TRY(retry, t->number_or("fault_retry_s", 1.0, 0.1, 60.0));
  c.fault_retry_s = retry;
  PALVOL_TRY(drift, t->integer_or("drift_fault_after", 3, 0, 1000));
  c.drift_fault_after = static_cast<int>(drift);
  PALVOL_TRY(check, t->number_or("drift_check_s", 60.0, 0.0, 3600.0));
  c.drift_check_s = check;
  return {};
}

// [[pipeline.pallet_type]]: the site's pallet types, most common first (docs/config.md). Absent:
// PipelineConfig's defaults.
Result<> read_pallet_types(const ConfigNode& t, PipelineConfig& p) {
  if (!t.has("pallet_type")) return {};
  PALVOL_TRY(types, t.tables("pallet_type"));
  if (types.empty() || types.size() > static_cast<std::size_t>(kMaxPalletTypes))
    return fail(t.where("pallet_type") + "expected 1 to " + std::to_string(kMaxPalletTypes) + " pallet types, got " +
                std::to_string(types.size()));
  for (std::size_t i = 0; i < types.size(); ++i) {
    const ConfigNode& n = types[i];
    PALVOL_CHECK(n.reject_unknown({"name", "length_m", "width_m", "height_m"}));
    PalletType& pt = p.pallet_types[i];
    PALVOL_TRY(name, n.string("name"));
    PALVOL_TRY(length, n.number("length_m", 0.2, 2.5));
    PALVOL_TRY(width, n.number("width_m", 0.2, 2.5));
    PALVOL_TRY(height, n.number("height_m", 0.001, 0.3));
    if (width > length)
      return fail(n.where("width_m") + "expected at most length_m (" + format_number(length) + "), got " + format_number(width));
    pt = PalletType{name, static_cast<float>(length), static_cast<float>(width), static_cast<float>(height)};
  }
  p.pallet_type_count = static_cast<int>(types.size());
  return {};
}

Result<> read_pipeline(const ConfigNode& root, PipelineConfig& p) {
  auto t = root.optional_table("pipeline");
  if (!t) return {};
  PALVOL_CHECK(
      t->reject_unknown({"ground_tolerance_m", "pallet_type", "overhang_allowance_m", "cluster_tolerance_m", "min_cluster_points",
                         "load_is_largest_cluster", "heightmap_cell_m", "pose_check", "drift_bound_mm"}));
  PALVOL_TRY(ground, t->number_or("ground_tolerance_m", p.ground_tolerance_m, 0.001, 0.1));
  PALVOL_TRY(allowance, t->number_or("overhang_allowance_m", p.overhang_allowance_m, 0.0, 0.5));
  PALVOL_TRY(cluster, t->number_or("cluster_tolerance_m", p.cluster_tolerance_m, 0.005, 0.1));
  PALVOL_TRY(min_points, t->integer_or("min_cluster_points", p.min_cluster_points, 10, 1'000'000));
  PALVOL_TRY(largest, t->boolean_or("load_is_largest_cluster", p.load_is_largest_cluster));
  PALVOL_TRY(cell, t->number_or("heightmap_cell_m", p.heightmap_cell_m, 0.002, 0.05));
  PALVOL_TRY(pose_check, t->boolean_or("pose_check", p.pose_check));
  PALVOL_TRY(bound, t->number_or("drift_bound_mm", p.drift_bound_mm, 1.0, 100.0));
  PALVOL_CHECK(read_pallet_types(*t, p));
  p.ground_tolerance_m = static_cast<float>(ground);
  p.overhang_allowance_m = static_cast<float>(allowance);
  p.cluster_tolerance_m = static_cast<float>(cluster);
  p.min_cluster_points = static_cast<int>(min_points);
  p.load_is_largest_cluster = largest;
  p.heightmap_cell_m = static_cast<float>(cell);
  p.pose_check = pose_check;
  p.drift_bound_mm = static_cast<float>(bound);
  return {};
}

Result<> read_journal(const ConfigNode& root, const std::filesystem::path& base, JournalSettings& j) {
  PALVOL_TRY(t, root.table("journal"));
  PALVOL_CHECK(t.reject_unknown({"path", "max_bytes", "keep_files"}));
  PALVOL_TRY(journal_path, path_field(t, "path", base, Need::Required));
  j.path = journal_path;
  const auto dir = j.path.parent_path();
  if (j.path.filename().empty() || !is_dir(dir.empty() ? "." : dir))
    return fail(t.where("path") + "expected a file in an existing directory, got \"" + j.path.string() + "\"");
  PALVOL_TRY(max_bytes, t.integer_or("max_bytes", j.max_bytes, 1024, std::int64_t{1} << 34));
  j.max_bytes = max_bytes;
  PALVOL_TRY(keep, t.integer_or("keep_files", j.keep_files, 1, 100));
  j.keep_files = static_cast<int>(keep);
  return {};
}

// "10.1.2.3" or "10.1.2.0/24", nothing else (inet_pton's dotted quad; a prefix of 0-32 digits
// only; the address's host bits must be 0).
bool parse_ipv4_net(const std::string& text, Ipv4Net& out) {
  const std::size_t slash = text.find('/');
  const std::string addr = text.substr(0, slash);
  in_addr a{};
  if (::inet_pton(AF_INET, addr.c_str(), &a) != 1) return false;
  unsigned bits = 32;
  if (slash != std::string::npos) {
    const std::string prefix = text.substr(slash + 1);
    if (prefix.empty() || prefix.size() > 2 || prefix.find_first_not_of("0123456789") != std::string::npos) return false;
    bits = static_cast<unsigned>(std::stoul(prefix));
    if (bits > 32) return false;
  }
  out.addr = ntohl(a.s_addr);
  out.mask = bits == 0 ? 0 : ~std::uint32_t{0} << (32 - bits);
  return (out.addr & ~out.mask) == 0;
}

// [modbus.tcp] write_allow: absent, everyone may write; a list (empty: nobody, a read-only
// server), only those addresses and networks.
Result<> read_write_allow(const ConfigNode& tcp, ModbusTcpSettings& s) {
  s.writes_restricted = tcp.has("write_allow");
  PALVOL_TRY(list, tcp.strings_or_none("write_allow", 64));
  s.write_allow.clear();
  for (const std::string& e : list) {
    Ipv4Net net;
    if (!parse_ipv4_net(e, net))
      return fail(tcp.where("write_allow") +
                  "expected IPv4 addresses or networks such as \"10.1.2.3\" or \"10.1.2.0/24\", got \"" + e + "\"");
    s.write_allow.push_back(net);
  }
  return {};
}

Result<> read_modbus(const ConfigNode& root, const std::filesystem::path& base, ModbusSettings& m) {
  PALVOL_TRY(t, root.table("modbus"));
  PALVOL_CHECK(t.reject_unknown({"unit_id", "byte_timeout_s", "request_timeout_s", "tcp", "rtu"}));
  PALVOL_TRY(unit, t.integer_or("unit_id", 1, 1, 247));
  m.unit_id = static_cast<int>(unit);
  PALVOL_TRY(byte_timeout, t.number_or("byte_timeout_s", 0.2, 0.01, 5.0));
  m.byte_timeout_s = byte_timeout;
  PALVOL_TRY(request_timeout, t.number_or("request_timeout_s", 0.5, 0.05, 10.0));
  m.request_timeout_s = request_timeout;
  m.tcp.enabled = false;
  if (auto tcp = t.optional_table("tcp")) {
    PALVOL_CHECK(tcp->reject_unknown({"enabled", "bind", "port", "max_clients", "port_file", "idle_timeout_s", "write_allow"}));
    PALVOL_TRY(enabled, tcp->boolean_or("enabled", true));
    m.tcp.enabled = enabled;
    PALVOL_TRY(bind, tcp->string_or("bind", "127.0.0.1"));
    // libmodbus listens on an IPv4 address; a host name would need a resolver at start-up.
    unsigned a = 0, b = 0, c = 0, d = 0;
    char tail = 0;
    if (std::sscanf(bind.c_str(), "%u.%u.%u.%u%c", &a, &b, &c, &d, &tail) != 4 || a > 255 || b > 255 || c > 255 || d > 255)
      return fail(tcp->where("bind") + "expected an IPv4 address such as \"0.0.0.0\" or \"127.0.0.1\", got \"" + bind + "\"");
    m.tcp.bind = bind;
    // 0 lets the kernel pick a free port (tests); port_file then tells the clients which.
    PALVOL_TRY(port, tcp->integer("port", 0, 65535));
    m.tcp.port = static_cast<int>(port);
    PALVOL_TRY(clients, tcp->integer_or("max_clients", 8, 1, 64));
    m.tcp.max_clients = static_cast<int>(clients);
    PALVOL_TRY(idle, tcp->number_or("idle_timeout_s", 60.0, 1.0, 86400.0));
    m.tcp.idle_timeout_s = idle;
    PALVOL_CHECK(read_write_allow(*tcp, m.tcp));
    PALVOL_TRY(port_path, path_field(*tcp, "port_file", base, Need::Optional));
    m.tcp.port_file = port_path;
  }
  m.rtu.enabled = false;
  if (auto rtu = t.optional_table("rtu")) {
    PALVOL_CHECK(rtu->reject_unknown({"enabled", "device", "baud", "parity", "stop_bits", "unit_id"}));
    PALVOL_TRY(enabled, rtu->boolean_or("enabled", true));
    m.rtu.enabled = enabled;
    // As written: /dev/... or a name the OS resolves.
    PALVOL_TRY(device_path, path_field(*rtu, "device", {}, Need::Required));
    m.rtu.device = device_path.string();
    PALVOL_TRY(baud, rtu->integer_or("baud", 19200, 1200, 921600));
    constexpr int kBauds[] = {1200, 2400, 4800, 9600, 19200, 38400, 57600, 115200, 230400, 460800, 921600};
    if (std::find(std::begin(kBauds), std::end(kBauds), baud) == std::end(kBauds))
      return fail(rtu->where("baud") +
                  "expected a standard rate (1200, 2400, 4800, 9600, 19200, 38400, 57600, 115200, 230400, 460800, 921600), got " +
                  std::to_string(baud));
    m.rtu.baud = static_cast<int>(baud);
    PALVOL_TRY(parity, rtu->choice_or("parity", "even", {"none", "even", "odd"}));
    m.rtu.parity = parity == "none" ? 'N' : parity == "even" ? 'E' : 'O';
    PALVOL_TRY(stop, rtu->integer_or("stop_bits", 1, 1, 2));
    m.rtu.stop_bits = static_cast<int>(stop);
    PALVOL_TRY(rtu_unit, rtu->integer_or("unit_id", m.unit_id, 1, 247));
    m.rtu.unit_id = static_cast<int>(rtu_unit);
  }
  if (!m.tcp.enabled && !m.rtu.enabled)
    return fail(t.where("") + "expected [modbus.tcp] or [modbus.rtu] enabled: the PLC has no other way to read results");
  return {};
}

}  // namespace

Result<DaemonConfig> load_config(const std::filesystem::path& path) {
  PALVOL_TRY(root, ConfigNode::parse_file(path));
  PALVOL_CHECK(root.reject_unknown({"log", "camera", "capture", "trigger", "realtime", "calibration", "cycle", "pipeline",
                                    "journal", "evidence", "modbus", "legal"}));
  DaemonConfig c;
  c.source = path;
  std::error_code ec;
  const auto base = std::filesystem::absolute(path, ec).parent_path();
  if (auto t = root.optional_table("log")) {
    PALVOL_CHECK(t->reject_unknown({"level"}));
    // The logger spells its levels (log_level_name); the file uses its names.
    std::array<Named<LogLevel>, 5> levels;
    std::size_t i = 0;
    for (const LogLevel l : {LogLevel::Error, LogLevel::Warning, LogLevel::Notice, LogLevel::Info, LogLevel::Debug})
      levels[i++] = {log_level_name(l), l};
    PALVOL_TRY(level, t->choice_or("level", c.log.level, levels));
    c.log.level = level;
  }
  PALVOL_CHECK(read_camera(root, base, c.camera));
  PALVOL_CHECK(read_capture(root, c.capture));
  PALVOL_CHECK(read_trigger(root, c.camera.backend, c.trigger));
  PALVOL_CHECK(read_realtime(root, c.realtime));
  PALVOL_TRY(cal, root.table("calibration"));
  PALVOL_CHECK(cal.reject_unknown({"file"}));
  // Not required to exist now: a missing calibration is a fault the daemon reports and waits out.
  PALVOL_TRY(cal_path, path_field(cal, "file", base, Need::Required));
  c.calibration.file = cal_path;
  PALVOL_CHECK(read_cycle(root, c.cycle));
  PALVOL_CHECK(read_pipeline(root, c.pipeline));
  PALVOL_CHECK(read_journal(root, base, c.journal));
  // A rotated file starts with a checkpoint and the unacknowledged results; it must hold them
  // and leave room for new records, or every append would rotate again.
  const std::int64_t least = static_cast<std::int64_t>(kJournalRecordSize) * (2 * c.cycle.queue_depth + 4);
  if (c.journal.max_bytes < least) {
    PALVOL_TRY(jt, root.table("journal"));
    return fail(jt.where("max_bytes") + "expected at least " + std::to_string(least) +
                " bytes (64-byte records, twice cycle.queue_depth " + std::to_string(c.cycle.queue_depth) + " plus 4), got " +
                std::to_string(c.journal.max_bytes));
  }
  if (auto ev = root.optional_table("evidence")) {
    PALVOL_CHECK(ev->reject_unknown({"dir", "keep"}));
    PALVOL_TRY(ev_path, path_field(*ev, "dir", base, Need::Required));
    c.evidence.dir = ev_path;
    const auto parent = c.evidence.dir.parent_path();
    if (!is_dir(c.evidence.dir) && !is_dir(parent.empty() ? "." : parent))
      return fail(ev->where("dir") + "expected a directory, or a new one inside an existing directory, got \"" +
                  c.evidence.dir.string() + "\"");
    PALVOL_TRY(keep, ev->integer_or("keep", 20, 1, 1000));
    c.evidence.keep = static_cast<int>(keep);
  }
  PALVOL_CHECK(read_modbus(root, base, c.modbus));
  PALVOL_TRY(legal, read_legal(root));
  c.legal = legal;
  return c;
}

const char* backend_name(CameraBackend b) { return spelled(kCameraBackends, b); }
const char* driver_name(CameraDriver d) { return spelled(kCameraDrivers, d); }
const char* backend_name(TriggerBackend b) { return spelled(kTriggerBackends, b); }

}  // namespace palvol::daemon
