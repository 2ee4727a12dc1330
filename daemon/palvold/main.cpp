// palvold: the appliance. Measures every pallet that passes the arch and hands the result to the
// PLC over Modbus TCP/RTU; every result is journaled before it is published (docs/config.md,
// docs/modbus.md). One thread: the measuring cycle advances between select() calls, so the
// registers a client reads are always one consistent state.
#include "config.hpp"
#include "cycle.hpp"
#include "journal.hpp"
#include "modbus_server.hpp"
#include "device_source.hpp"
#include "sim_source.hpp"

#include "palvol/hal/capture.hpp"

#include "palvol/hal/gpiod_trigger.hpp"
#include "palvol/platform/clock.hpp"
#include "palvol/platform/files.hpp"
#include "palvol/platform/realtime.hpp"
#include "palvol/platform/sd_notify.hpp"

#include <signal.h>
#include <sys/epoll.h>

#include <thread>
#include <sys/resource.h>
#include <sys/signalfd.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstring>
#include <memory>
#include <optional>
#include <string>
#include <vector>

namespace palvol::daemon {
namespace {

using Clock = Cycle::Clock;

void usage() {
  std::fputs(
      "usage: palvold --config FILE        run the appliance\n"
      "       palvold --check-config FILE  validate FILE (and the arch, scenes and pipeline it names) and exit\n",
      stderr);
}

CycleOptions cycle_options(const DaemonConfig& c) {
  CycleOptions o;
  o.queue_depth = c.cycle.queue_depth;
  o.methods = c.cycle.methods;
  o.reported = c.cycle.reported;
  o.compute_budget = std::chrono::nanoseconds(static_cast<std::int64_t>(c.cycle.compute_budget_s * 1e9));
  o.fault_retry = std::chrono::nanoseconds(static_cast<std::int64_t>(c.cycle.fault_retry_s * 1e9));
  o.pass_interval = std::chrono::nanoseconds(static_cast<std::int64_t>(c.camera.pass_interval_s * 1e9));
  return o;
}

PipelineConfig pipeline_config(const DaemonConfig& c, const Box3& working_volume) {
  PipelineConfig p = c.pipeline;
  p.working_volume = working_volume;  // the arch says where the load can be
  return p;
}

// Everything that a configuration needs, built and checked; --check-config stops here. The
// frames come from the simulated arch or from real (or replayed) cameras; nothing is opened yet.
struct Prepared {
  DaemonConfig config;
  std::unique_ptr<SimFrameSource> sim;
  std::unique_ptr<DeviceFrameSource> devices;
  Pipeline pipeline;
  std::string arch_name;
  [[nodiscard]] FrameSource& source() const {
    return sim ? static_cast<FrameSource&>(*sim) : static_cast<FrameSource&>(*devices);
  }
};

Result<Prepared> prepare(const std::filesystem::path& path) {
  PALVOL_TRY(config, load_config(path));
  std::unique_ptr<SimFrameSource> sim;
  std::unique_ptr<DeviceFrameSource> devices;
  ArchGeometry geometry;
  Box3 volume;
  std::string name;
  if (config.camera.backend == "sim") {
    PALVOL_TRY(source, SimFrameSource::create(config.camera, config.calibration));
    sim = std::make_unique<SimFrameSource>(std::move(source));
    geometry = sim->geometry();
    volume = sim->arch().working_volume;
    name = sim->arch().name;
  } else {
    PALVOL_TRY(source, DeviceFrameSource::create(config));
    devices = std::move(source);
    geometry = devices->geometry();
    volume = devices->working_volume();
    name = config.camera.backend == "replay" ? config.camera.replay_dir.string() : config.camera.arch_file.string();
  }
  PALVOL_TRY(pipeline, Pipeline::create(geometry, pipeline_config(config, volume)));
  return Prepared{std::move(config), std::move(sim), std::move(devices), std::move(pipeline), std::move(name)};
}

// SIGHUP: the file re-read and validated. On the simulated arch everything a start would build
// is built and thrown away; with real cameras only the file is read (opening devices or sizing a
// second pipeline would stall the loop and, with memory locked, lock all of it):
// `palvold --check-config` validates the rest before a restart.
Result<DaemonConfig> reload(const std::filesystem::path& path, const Prepared& running) {
  if (!running.sim) return load_config(path);
  PALVOL_TRY(fresh, prepare(path));
  return std::move(fresh.config);
}

std::uint16_t hi(std::uint32_t v) { return static_cast<std::uint16_t>(v >> 16); }
std::uint16_t lo(std::uint32_t v) { return static_cast<std::uint16_t>(v & 0xFFFFu); }

class CycleRegisters final : public RegisterHandler {
 public:
  explicit CycleRegisters(Cycle& c) : cycle_(c) {}
  std::uint16_t heartbeat = 0;

