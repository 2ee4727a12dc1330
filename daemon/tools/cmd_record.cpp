// palvol record: captures from whatever cameras a palvold configuration names (real devices, a
// replay, or the simulated arch), written as capture directories (docs/capture-format.md), for
// commissioning, for bug reports, and for re-running a day through `[camera] backend = "replay"`.
// The arch is assembled exactly as palvold assembles it; each set is taken by the software
// trigger, through the same frame choice (on the simulated arch that brings the next pallet).
#include "cli.hpp"

#include "assembly.hpp"

#include "palvol/hal/capture.hpp"
#include "palvol/platform/clock.hpp"

#include <iostream>
#include <thread>

namespace palvol::cli {

namespace {

// Every camera must be streaming before the first set: wait up to 5 s, then say which is not.
bool wait_for_cameras(daemon::ArchFrameSource& source) {
  const std::int64_t until = monotonic_ns() + 5'000'000'000;
  while (source.check() == daemon::FaultCode::CameraMissing && monotonic_ns() < until)
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  if (source.check() != daemon::FaultCode::CameraMissing) return true;
  for (int i = 0; i < source.camera_count(); ++i)
    std::cerr << "palvol record: camera " << source.stream(i).model().name << ": "
              << camera_status_name(source.stream(i).status()) << ", " << source.stream(i).counters().frames << " frames\n";
  std::cerr << "palvol record: not every camera is streaming (palvol devices lists what is attached)\n";
  return false;
}

// The software trigger's event: when the frame set is to be taken (at once with real cameras; on
// the simulated arch once the pallet it brought is in place). 0 when none came within 10 s.
std::int64_t triggered(SoftwareTrigger& trigger) {
  if (!trigger.fire(TriggerEvent::Kind::PalletPresent)) return 0;
  TriggerEvent ev{};
  return trigger.wait(ev, std::chrono::seconds(10)) == TriggerWait::Event ? ev.timestamp_ns : 0;
}

const Command kRecord{"palvol record",
                      "usage: palvol record --config FILE --out DIR [--count N] [--interval-ms MS]\n"
                      "  writes DIR/seq-00000001 ... one capture per frame set, from the cameras FILE (palvold's) names\n"
                      "  --count N         frame sets to take (1)\n"
                      "  --interval-ms MS  pause between sets (1000)\n",
                      {"config", "out", "count", "interval-ms"}};

}  // namespace

int cmd_record(const std::vector<std::string>& argv) {
  const Args args(kRecord, argv);
  if (auto code = args.exit_now()) return *code;
  if (!args.positional().empty()) return args.usage_error("unexpected argument \"" + args.positional()[0] + "\"");
  if (!args.value("config") || !args.value("out")) return args.usage_error("needs --config FILE and --out DIR");
  auto count = args.integer("count", 1, 1, 100000);
  if (!count) return args.bad(count.error());
  auto interval = args.integer("interval-ms", 1000, 0, 3'600'000);
  if (!interval) return args.bad(interval.error());
  const std::filesystem::path out = *args.value("out");
  auto a = daemon::assemble(std::filesystem::path(*args.value("config")));
  if (!a) return args.bad(a.error());
  if (auto ok = prepare_output_dir(out.string(), "out"); !ok) return args.bad(ok.error());
  daemon::ArchFrameSource& source = *a->source;
  if (auto r = a->software->start(); !r) {
    std::cerr << "palvol record: " << r.error().message << "\n";
    return 1;
  }
  if (auto r = source.start(); !r) {
    std::cerr << "palvol record: " << r.error().message << "\n";
    return 1;
  }
  if (!wait_for_cameras(source)) return 1;
  std::vector<FrameView> frames(static_cast<std::size_t>(source.camera_count()));
  for (long k = 1; k <= *count; ++k) {
    const std::int64_t at = triggered(*a->software);
    const daemon::FaultCode f = at == 0 ? daemon::FaultCode::CaptureIncomplete : source.capture(frames, at);
    if (f != daemon::FaultCode::None) {
      std::cerr << "palvol record: set " << k << ": " << daemon::fault_name(f)
                << (at == 0                                     ? " (the trigger brought nothing)"
                    : f == daemon::FaultCode::CaptureIncomplete ? std::string(" (no frame from ") + source.last_missing() + ")"
                                                                : "")
                << "\n";
      return 1;
    }
    const std::string name = sequence_dir_name(static_cast<std::uint32_t>(k));
    Capture c = source.last_capture();
    c.timestamp_ns = at;
    c.truth.reset();  // a recording knows no truth (on the simulated arch, what was recorded is its frames)
    if (auto w = write_capture(c, out / name); !w) {
      std::cerr << "palvol record: " << w.error().message << "\n";
      return 1;
    }
    std::cout << (out / name).string() << "\n";
    if (k < *count) std::this_thread::sleep_for(std::chrono::milliseconds(*interval));
  }
  source.stop();
  a->software->stop();
  return 0;
}

}  // namespace palvol::cli
