// palvold: the appliance. Measures every pallet that passes the arch and hands the result to the
// PLC over Modbus TCP/RTU; every result is journaled before it is published (docs/config.md,
// docs/modbus.md). The configuration becomes objects in one place (assembly.cpp); this file runs
// them. This thread runs the measuring cycle and publishes the registers' image after each step;
// the Modbus server's thread answers from that image (registers.hpp), so what a client reads is
// always one consistent state and no answer waits for a measurement.
#include "assembly.hpp"
#include "cycle.hpp"
#include "evidence.hpp"
#include "journal.hpp"
#include "journal_lock.hpp"
#include "modbus_server.hpp"
#include "registers.hpp"

#include "palvol/base/version.hpp"
#include "palvol/platform/clock.hpp"
#include "palvol/platform/files.hpp"
#include "palvol/platform/log.hpp"
#include "palvol/platform/realtime.hpp"
#include "palvol/platform/sd_notify.hpp"
#include "palvol/platform/unique_fd.hpp"

#include <signal.h>
#include <sys/epoll.h>
#include <sys/resource.h>
#include <sys/signalfd.h>
#include <unistd.h>

#include <algorithm>
#include <array>
#include <chrono>
#include <cstdio>
#include <cstring>
#include <optional>
#include <string>
#include <thread>
#include <variant>

namespace palvol::daemon {
namespace {

using Clock = Cycle::Clock;

constexpr const char* kUsage =
    "usage: palvold [--log-level LEVEL] --config FILE   run the appliance\n"
    "       palvold --check-config FILE                   validate FILE (and the arch, scenes and pipeline it names) and exit\n"
    "       palvold --help | --version\n"
    "  LEVEL: error, warning, notice, info or debug (overrides the file's [log] level)\n"
    "exit status: 0 stopped by SIGTERM or SIGINT (or FILE valid), 1 failed to start or run, 2 bad usage or\n"
    "configuration (the message names the file, line and field); docs/config.md, docs/cli.md\n";


std::chrono::nanoseconds seconds(double s) { return std::chrono::nanoseconds(static_cast<std::int64_t>(s * 1e9)); }

CycleOptions cycle_options(const DaemonConfig& c) {
  CycleOptions o;
  o.queue_depth = c.cycle.queue_depth;
  o.methods = c.cycle.methods;
  o.reported = c.cycle.reported;
  o.compute_budget = seconds(c.cycle.compute_budget_s);
  o.drift_fault_after = c.cycle.drift_fault_after;
  o.drift_check_interval = seconds(c.cycle.drift_check_s);
  o.fault_retry = seconds(c.cycle.fault_retry_s);
  // On the simulated arch the pallets' own arrivals are the passes (its barrier reports them).
  if (c.trigger.backend != TriggerBackend::Sim) o.pass_interval = seconds(c.camera.pass_interval_s);
  o.legal = c.legal;
  return o;
}

sigset_t stop_signals() {
  sigset_t set;
  sigemptyset(&set);
  sigaddset(&set, SIGTERM);
  sigaddset(&set, SIGINT);
  sigaddset(&set, SIGHUP);
  return set;
}

// Blocked before any thread starts (assembling may start one: the replay's loader), so every
// thread inherits the mask and the signals come only to the signalfd.
bool block_stop_signals() {
  const sigset_t set = stop_signals();
  return pthread_sigmask(SIG_BLOCK, &set, nullptr) == 0;
}

// The signals read from a descriptor: the loop's epoll sees them like any event, with no
// async-signal-safety rules to keep and no race between a flag check and the wait.
UniqueFd open_signalfd() {
  const sigset_t set = stop_signals();
  return UniqueFd(signalfd(-1, &set, SFD_CLOEXEC | SFD_NONBLOCK));
}

// The journal read back (its damage reported) and opened for appending.
struct OpenedJournal {
  Journal journal;
  JournalState restored;
};

Result<OpenedJournal> open_journal(const JournalSettings& j) {
  PALVOL_TRY(scan, scan_journal(j.path));
  for (const auto& issue : scan.issues)
    log(LogCategory::Journal, LogLevel::Warning, "%s: offset %llu: %s", j.path.c_str(),
        static_cast<unsigned long long>(issue.offset), issue.what.c_str());
  PALVOL_TRY(mark, read_sequence_mark(j.path));
  JournalState restored = replay(scan, mark);
  if (restored.above_mark)
    log(LogCategory::Journal, LogLevel::Warning,
        "%s: damaged or missing; numbering goes on above the sequence mark %u (the journal's last readable number is %u)",
        j.path.c_str(), mark, restored.last_readable);
  PALVOL_TRY(journal, Journal::open(j.path, j.max_bytes, j.keep_files, scan, mark));
  // Started over whole (the damaged file kept as FILE.1), so the next start does not jump again.
  if (restored.above_mark && !scan.records.empty() &&
      journal.rewrite(restored.unacked, restored.last_sequence, restored.last_acked) != JournalStatus::Ok)
    return fail(j.path.string() + ": cannot start the damaged journal over (see the log)");
  log(LogCategory::Journal, LogLevel::Info, "%s: %zu records, last sequence %u, last acknowledged %u, %zu to publish again",
      j.path.c_str(), scan.records.size(), restored.last_sequence, restored.last_acked, restored.unacked.size());
  return OpenedJournal{std::move(journal), std::move(restored)};
}

// The running appliance: everything assembled, the loop's state, and the loop's steps.
class Daemon {
 public:
  Daemon(std::filesystem::path config_path, Assembly a, Pipeline pipeline, OpenedJournal j)
      : path_(std::move(config_path)),
        a_(std::move(a)),
        pipeline_(std::move(pipeline)),
        journal_(std::move(j.journal)),
        cycle_(pipeline_, *a_.source, journal_, cycle_options(a_.config), std::move(j.restored), Clock::now()),
        registers_(cycle_, *a_.software, board_, a_.config.legal, software_checksum()) {}