  void fill_input(std::span<std::uint16_t, reg::kInputCount> r) override {
    std::fill(r.begin(), r.end(), std::uint16_t{0});
    r[reg::kStatus] = cycle_.status_word();
    r[reg::kFaultCode] = static_cast<std::uint16_t>(cycle_.fault());
    r[reg::kHeartbeat] = heartbeat;
    r[reg::kState] = static_cast<std::uint16_t>(cycle_.state());
    r[reg::kQueued] = static_cast<std::uint16_t>(cycle_.queued());
    r[reg::kOverruns] = static_cast<std::uint16_t>(std::min<std::uint32_t>(cycle_.overruns(), 65535));
    r[reg::kLastAckedHi] = hi(cycle_.last_acked());
    r[reg::kLastAckedLo] = lo(cycle_.last_acked());
    if (const JournalRecord* p = cycle_.published()) {
      r[reg::kSequenceHi] = hi(p->sequence);
      r[reg::kSequenceLo] = lo(p->sequence);
      r[reg::kVolumeHi] = hi(p->volume_cm3);
      r[reg::kVolumeLo] = lo(p->volume_cm3);
      r[reg::kLength] = p->length_mm;
      r[reg::kWidth] = p->width_mm;
      r[reg::kHeight] = p->height_mm;
      r[reg::kValidity] = p->valid;
      r[reg::kReason] = static_cast<std::uint16_t>(p->reasons & 0xFFFFu);
      r[reg::kMethod] = p->method;
      r[reg::kComputeTime] = p->compute_time_100us;
      const auto secs = static_cast<std::uint32_t>(p->time_ns / 1'000'000'000);
      r[reg::kTimeHi] = hi(secs);
      r[reg::kTimeLo] = lo(secs);
      r[reg::kCalibrationHi] = hi(p->calibration_id);
      r[reg::kCalibrationLo] = lo(p->calibration_id);
    }
  }
  std::uint8_t command(std::uint16_t value) override {
    if (value == reg::kCommandTrigger) {
      cycle_.trigger();  // the software trigger: measured now, like a barrier's edge
      return 0;
    }
    if (value == reg::kCommandClearFault) {
      cycle_.clear_fault(Clock::now());
      return 0;
    }
    return kExIllegalValue;
  }
  std::uint8_t acknowledge(std::uint32_t sequence) override {
    return cycle_.ack(sequence) == AckResult::NotPublished ? kExIllegalValue : 0;
  }

 private:
  Cycle& cycle_;
};

int open_signalfd() {
  sigset_t set;
  sigemptyset(&set);
  sigaddset(&set, SIGTERM);
  sigaddset(&set, SIGINT);
  sigaddset(&set, SIGHUP);
  // Blocked and read from a descriptor: the loop's select() sees signals like any request, with
  // no async-signal-safety rules to keep and no race between a flag check and the wait.
  if (sigprocmask(SIG_BLOCK, &set, nullptr) != 0) return -1;
  return signalfd(-1, &set, SFD_CLOEXEC | SFD_NONBLOCK);
}

void log_result(const JournalRecord& r, const Prepared& p, const Measurement& m) {
  char reasons[256];
  if (p.devices) {
    const SyncResult& s = p.devices->last_sync();
    std::fprintf(stderr, "palvold: result seq=%u volume_cm3=%u L=%u W=%u H=%u valid=%d quality=%s compute_ms=%.1f skew_ms=%.1f\n",
                 r.sequence, r.volume_cm3, r.length_mm, r.width_mm, r.height_mm, r.valid, quality_text(m.reasons, reasons),
                 m.times.total_ms, static_cast<double>(s.skew_ns) * 1e-6);
    return;
  }
  const SimFrameSource& source = *p.sim;
  const Truth& t = source.last_scene().truth;
  std::fprintf(stderr,
               "palvold: result seq=%u scene=%s volume_cm3=%u L=%u W=%u H=%u valid=%d quality=%s compute_ms=%.1f "
               "truth_volume_cm3=%.0f truth_L=%.0f truth_W=%.0f truth_H=%.0f\n",
               r.sequence, source.last_scene_file().c_str(), r.volume_cm3, r.length_mm, r.width_mm, r.height_mm, r.valid,
               quality_text(m.reasons, reasons), m.times.total_ms, t.volume_m3 * 1e6, t.length_mm, t.width_mm, t.height_mm);
}

// The evidence of result `seq` in DIR/seq-NNNNNNNN: the frames it was measured from, as a capture
// (docs/capture-format.md), and the result as published, in result.json. `palvol measure DIR`
// measures it again and `palvol measure --report` draws its pictures on any workstation; the box
// keeps no drawing code (and no OpenCV). Only the newest `keep` stay. Runs after the result is
// published (it is evidence, not part of the result), allocates and takes ~0.1-0.3 s of PNG
// encoding; a failure is logged and changes nothing else.
void write_evidence(const EvidenceSettings& ev, const JournalRecord& r, const Prepared& p, const Measurement& m) {
  char name[32];
  std::snprintf(name, sizeof name, "seq-%08u", r.sequence);
  const Capture capture = p.devices ? p.devices->last_capture() : p.sim->last_capture();
  const std::filesystem::path dir = ev.dir / name;
  if (auto w = write_capture(capture, dir); !w) {
    std::fprintf(stderr, "palvold: evidence: %s\n", w.error().message.c_str());
    return;
  }
  char reasons[256];
  char json[1024];
  const int n = std::snprintf(
      json, sizeof json,
      "{\n  \"sequence\": %u,\n  \"volume_cm3\": %u,\n  \"length_mm\": %u,\n  \"width_mm\": %u,\n  \"height_mm\": %u,\n"
      "  \"valid\": %s,\n  \"quality\": \"%s\",\n  \"method\": \"%s\",\n  \"deck_height_m\": %.4f,\n"
      "  \"compute_ms\": %.2f,\n  \"calibration_id\": %u\n}\n",
      r.sequence, r.volume_cm3, r.length_mm, r.width_mm, r.height_mm, r.valid ? "true" : "false",
      quality_text(m.reasons, reasons), method_name(static_cast<VolumeMethod>(r.method)), static_cast<double>(m.deck_height_m),
      static_cast<double>(m.times.total_ms), r.calibration_id);
  if (auto w = write_file_atomic(dir / "result.json", std::string_view(json, static_cast<std::size_t>(std::max(0, n)))); !w) {
    std::fprintf(stderr, "palvold: evidence: %s\n", w.error().message.c_str());
    return;
  }
  std::error_code ec;
  std::vector<std::filesystem::path> dirs;
  for (const auto& e : std::filesystem::directory_iterator(ev.dir, ec))
    if (e.is_directory() && e.path().filename().string().rfind("seq-", 0) == 0) dirs.push_back(e.path());
  std::sort(dirs.begin(), dirs.end());  // zero-padded: name order is sequence order
  for (std::size_t i = 0; i + static_cast<std::size_t>(ev.keep) < dirs.size(); ++i) std::filesystem::remove_all(dirs[i], ec);
}

int run(const std::filesystem::path& config_path) {
  auto prepared = prepare(config_path);
  if (!prepared) {
    std::fprintf(stderr, "palvold: %s\n", prepared.error().message.c_str());
    return 2;
  }
  Prepared& p = *prepared;
  DaemonConfig& config = p.config;
  FrameSource& source = p.source();
  Pipeline& pipeline = p.pipeline;

  auto scan = scan_journal(config.journal.path);
  if (!scan) {
    std::fprintf(stderr, "palvold: %s\n", scan.error().message.c_str());
    return 1;
  }
  for (const auto& issue : scan->issues)
    std::fprintf(stderr, "palvold: journal %s: offset %llu: %s\n", config.journal.path.c_str(),
                 static_cast<unsigned long long>(issue.offset), issue.what.c_str());
  JournalState restored = replay(*scan);
  auto journal = Journal::open(config.journal.path, config.journal.max_bytes, config.journal.keep_files, *scan);
  if (!journal) {
    std::fprintf(stderr, "palvold: %s\n", journal.error().message.c_str());
    return 1;
  }
  std::fprintf(stderr, "palvold: journal %s: %zu records, last sequence %u, last acknowledged %u, %zu to publish again\n",
               config.journal.path.c_str(), scan->records.size(), restored.last_sequence, restored.last_acked,
               restored.unacked.size());

  const auto start = Clock::now();
  Cycle cycle(pipeline, source, *journal, cycle_options(config), std::move(restored), start);
  CycleRegisters registers(cycle);
  auto server = ModbusServer::open(config.modbus, registers);
  if (!server) {
    std::fprintf(stderr, "palvold: %s\n", server.error().message.c_str());
    return 1;
  }
  if (config.modbus.tcp.enabled && !config.modbus.tcp.port_file.empty()) {
    if (auto w = write_file_atomic(config.modbus.tcp.port_file, std::to_string(server->tcp_port()) + "\n"); !w) {
      std::fprintf(stderr, "palvold: %s\n", w.error().message.c_str());
      return 1;
    }
  }
  const int sigfd = open_signalfd();
  if (sigfd < 0) {
    std::fprintf(stderr, "palvold: signalfd: %s\n", std::strerror(errno));
    return 1;
  }
  // The light barrier: its edges trigger the cycle with their own timestamps.
  std::unique_ptr<Trigger> trigger;
  if (config.trigger.backend == "gpiod") {
    trigger = make_gpiod_trigger(config.trigger.gpiod);
    if (auto r = trigger->start(); !r) {
      std::fprintf(stderr, "palvold: trigger: %s\n", r.error().message.c_str());
      return 1;
    }
  }
  // Signals and the barrier in one descriptor, so the Modbus server's select() waits for both.
  const int wake_fd = epoll_create1(EPOLL_CLOEXEC);
  for (const int fd : {sigfd, trigger ? trigger->poll_fd() : -1}) {
    if (fd < 0) continue;
    epoll_event e{};
    e.events = EPOLLIN;
    e.data.fd = fd;
    if (wake_fd < 0 || epoll_ctl(wake_fd, EPOLL_CTL_ADD, fd, &e) != 0) {
      std::fprintf(stderr, "palvold: epoll: %s\n", std::strerror(errno));
      return 1;
    }
  }
  if (p.devices) {
    // The streaming threads' stacks: grab() and the ring copy use a few KiB; 512 KiB leaves room
    // for the drivers' libraries (OpenNI2) and, with memory locked, saves 7.5 MiB per thread.
    if (auto r = set_thread_stack_size(512 * 1024); !r) {
      std::fprintf(stderr, "palvold: %s\n", r.error().message.c_str());
      return 1;
    }
    if (auto r = p.devices->start(); !r) {
      std::fprintf(stderr, "palvold: %s\n", r.error().message.c_str());
      return 1;
    }
    std::fprintf(stderr, "palvold: %d cameras streaming, rings of %d frames (%zu KiB)\n", p.devices->camera_count(),
                 config.capture.ring_frames, p.devices->ring_bytes() / 1024);
  }
  // Every buffer exists now: lock it all in memory, then take the real-time policy (issue 6).
  if (config.realtime.lock_memory) {
    if (auto r = lock_memory(); !r) {
      std::fprintf(stderr, "palvold: realtime.lock_memory: %s\n", r.error().message.c_str());
      return 1;
    }
  }
  if (auto r = apply_thread_policy(pthread_self(), {config.realtime.priority, config.realtime.cpu}, "realtime"); !r) {
    std::fprintf(stderr, "palvold: %s\n", r.error().message.c_str());
    return 1;
  }
  const MemoryUse mem = memory_use();
  std::fprintf(stderr, "palvold: memory: %ld KiB resident, %ld KiB locked\n", mem.rss_kib, mem.locked_kib);
  signal(SIGPIPE, SIG_IGN);  // a client gone mid-reply is an error return, not a dead daemon
  signal(SIGXFSZ, SIG_IGN);  // a file-size limit makes the journal write fail (fault 4), not kill us

  const SystemdNotifier notifier = SystemdNotifier::from_environment();
  const auto watchdog_every = notifier.watchdog_period() / 2;
  std::fprintf(stderr, "palvold: running: arch \"%s\", %s%s%s, cycle %s\n", p.arch_name.c_str(),
               config.modbus.tcp.enabled ? ("modbus tcp " + config.modbus.tcp.bind + ":" + std::to_string(server->tcp_port())).c_str() : "",
               config.modbus.tcp.enabled && config.modbus.rtu.enabled ? ", " : "",
               config.modbus.rtu.enabled ? ("modbus rtu " + config.modbus.rtu.device).c_str() : "", state_name(cycle.state()));
  // The cameras and the calibration, checked before the PLC sees "ready". Streams need a moment
  // for their first frames: up to 3 s, then whatever is missing is a fault like any other.
  ArchGeometry calibrated;
  if (p.devices) {
    const auto until = Clock::now() + std::chrono::seconds(3);
    while (p.devices->check() == FaultCode::CameraMissing && Clock::now() < until)
      std::this_thread::sleep_for(std::chrono::milliseconds(20));
    if (p.devices->take_geometry(calibrated))
      if (auto r = pipeline.set_geometry(calibrated); !r) std::fprintf(stderr, "palvold: calibration: %s\n", r.error().message.c_str());
  }
  if (cycle.monitor(Clock::now()) == CycleEvent::FaultRaised)
    std::fprintf(stderr, "palvold: fault %u (%s) at start; it clears by itself once its cause is gone\n",
                 static_cast<unsigned>(cycle.fault()), fault_name(cycle.fault()));
  notifier.notify("READY=1\nSTATUS=measuring");

  // Barrier edges wait here until the load is under the cameras (capture.trigger_delay_ms after
  // the edge; a barrier before the arch). Fixed capacity: more pallets than that within the
  // delay are logged and not measured.
  const auto delay_ns = static_cast<std::int64_t>(config.capture.trigger_delay_ms * 1e6);
  std::array<std::int64_t, 16> due{};
  std::size_t due_head = 0, due_count = 0;
  auto next_heartbeat = start + std::chrono::seconds(1);
  auto next_watchdog = start;
  float max_compute_ms = 0;
  std::uint64_t results = 0;
  bool running = true;
  while (running) {
    const auto now = Clock::now();
    // Wait for requests only when the cycle has nothing to do, and never past the heartbeat.
    auto wait = std::chrono::duration_cast<std::chrono::milliseconds>(next_heartbeat - now);
    wait = std::clamp(wait, std::chrono::milliseconds(0), std::chrono::milliseconds(50));
    if (due_count > 0) {
      const std::int64_t left = due[due_head] + delay_ns - monotonic_ns();
      wait = std::min(wait, std::chrono::milliseconds(std::max<std::int64_t>(0, left / 1'000'000)));
    }
    if (cycle.busy()) wait = std::chrono::milliseconds(0);
    if (server->serve(wait, wake_fd)) {
      TriggerEvent ev{};
      while (trigger && trigger->wait(ev, std::chrono::milliseconds(0)) == TriggerWait::Event) {
        if (ev.kind == TriggerEvent::Kind::PalletPresent) {
          if (delay_ns == 0) {
            cycle.trigger(ev.timestamp_ns);
          } else if (due_count < due.size()) {
            due[(due_head + due_count++) % due.size()] = ev.timestamp_ns;
          } else {
            std::fprintf(stderr, "palvold: barrier: %zu pallets within capture.trigger_delay_ms; this one is not measured\n",
                         due.size());
          }
        }
        if (ev.speed_mps == ev.speed_mps)
          std::fprintf(stderr, "palvold: barrier: %s at %.2f m/s\n", trigger_kind_name(ev.kind), static_cast<double>(ev.speed_mps));
      }
      signalfd_siginfo si{};
      while (::read(sigfd, &si, sizeof si) == static_cast<ssize_t>(sizeof si)) {
        if (si.ssi_signo == SIGHUP) {
          notifier.notify("RELOADING=1");
          // Validates everything a start would, the pipeline included; the running pipeline and its
          // fixed memory stay as they are.
          auto fresh = reload(config_path, p);
          if (!fresh) {
            std::fprintf(stderr, "palvold: SIGHUP: %s; keeping the running configuration\n", fresh.error().message.c_str());
          } else {
            config.cycle = fresh->cycle;  // `config` is the running one (p.config)
            config.camera.pass_interval_s = fresh->camera.pass_interval_s;
            cycle.set_options(cycle_options(config));
            std::fprintf(stderr,
                         "palvold: SIGHUP: %s re-read; [cycle] and camera.pass_interval_s applied, the rest takes effect at "
                         "the next start\n",
                         config_path.c_str());
          }
          notifier.notify("READY=1");
        } else {
          std::fprintf(stderr, "palvold: %s: stopping\n", si.ssi_signo == SIGTERM ? "SIGTERM" : "SIGINT");
          running = false;
        }
      }
    }
    while (due_count > 0 && monotonic_ns() >= due[due_head] + delay_ns) {
      cycle.trigger(due[due_head] + delay_ns);  // the moment the load is under the cameras
      due_head = (due_head + 1) % due.size();
      --due_count;
    }
    const auto t = Clock::now();
    bool second = false;
    if (t >= next_heartbeat) {
      second = true;
      ++registers.heartbeat;
      next_heartbeat += std::chrono::seconds(1);
      if (next_heartbeat < t) next_heartbeat = t + std::chrono::seconds(1);  // after a long stall
    }
    if (watchdog_every.count() > 0 && t >= next_watchdog) {
      // Fed from the loop itself: a loop that stops turning stops feeding, and systemd restarts it.
      notifier.notify("WATCHDOG=1");
      next_watchdog = t + watchdog_every;
    }
    if (!running) break;  // a measurement is never half done here: step() runs to its end
    const FaultCode before = cycle.fault();
    CycleEvent event = cycle.step(t);
    if (event == CycleEvent::None && second) event = cycle.monitor(t);
    // A calibration file check() found new is applied before the next measurement.
    if (p.devices && p.devices->take_geometry(calibrated)) {
      if (auto r = pipeline.set_geometry(calibrated); !r)
        std::fprintf(stderr, "palvold: calibration: %s; keeping the poses in use\n", r.error().message.c_str());
      else
        std::fprintf(stderr, "palvold: calibration %s applied\n", config.calibration.file.c_str());
    }
    if (event == CycleEvent::Published ||
        (event == CycleEvent::FaultRaised && cycle.fault() == FaultCode::ComputeOverrun)) {
      // A result is on Modbus now (a compute overrun publishes it too); log and pictures come
      // after, so they never delay it.
      ++results;
      max_compute_ms = std::max(max_compute_ms, cycle.last_compute_ms());
      log_result(cycle.last_result(), p, cycle.last_measurement());
      if (!config.evidence.dir.empty()) write_evidence(config.evidence, cycle.last_result(), p, cycle.last_measurement());
    }
    switch (event) {
      case CycleEvent::Published:
        break;
      case CycleEvent::FaultRaised:
        std::fprintf(stderr, "palvold: fault %u (%s)%s%s\n", static_cast<unsigned>(cycle.fault()), fault_name(cycle.fault()),
                     p.devices && cycle.fault() == FaultCode::CaptureIncomplete ? ": no frame near the trigger from " : "",
                     p.devices && cycle.fault() == FaultCode::CaptureIncomplete ? p.devices->last_missing() : "");
        if (p.devices && cycle.fault() == FaultCode::CameraMissing)
          for (int i = 0; i < p.devices->camera_count(); ++i) {
            const CameraStream& s = p.devices->stream(i);
            const auto c = s.counters();
            std::fprintf(stderr, "palvold:   camera %s: %s, %llu frames, %llu timeouts, %llu disconnects\n",
                         s.model().name.c_str(), camera_status_name(s.status()), static_cast<unsigned long long>(c.frames),
                         static_cast<unsigned long long>(c.timeouts), static_cast<unsigned long long>(c.disconnects));
          }
        notifier.notify("STATUS=fault");
        break;
      case CycleEvent::Recovered:
        std::fprintf(stderr, "palvold: fault %u (%s) cleared, %s\n", static_cast<unsigned>(before), fault_name(before),
                     state_name(cycle.state()));
        notifier.notify("STATUS=measuring");
        break;
      case CycleEvent::None:
        break;
    }
  }
  notifier.notify("STOPPING=1");
  rusage ru{};
  getrusage(RUSAGE_SELF, &ru);
  const auto& st = server->stats();
  std::fprintf(stderr,
               "palvold: stopped: %llu results this run, max compute %.1f ms, %llu requests (%llu exceptions, %llu dropped), "
               "%llu clients, peak RSS %ld KiB\n",
               static_cast<unsigned long long>(results), static_cast<double>(max_compute_ms),
               static_cast<unsigned long long>(st.requests), static_cast<unsigned long long>(st.exceptions),
               static_cast<unsigned long long>(st.dropped_requests), static_cast<unsigned long long>(st.clients_accepted),
               ru.ru_maxrss);
  if (p.devices) p.devices->stop();
  if (trigger) trigger->stop();
  ::close(wake_fd);
  ::close(sigfd);
  return 0;
}

}  // namespace
}  // namespace palvol::daemon

int main(int argc, char** argv) {
  using namespace palvol::daemon;
  if (argc == 2 && (!std::strcmp(argv[1], "--help") || !std::strcmp(argv[1], "-h"))) {
    usage();
    return 0;
  }
  if (argc != 3) {
    usage();
    return 2;
  }
  const std::string opt = argv[1];
  if (opt == "--check-config") {
    auto p = prepare(argv[2]);
    if (!p) {
      std::fprintf(stderr, "palvold: %s\n", p.error().message.c_str());
      return 2;
    }
    std::printf("palvold: %s: configuration OK (arch \"%s\", %d cameras, journal %s)\n", argv[2], p->arch_name.c_str(),
                p->pipeline.geometry().camera_count, p->config.journal.path.c_str());
    return 0;
  }
  if (opt == "--config") return run(argv[2]);
  usage();
  return 2;
}
