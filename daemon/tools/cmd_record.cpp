// palvol record: captures from whatever cameras a palvold configuration names (real devices, a
// replay, or the simulated arch), written as capture directories (docs/capture-format.md), for
// commissioning, for bug reports, and for re-running a day through `[camera] backend = "replay"`.
#include "cli.hpp"

#include "config.hpp"
#include "device_source.hpp"
#include "sim_source.hpp"

#include "palvol/hal/capture.hpp"
#include "palvol/platform/clock.hpp"

#include <cstdio>
#include <iostream>
#include <thread>

namespace palvol::cli {

int cmd_record(const std::vector<std::string>& argv) {
  Args args(argv, {"config", "out", "count", "interval-ms"}, {});
  auto count = args.integer("count", 1, 1, 100000);
  auto interval = args.integer("interval-ms", 1000, 0, 3'600'000);
  if (args.error() || !args.positional().empty() || !args.value("config") || !args.value("out") || !count || !interval) {
    if (args.error()) std::cerr << "palvol record: " << args.error()->message << "\n";
    if (!count) std::cerr << "palvol record: " << count.error().message << "\n";
    if (!interval) std::cerr << "palvol record: " << interval.error().message << "\n";
    std::cerr << "usage: palvol record --config FILE --out DIR [--count N] [--interval-ms MS]\n"
                 "  writes DIR/seq-0001 ... one capture per frame set, from the cameras FILE (palvold's) names\n";
    return 2;
  }
  const std::filesystem::path out = *args.value("out");
  auto config = daemon::load_config(*args.value("config"));
  if (!config) {
    std::cerr << "palvol record: " << config.error().message << "\n";
    return 2;
  }
  std::unique_ptr<daemon::SimFrameSource> sim;
  std::unique_ptr<daemon::DeviceFrameSource> devices;
  int cameras = 0;
  if (config->camera.backend == "sim") {
    auto s = daemon::SimFrameSource::create(config->camera, config->calibration);
    if (!s) {
      std::cerr << "palvol record: " << s.error().message << "\n";
      return 2;
    }
    sim = std::make_unique<daemon::SimFrameSource>(std::move(*s));
    cameras = sim->geometry().camera_count;
  } else {
    auto s = daemon::DeviceFrameSource::create(*config);
    if (!s) {
      std::cerr << "palvol record: " << s.error().message << "\n";
      return 2;
    }
    devices = std::move(*s);
    if (auto r = devices->start(); !r) {
      std::cerr << "palvol record: " << r.error().message << "\n";
      return 1;
    }
    cameras = devices->camera_count();
    // Every camera must be streaming before the first set: wait up to 5 s, then say which is not.
    const std::int64_t until = monotonic_ns() + 5'000'000'000;
    while (devices->check() == daemon::FaultCode::CameraMissing && monotonic_ns() < until)
      std::this_thread::sleep_for(std::chrono::milliseconds(20));
    if (devices->check() == daemon::FaultCode::CameraMissing) {
      for (int i = 0; i < cameras; ++i)
        std::cerr << "palvol record: camera " << devices->stream(i).model().name << ": "
                  << camera_status_name(devices->stream(i).status()) << ", " << devices->stream(i).counters().frames << " frames\n";
      std::cerr << "palvol record: not every camera is streaming (palvol devices lists what is attached)\n";
      return 1;
    }
  }
  std::vector<FrameView> frames(static_cast<std::size_t>(cameras));
  for (long k = 1; k <= *count; ++k) {
    const std::int64_t now = monotonic_ns();
    const daemon::FaultCode f = sim ? sim->capture(frames, now) : devices->capture(frames, now);
    if (f != daemon::FaultCode::None) {
      std::cerr << "palvol record: set " << k << ": " << daemon::fault_name(f)
                << (devices && f == daemon::FaultCode::CaptureIncomplete ? std::string(" (no frame from ") + devices->last_missing() + ")" : "")
                << "\n";
      return 1;
    }
    char name[32];
    std::snprintf(name, sizeof name, "seq-%04ld", k);
    Capture c = sim ? sim->last_capture() : devices->last_capture();
    c.timestamp_ns = now;
    c.truth.reset();  // a recording knows no truth (the simulator's scene is not what was recorded)
    if (auto w = write_capture(c, out / name); !w) {
      std::cerr << "palvol record: " << w.error().message << "\n";
      return 1;
    }
    std::cout << (out / name).string() << "\n";
    if (k < *count) std::this_thread::sleep_for(std::chrono::milliseconds(*interval));
  }
  if (devices) devices->stop();
  return 0;
}

}  // namespace palvol::cli