  Result<> start();
  void run();
  void stop();

 private:
  Result<> open_modbus();
  Result<> start_triggers();
  Result<> start_cameras();
  void wait_for_cameras();
  [[nodiscard]] bool wait_for_events(std::chrono::milliseconds timeout);
  void take_trigger_events();
  void take_signals();
  void reload();
  void after_step(CycleEvent event, FaultCode before);
  void log_result();
  void log_fault();

  std::filesystem::path path_;
  Assembly a_;
  Pipeline pipeline_;
  Journal journal_;
  Cycle cycle_;
  RegisterBoard board_;
  CycleRegisters registers_;
  std::optional<ModbusServer> server_;
  SystemdNotifier notifier_ = SystemdNotifier::from_environment();
  UniqueFd sig_fd_, wake_fd_;
  bool running_ = true;
  // Barrier edges wait here until the load is under the cameras (capture.trigger_delay_ms after
  // the edge; a barrier before the arch). Fixed capacity: more pallets than that within the
  // delay are logged and not measured.
  std::array<std::int64_t, 16> due_{};
  std::size_t due_head_ = 0, due_count_ = 0;
  std::uint64_t results_ = 0;
  float max_compute_ms_ = 0;
};

Result<> Daemon::open_modbus() {
  const DaemonConfig& c = a_.config;
  PALVOL_CHECK(board_.open());
  board_.set_identity(device_identity(a_.arch_name, software_checksum()));
  registers_.publish();
  PALVOL_TRY(server, ModbusServer::open(c.modbus, board_));
  server_.emplace(std::move(server));
  if (c.modbus.tcp.enabled && !c.modbus.tcp.port_file.empty())
    PALVOL_CHECK(write_file_atomic(c.modbus.tcp.port_file, std::to_string(server_->tcp_port()) + "\n"));
  return {};
}

// Signals, the software trigger, the barrier and the PLC's writes in one descriptor, so the loop
// waits for all of them at once.
Result<> Daemon::start_triggers() {
  sig_fd_ = open_signalfd();
  if (!sig_fd_) return fail(std::string("signalfd: ") + std::strerror(errno));
  if (auto r = a_.software->start(); !r) return fail("trigger: " + r.error().message);
  if (a_.barrier)
    if (auto r = a_.barrier->start(); !r) return fail("trigger: " + r.error().message);
  wake_fd_.reset(epoll_create1(EPOLL_CLOEXEC));
  for (const int fd : {sig_fd_.get(), a_.software->poll_fd(), a_.barrier ? a_.barrier->poll_fd() : -1, board_.wake_fd()}) {
    if (fd < 0) continue;
    epoll_event e{};
    e.events = EPOLLIN;
    e.data.fd = fd;
    if (!wake_fd_ || epoll_ctl(wake_fd_.get(), EPOLL_CTL_ADD, fd, &e) != 0)
      return fail(std::string("epoll: ") + std::strerror(errno));
  }
  return {};
}

Result<> Daemon::start_cameras() {
  const DaemonConfig& c = a_.config;
  PALVOL_CHECK(a_.source->start());
  log(LogCategory::Camera, LogLevel::Info, "%d cameras streaming, rings of %d frames (%zu KiB)", a_.source->camera_count(),
      c.capture.ring_frames, a_.source->ring_bytes() / 1024);
  // Every buffer exists now: lock it all in memory, then take the real-time policy.
  if (c.realtime.lock_memory)
    if (auto r = lock_memory(); !r) return fail("realtime.lock_memory: " + r.error().message);
  PALVOL_CHECK(apply_thread_policy(pthread_self(), {c.realtime.priority, c.realtime.cpu}, "realtime"));
  const MemoryUse mem = memory_use();
  log(LogCategory::Daemon, LogLevel::Info, "memory: %ld KiB resident, %ld KiB locked", mem.rss_kib, mem.locked_kib);
  return {};
}

// The cameras and the calibration, checked before the PLC sees "ready". Streams need a moment for
// their first frames: up to 3 s, then whatever is missing is a fault like any other.
void Daemon::wait_for_cameras() {
  const auto until = Clock::now() + std::chrono::seconds(3);
  while (a_.source->check() == FaultCode::CameraMissing && Clock::now() < until)
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  if (ArchGeometry calibrated; a_.source->take_geometry(calibrated))
    if (auto r = pipeline_.set_geometry(calibrated); !r)
      log(LogCategory::Calibration, LogLevel::Error, "%s", r.error().message.c_str());
  if (cycle_.monitor(Clock::now()) == CycleEvent::FaultRaised)
    log(LogCategory::Cycle, LogLevel::Warning, "fault %u (%s) at start; it clears by itself once its cause is gone",
        static_cast<unsigned>(cycle_.fault()), fault_name(cycle_.fault()));
}

Result<> Daemon::start() {
  // The threads' stacks (Modbus, the cameras' streams): they use a few KiB; 512 KiB leaves room
  // for the drivers' libraries (OpenNI2) and, with memory locked, saves 7.5 MiB per thread.
  PALVOL_CHECK(set_thread_stack_size(512 * 1024));
  signal(SIGPIPE, SIG_IGN);  // a client gone mid-reply is an error return, not a dead daemon
  signal(SIGXFSZ, SIG_IGN);  // a file-size limit makes the journal write fail (fault 4), not kill us
  PALVOL_CHECK(open_modbus());
  // The server's thread at normal priority: [realtime] is this thread's, applied after.
  PALVOL_CHECK(start_triggers());
  PALVOL_CHECK(server_->start());
  PALVOL_CHECK(start_cameras());
  const ModbusSettings& m = a_.config.modbus;
  const std::string tcp = m.tcp.enabled ? "modbus tcp " + m.tcp.bind + ":" + std::to_string(server_->tcp_port()) : "";
  const std::string rtu = m.rtu.enabled ? "modbus rtu " + m.rtu.device : "";
  log(LogCategory::Daemon, LogLevel::Info, "running: arch \"%s\", %s%s%s, cycle %s", a_.arch_name.c_str(), tcp.c_str(),
      !tcp.empty() && !rtu.empty() ? ", " : "", rtu.c_str(), state_name(cycle_.state()));
  wait_for_cameras();
  notifier_.notify("READY=1\nSTATUS=measuring");
  return {};
}

// Pallet-present events from the PLC's command and the barrier: measured now, or after the
// trigger delay (a barrier before the arch).
void Daemon::take_trigger_events() {
  const auto delay_ns = static_cast<std::int64_t>(a_.config.capture.trigger_delay_ms * 1e6);
  for (Trigger* t : {static_cast<Trigger*>(a_.software.get()), a_.barrier.get()}) {
    TriggerEvent ev{};
    while (t && t->wait(ev, std::chrono::milliseconds(0)) == TriggerWait::Event) {
      if (ev.kind != TriggerEvent::Kind::PalletPresent) continue;
      if (ev.speed_mps == ev.speed_mps)
        log(LogCategory::Trigger, LogLevel::Info, "pallet at %.2f m/s", static_cast<double>(ev.speed_mps));
      if (delay_ns == 0 || ev.source == TriggerEvent::Source::Software) {
        (void)cycle_.trigger(ev.timestamp_ns, board_.take_load_id());  // a refusal is logged and journaled
      } else if (due_count_ < due_.size()) {
        due_[(due_head_ + due_count_++) % due_.size()] = ev.timestamp_ns + delay_ns;
      } else {
        log(LogCategory::Trigger, LogLevel::Warning, "%zu pallets within capture.trigger_delay_ms; this one is not measured",
            due_.size());
      }
    }
  }
}

// SIGHUP: the file re-read and validated (nothing opened, no second pipeline: that would stall
// the loop and, with memory locked, lock all of it); [cycle] applies at once, the rest at the
// next start (`palvold --check-config` validates all of it first).
void Daemon::reload() {
  notifier_.notify("RELOADING=1");
  auto fresh = load_config(path_);
  if (!fresh) {
    log(LogCategory::Config, LogLevel::Error, "SIGHUP: %s; keeping the running configuration", fresh.error().message.c_str());
  } else {
    a_.config.cycle = fresh->cycle;
    a_.config.camera.pass_interval_s = fresh->camera.pass_interval_s;
    cycle_.set_options(cycle_options(a_.config));
    log(LogCategory::Config, LogLevel::Info, "SIGHUP: %s re-read; [cycle] applied, the rest takes effect at the next start",
        path_.c_str());
  }
  notifier_.notify("READY=1");
}

void Daemon::take_signals() {
  signalfd_siginfo si{};
  while (::read(sig_fd_.get(), &si, sizeof si) == static_cast<ssize_t>(sizeof si)) {
    if (si.ssi_signo == SIGHUP) {
      reload();
    } else {
      log(LogCategory::Daemon, LogLevel::Info, "%s: stopping", si.ssi_signo == SIGTERM ? "SIGTERM" : "SIGINT");
      running_ = false;
    }
  }
}

void Daemon::log_result() {
  const JournalRecord& r = cycle_.last_result();
  const Measurement& m = cycle_.last_measurement();
  char reasons[256];
  // Where the cameras know what stood under the arch (the simulator), its truth goes beside the result.
  char scene[112] = "", truth[128] = "";
  if (GroundTruth t; a_.source->last_truth(t)) {
    std::snprintf(scene, sizeof scene, " scene=%s", t.scene);
    std::snprintf(truth, sizeof truth, " truth_volume_cm3=%.0f truth_L=%.0f truth_W=%.0f truth_H=%.0f", t.truth.volume_m3 * 1e6,
                  t.truth.length_mm, t.truth.width_mm, t.truth.height_mm);
  }
  log(LogCategory::Cycle, LogLevel::Info,
      "result seq=%u%s volume_cm3=%u L=%u W=%u H=%u valid=%d quality=%s compute_ms=%.1f skew_ms=%.1f%s", r.sequence, scene,
      r.volume_cm3, r.length_mm, r.width_mm, r.height_mm, r.valid, quality_text(m.reasons, reasons),
      static_cast<double>(m.times.total_ms), static_cast<double>(a_.source->last_sync().skew_ns) * 1e-6, truth);
}

void Daemon::log_fault() {
  const FaultCode f = cycle_.fault();
  const bool incomplete = f == FaultCode::CaptureIncomplete;
  log(LogCategory::Cycle, LogLevel::Warning, "fault %u (%s)%s%s", static_cast<unsigned>(f), fault_name(f),
      incomplete ? ": no frame near the trigger from " : "", incomplete ? a_.source->last_missing() : "");
  if (f != FaultCode::CameraMissing) return;
  for (int i = 0; i < a_.source->camera_count(); ++i) {
    const CameraStream& s = a_.source->stream(i);
    const auto c = s.counters();
    log(LogCategory::Camera, LogLevel::Warning, "  %s: %s, %llu frames, %llu timeouts, %llu disconnects", s.model().name.c_str(),
        camera_status_name(s.status()), static_cast<unsigned long long>(c.frames), static_cast<unsigned long long>(c.timeouts),
        static_cast<unsigned long long>(c.disconnects));
  }
}

void Daemon::after_step(CycleEvent event, FaultCode before) {
  // A calibration file check() found new is applied before the next measurement.
  if (ArchGeometry calibrated; a_.source->take_geometry(calibrated)) {
    if (auto r = pipeline_.set_geometry(calibrated); !r)
      log(LogCategory::Calibration, LogLevel::Error, "%s; keeping the poses in use", r.error().message.c_str());
    else
      log(LogCategory::Calibration, LogLevel::Info, "%s applied", a_.config.calibration.file.c_str());
  }
  if (event == CycleEvent::Published || (event == CycleEvent::FaultRaised && cycle_.fault_published_result())) {
    // A result is on Modbus now (a compute overrun or the result that makes a calibration drift
    // publishes it too); log and pictures come after, so they never delay it.
    ++results_;
    max_compute_ms_ = std::max(max_compute_ms_, cycle_.last_compute_ms());
    log_result();
    if (!a_.config.evidence.dir.empty())
      write_evidence(a_.config.evidence, cycle_.last_result(), a_.source->last_capture(), pipeline_, cycle_.last_measurement());
  }
  if (event == CycleEvent::FaultRaised) {
    log_fault();
    notifier_.notify("STATUS=fault");
  } else if (event == CycleEvent::Recovered) {
    log(LogCategory::Cycle, LogLevel::Info, "fault %u (%s) cleared, %s", static_cast<unsigned>(before), fault_name(before),
        state_name(cycle_.state()));
    notifier_.notify("STATUS=measuring");
  }
}

void Daemon::run() {
  const auto watchdog_every = notifier_.watchdog_period() / 2;
  auto next_heartbeat = Clock::now() + std::chrono::seconds(1);
  auto next_watchdog = Clock::now();
  while (running_) {
    // Wait only when the cycle has nothing to do, and never past the heartbeat or the next
    // delayed trigger.
    auto wait = std::clamp(std::chrono::duration_cast<std::chrono::milliseconds>(next_heartbeat - Clock::now()),
                           std::chrono::milliseconds(0), std::chrono::milliseconds(50));
    if (due_count_ > 0)
      wait = std::min(wait, std::chrono::milliseconds(std::max<std::int64_t>(0, (due_[due_head_] - monotonic_ns()) / 1'000'000)));
    if (cycle_.busy()) wait = std::chrono::milliseconds(0);
    if (wait_for_events(wait)) {
      registers_.apply_writes();  // a trigger command lands in the software trigger: taken next
      take_trigger_events();
      take_signals();
    }
    for (; due_count_ > 0 && monotonic_ns() >= due_[due_head_]; due_head_ = (due_head_ + 1) % due_.size(), --due_count_)
      (void)cycle_.trigger(due_[due_head_], board_.take_load_id());  // the moment the load is under the cameras
    const auto t = Clock::now();
    bool second = false;
    if (t >= next_heartbeat) {
      second = true;
      ++registers_.heartbeat;
      next_heartbeat = std::max(next_heartbeat + std::chrono::seconds(1), t);  // after a long stall, from now
    }
    if (watchdog_every.count() > 0 && t >= next_watchdog) {
      // Fed from the loop itself: a loop that stops turning stops feeding, and systemd restarts it.
      notifier_.notify("WATCHDOG=1");
      next_watchdog = t + watchdog_every;
    }
    if (!running_) break;  // a measurement is never half done here: step() runs to its end
    const FaultCode before = cycle_.fault();
    CycleEvent event = cycle_.step(t);
    const bool idle_second = event == CycleEvent::None && second;
    if (idle_second) event = cycle_.monitor(t);
    registers_.publish();  // a result is on Modbus now; its log and pictures come after
    after_step(event, before);
    // The poses between pallets: after a new calibration is applied, never ahead of a trigger.
    if (idle_second && event == CycleEvent::None && due_count_ == 0) {
      const FaultCode b = cycle_.fault();
      after_step(cycle_.check_drift(Clock::now()), b);
    }
    registers_.publish();
  }
}

// Waits at most `timeout` for a signal, a trigger or a write; true when one came.
bool Daemon::wait_for_events(std::chrono::milliseconds timeout) {
  epoll_event e[4];
  return epoll_wait(wake_fd_.get(), e, 4, static_cast<int>(timeout.count())) > 0;
}

void Daemon::stop() {
  notifier_.notify("STOPPING=1");
  server_->stop();
  rusage ru{};
  getrusage(RUSAGE_SELF, &ru);
  const ServerStats st = server_->stats();
  log(LogCategory::Daemon, LogLevel::Info,
      "stopped: %llu results this run, max compute %.1f ms, %llu requests (%llu exceptions, %llu writes refused, %llu "
      "dropped, %llu for another unit), %llu clients (%llu refused, %llu made room, %llu idle), peak RSS %ld KiB",
      static_cast<unsigned long long>(results_), static_cast<double>(max_compute_ms_),
      static_cast<unsigned long long>(st.requests), static_cast<unsigned long long>(st.exceptions),
      static_cast<unsigned long long>(st.writes_refused), static_cast<unsigned long long>(st.dropped_requests),
      static_cast<unsigned long long>(st.other_unit), static_cast<unsigned long long>(st.clients_accepted),
      static_cast<unsigned long long>(st.clients_refused), static_cast<unsigned long long>(st.clients_evicted),
      static_cast<unsigned long long>(st.clients_idle), ru.ru_maxrss);
  a_.source->stop();
  if (a_.barrier) a_.barrier->stop();
  a_.software->stop();
}

int run(const std::filesystem::path& config_path, std::optional<LogLevel> level) {
  if (!block_stop_signals()) {
    log(LogCategory::Daemon, LogLevel::Error, "cannot block SIGTERM, SIGINT and SIGHUP");
    return 1;
  }
  auto config = load_config(config_path);
  if (!config) {
    log(LogCategory::Config, LogLevel::Error, "%s", config.error().message.c_str());
    return 2;
  }
  set_log_level(level.value_or(config->log.level));
  log(LogCategory::Daemon, LogLevel::Info, "%s, configuration %s", version_line("palvold").c_str(), config_path.c_str());
  // Before anything reads the journal: a second palvold on the same journal stops here.
  auto lock = lock_journal(config->journal.path);
  if (!lock) {
    log(LogCategory::Journal, LogLevel::Error, "%s", lock.error().message.c_str());
    return 1;
  }
  const auto crc = init_software_checksum();
  if (!crc) {
    log(LogCategory::Daemon, LogLevel::Error, "%s", crc.error().message.c_str());
    return 1;
  }
  log(LogCategory::Daemon, LogLevel::Info, "software checksum %08x (CRC-32 of the executable)", *crc);
  auto a = assemble(std::move(*config));
  if (!a) {
    log(LogCategory::Daemon, LogLevel::Error, "%s", a.error().message.c_str());
    return 2;
  }
  auto pipeline = make_pipeline(*a);
  if (!pipeline) {
    log(LogCategory::Daemon, LogLevel::Error, "%s", pipeline.error().message.c_str());
    return 2;
  }
  auto journal = open_journal(a->config.journal);
  if (!journal) {
    log(LogCategory::Daemon, LogLevel::Error, "%s", journal.error().message.c_str());
    return 1;
  }
  Daemon d(config_path, std::move(*a), std::move(*pipeline), std::move(*journal));
  if (auto r = d.start(); !r) {
    log(LogCategory::Daemon, LogLevel::Error, "%s", r.error().message.c_str());
    return 1;
  }
  d.run();
  d.stop();
  return 0;
}

int check_config(const std::filesystem::path& path) {
  auto a = assemble(path);
  auto pipeline = a ? make_pipeline(*a) : Result<Pipeline>(std::unexpected(a.error()));
  if (!pipeline) {
    log(LogCategory::Daemon, LogLevel::Error, "%s", pipeline.error().message.c_str());
    return 2;
  }
  // The journal read as the start would (read only): a file there that is not one is refused now.
  if (auto scan = scan_journal(a->config.journal.path); !scan) {
    log(LogCategory::Daemon, LogLevel::Error, "%s", scan.error().message.c_str());
    return 2;
  }
  if (auto mark = read_sequence_mark(a->config.journal.path); !mark) {
    log(LogCategory::Daemon, LogLevel::Error, "%s", mark.error().message.c_str());
    return 2;
  }
  // The journal's lock is not taken: the running daemon holds it while a new file is checked.
  const bool sim = a->config.camera.backend == CameraBackend::Sim;
  std::printf("palvold: %s: configuration OK (camera backend \"%s\"%s, arch \"%s\", %d cameras, journal %s)\n", path.c_str(),
              backend_name(a->config.camera.backend), sim ? ": the simulated arch, no real camera" : "", a->arch_name.c_str(),
              pipeline->geometry().camera_count, a->config.journal.path.c_str());
  return 0;
}

// The command line: one of --config and --check-config, and --log-level.
struct Options {
  std::optional<std::string> config, check;
  std::optional<palvol::LogLevel> level;
};

// The options, or the exit code when there is nothing to run (--help, --version: 0; a usage
// error, printed with the usage to stderr: 2).
std::variant<Options, int> parse_options(int argc, char** argv) {
  Options o;
  const auto usage_error = [](const std::string& message) {
    std::fprintf(stderr, "palvold: %s\n%s", message.c_str(), kUsage);
    return 2;
  };
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    if (a == "--help" || a == "-h") {
      std::fputs(kUsage, stdout);
      return 0;
    }
    if (a == "--version") {
      std::printf("%s\n", version_line("palvold").c_str());
      return 0;
    }
    if (a != "--config" && a != "--check-config" && a != "--log-level") return usage_error("unknown argument \"" + a + "\"");
    if (i + 1 >= argc) return usage_error("option " + a + " needs a value");
    const std::string v = argv[++i];
    if (a == "--log-level") {
      o.level = palvol::parse_log_level(v);
      if (!o.level) return usage_error("option --log-level: expected error, warning, notice, info or debug, got \"" + v + "\"");
    } else {
      (a == "--config" ? o.config : o.check) = v;
    }
  }
  if (o.config.has_value() == o.check.has_value()) return usage_error("give one of --config FILE and --check-config FILE");
  return o;
}

}  // namespace
}  // namespace palvol::daemon

int main(int argc, char** argv) {
  using namespace palvol::daemon;
  palvol::set_log_identity("palvold");
  const auto parsed = parse_options(argc, argv);
  if (const int* code = std::get_if<int>(&parsed)) return *code;
  const Options& o = std::get<Options>(parsed);
  if (o.check) {
    if (o.level) palvol::set_log_level(*o.level);
    return check_config(*o.check);
  }
  return run(*o.config, o.level);
}
