// The daemon's hardware path end to end, in one process, with every backend's own code running
// against emulated boundaries: the configuration file -> assembly -> ArchFrameSource -> V4L2 backend over
// the fake V4L2 devices (tests/emul/fake_v4l2.cpp, at the open/ioctl/mmap/poll layer) ->
// streaming threads and rings -> trigger-time selection; the light barrier over the emulated
// libgpiod (tests/emul/fake_gpiod.cpp) -> the cycle -> the pipeline. The simulator renders what the
// cameras see: the load only in the frames within 20 ms of the barrier's edge, the empty floor in
// every other frame, so a wrong choice of frame measures nothing.
#include "assembly.hpp"
#include "config.hpp"
#include "cycle.hpp"
#include "journal.hpp"

#include "fake_gpiod.h"
#include "fake_v4l2.h"

#include "palvol/hal/arch.hpp"
#include "palvol/hal/calibration_file.hpp"
#include "palvol/hal/gpiod_trigger.hpp"
#include "palvol/hal/sim/renderer.hpp"
#include "palvol/hal/sim/scene.hpp"
#include "palvol/platform/clock.hpp"

#include <fcntl.h>
#include <gtest/gtest.h>
#include <linux/videodev2.h>
#include <unistd.h>

#include <atomic>
#include <cmath>
#include <fstream>
#include <sstream>
#include <thread>

using namespace palvol;
using namespace palvol::daemon;
using namespace std::chrono_literals;

namespace {

const std::filesystem::path kSource = PALVOL_SOURCE_DIR;
const char* const kNodes[3] = {"/dev/video10", "/dev/video11", "/dev/video12"};  // left, right, top (paper.toml order)
constexpr std::int64_t kMs = 1'000'000;

struct HardwarePath : ::testing::Test {
  std::filesystem::path dir;
  Arch arch = paper_arch();
  Capture loaded, empty;
  sim::Scene scene;

  void SetUp() override {
    dir = std::filesystem::temp_directory_path() /
          ("palvol-hw-" + std::to_string(::getpid()) + ::testing::UnitTest::GetInstance()->current_test_info()->name());
    std::filesystem::remove_all(dir);
    std::filesystem::create_directories(dir);
    arch.effects = SensorEffects::none();
    auto s = sim::load_scene(kSource / "etc/scenes/case09.json");
    ASSERT_TRUE(s) << s.error().message;
    scene = *s;
    loaded = sim::simulate(arch, scene, 1);
    empty = sim::simulate(arch, sim::Scene{}, 1);
    fake_v4l2_clear();
    static const std::uint32_t z16[] = {V4L2_PIX_FMT_Z16};
    for (std::size_t i = 0; i < 3; ++i) {
      const Intrinsics& k = arch.cameras[i].model.intrinsics;
      fake_v4l2_device_config c{};
      c.path = kNodes[i];
      c.formats = z16;
      c.format_count = 1;
      c.width = static_cast<std::uint32_t>(k.width);
      c.height = static_cast<std::uint32_t>(k.height);
      c.monotonic_timestamps = 1;
      ASSERT_EQ(fake_v4l2_add_device(&c), 0);
    }
    fake_gpiod_reset();
    ASSERT_EQ(fake_gpiod_add_chip("pinctrl-test", 32), 0);
  }
  void TearDown() override {
    fake_v4l2_clear();
    std::filesystem::remove_all(dir);
  }

  // A site's configuration as an engineer writes it, read by the daemon's own reader.
  DaemonConfig config(const std::string& extra = "", const std::string& calibration = "") {
    std::ofstream f(dir / "palvol.toml");
    f << "[camera]\nbackend = \"devices\"\narch_file = \"" << (kSource / "etc/arch/paper.toml").string() << "\"\n";
    const char* roles[3] = {"left", "right", "top"};
    for (int i = 0; i < 3; ++i)
      f << "[[camera.device]]\nrole = \"" << roles[i] << "\"\ndriver = \"v4l2\"\nnode = \"" << kNodes[i]
        << "\"\nformats = \"Z16\"\n";
    f << "[capture]\nring_frames = 8\nwindow_ms = 25\nmax_wait_ms = 80\n"
      << "[trigger]\nbackend = \"gpiod\"\nchip = \"gpiochip0\"\nline = 17\ndebounce_ms = 2\n"
      << "[calibration]\nfile = \"" << (calibration.empty() ? (kSource / "etc/arch/paper.toml").string() : calibration) << "\"\n"
      << "[journal]\npath = \"" << (dir / "journal.bin").string() << "\"\n"
      << "[modbus.tcp]\nport = 0\n"
      << extra;
    f.close();
    auto c = load_config(dir / "palvol.toml");
    EXPECT_TRUE(c) << c.error().message;
    return c ? *c : DaemonConfig{};
  }
};

// Pushes frames at 30 fps into the fake devices: camera i's timestamps are `skew[i]` behind the
// push time; a frame within 20 ms of `load_at` shows the load, every other the empty floor.
// `silent` cameras push nothing.
struct Feeder {
  std::atomic<bool> stop{false};
  std::thread thread;
  Feeder(const Capture& loaded, const Capture& empty, std::int64_t load_at, std::array<std::int64_t, 3> skew,
         std::uint32_t silent = 0) {
    thread = std::thread([&loaded, &empty, load_at, skew, silent, this] {
      while (!stop) {
        const std::int64_t now = monotonic_ns();
        for (std::size_t i = 0; i < 3; ++i) {
          if (silent & (1u << i)) continue;
          const std::int64_t ts = now - skew[i];
          const Capture& c = std::llabs(ts - load_at) < 20 * kMs ? loaded : empty;
          fake_v4l2_push_frame(kNodes[i], c.cameras[i].depth.data(), ts);
        }
        std::this_thread::sleep_for(33ms);
      }
    });
  }
  ~Feeder() {
    stop = true;
    thread.join();
  }
};

}  // namespace

TEST_F(HardwarePath, BarrierEdgeSelectsTheLoadedFramesAndTheCycleMeasuresThem) {
  const DaemonConfig cfg = config();
  auto source = assemble(cfg);
  ASSERT_TRUE(source) << source.error().message;
  ArchFrameSource& src = *source->source;
  // V4L2 delivers depth only: the source must tell the pipeline so.
  EXPECT_FALSE(src.geometry().cameras[0].has_color);
  ASSERT_TRUE(src.start());
  Trigger& trigger = *source->barrier;  // the gpiod barrier the configuration names
  ASSERT_TRUE(trigger.start());

  PipelineConfig pc = pipeline_config(*source);
  pc.edge_lost_pixels = 0.0f;  // noise-free frames lose no silhouette pixels (docs/pipeline.md)
  auto pipeline = Pipeline::create(src.geometry(), pc);
  ASSERT_TRUE(pipeline) << pipeline.error().message;
  auto journal = Journal::open(cfg.journal.path, 1 << 20, 2, JournalScan{});
  ASSERT_TRUE(journal);
  CycleOptions options;
  options.methods = method_bit(VolumeMethod::HeightMap);
  Cycle cycle(*pipeline, src, *journal, options, {}, Cycle::Clock::now());

  // The pallet breaks the barrier 400 ms from now; the cameras' clocks lag by 0, 7 and 3 ms.
  const std::int64_t edge = monotonic_ns() + 400 * kMs;
  Feeder feeder(loaded, empty, edge, {0, 7 * kMs, 3 * kMs});
  std::this_thread::sleep_until(std::chrono::steady_clock::time_point(std::chrono::nanoseconds(edge)));
  ASSERT_EQ(fake_gpiod_set_line(0, 17, 1, edge), 1);
  TriggerEvent ev{};
  ASSERT_EQ(trigger.wait(ev, 500ms), TriggerWait::Event);
  EXPECT_EQ(ev.kind, TriggerEvent::Kind::PalletPresent);
  EXPECT_EQ(ev.timestamp_ns, edge);  // the edge's own time, not when it was read
  cycle.trigger(ev.timestamp_ns);
  for (int i = 0; i < 20 && cycle.published() == nullptr; ++i) {
    cycle.step(Cycle::Clock::now());
    std::this_thread::sleep_for(10ms);
  }
  ASSERT_NE(cycle.published(), nullptr) << "fault " << fault_name(cycle.fault()) << " missing: " << src.last_missing();
  // Every camera's chosen frame is its one nearest to the edge, at most half a frame away.
  for (int i = 0; i < 3; ++i) EXPECT_LE(std::llabs(src.last_sync().chosen_ns[static_cast<std::size_t>(i)] - edge), 17 * kMs) << i;
  // What went through the devices, the rings and the choice is what the simulator rendered: the
  // published result is the one the same pipeline gives on the rendered frames directly.
  std::array<FrameView, 3> direct{};
  for (std::size_t i = 0; i < 3; ++i) {
    direct[i] = loaded.cameras[i].view();
    direct[i].color = {};  // depth only, as V4L2 delivers it
    direct[i].intensity = {};
  }
  auto reference = Pipeline::create(src.geometry(), pc);
  ASSERT_TRUE(reference);
  Measurement m;
  reference->measure(direct, method_bit(VolumeMethod::HeightMap), m);
  const JournalRecord& r = *cycle.published();
  EXPECT_EQ(r.volume_cm3, static_cast<std::uint32_t>(std::lround(m.result(VolumeMethod::HeightMap).volume_m3 * 1e6)));
  EXPECT_EQ(r.length_mm, static_cast<std::uint16_t>(std::lround(m.result(VolumeMethod::HeightMap).dims.length_m * 1000)));
  // ... and near the scene's truth. These noise-free, depth-only frames of case09 measure ~+5 %:
  // the deck estimate from a noise-free silhouette sits ~5 mm low, which the 0.8 x 0.3 m top
  // turns into that much volume; the exact check above is the one about the frames' journey.
  const double truth_cm3 = scene.truth.volume_m3 * 1e6;
  EXPECT_NEAR(r.volume_cm3, truth_cm3, truth_cm3 * 0.07);
  EXPECT_NEAR(r.length_mm, scene.truth.length_mm, 15);
  EXPECT_NEAR(r.width_mm, scene.truth.width_mm, 15);
  EXPECT_NEAR(r.height_mm, scene.truth.height_mm, 15);
  trigger.stop();
  src.stop();
}

TEST_F(HardwarePath, SilentCameraMakesTheCaptureIncompleteAndIsNamed) {
  const DaemonConfig cfg = config();
  auto source = assemble(cfg);
  ASSERT_TRUE(source) << source.error().message;
  ArchFrameSource& src = *source->source;
  ASSERT_TRUE(src.start());
  const std::int64_t edge = monotonic_ns() + 300 * kMs;
  {
    Feeder feeder(loaded, empty, edge, {0, 0, 0}, /*silent: top*/ 1u << 2);
    // Soon after the edge: the rings (8 frames, 267 ms) still hold the frames around it.
    std::this_thread::sleep_until(std::chrono::steady_clock::time_point(std::chrono::nanoseconds(edge + 60 * kMs)));
    // The top camera has never sent a frame: it is missing before any trigger.
    EXPECT_EQ(src.check(), FaultCode::CameraMissing);
    std::array<FrameView, 3> frames{};
    EXPECT_EQ(src.capture(frames, edge), FaultCode::CaptureIncomplete);
    EXPECT_STREQ(src.last_missing(), "top");
    EXPECT_TRUE(src.last_sync().missing_mask == (1u << 2));
  }
  src.stop();
}

TEST_F(HardwarePath, UnpluggedCameraIsAFaultThatClearsWhenItReturns) {
  const DaemonConfig cfg = config();
  auto source = assemble(cfg);
  ASSERT_TRUE(source) << source.error().message;
  ArchFrameSource& src = *source->source;
  ASSERT_TRUE(src.start());
  Feeder feeder(loaded, empty, 0, {0, 0, 0});
  std::this_thread::sleep_for(300ms);
  EXPECT_EQ(src.check(), FaultCode::None);
  ASSERT_EQ(fake_v4l2_unplug(kNodes[1]), 0);
  bool missing = false;
  for (int i = 0; i < 40 && !missing; ++i, std::this_thread::sleep_for(50ms)) missing = src.check() == FaultCode::CameraMissing;
  EXPECT_TRUE(missing);
  EXPECT_EQ(src.stream(1).status(), CameraStatus::Disconnected);
  ASSERT_EQ(fake_v4l2_replug(kNodes[1], nullptr), 0);
  // The backend reopens at most once a second; then frames flow again.
  bool back = false;
  for (int i = 0; i < 60 && !back; ++i, std::this_thread::sleep_for(50ms)) back = src.check() == FaultCode::None;
  EXPECT_TRUE(back);
  src.stop();
}

TEST_F(HardwarePath, ConfigurationMistakesAreNamed) {
  // A device whose role is not a camera of the arch.
  {
    std::ofstream f(dir / "bad.toml");
    f << "[camera]\nbackend = \"devices\"\narch_file = \"" << (kSource / "etc/arch/paper.toml").string() << "\"\n"
      << "[[camera.device]]\nrole = \"front\"\nnode = \"/dev/video10\"\n"
      << "[calibration]\nfile = \"x.json\"\n[journal]\npath = \"" << (dir / "j.bin").string() << "\"\n[modbus.tcp]\nport = 0\n";
  }
  auto c = load_config(dir / "bad.toml");
  ASSERT_TRUE(c) << c.error().message;
  auto s = assemble(*c);
  ASSERT_FALSE(s);
  EXPECT_NE(s.error().message.find("role \"front\": expected a camera of"), std::string::npos) << s.error().message;
  // A camera of the arch without a device.
  {
    std::ofstream f(dir / "bad2.toml");
    f << "[camera]\nbackend = \"devices\"\narch_file = \"" << (kSource / "etc/arch/paper.toml").string() << "\"\n"
      << "[[camera.device]]\nrole = \"left\"\nnode = \"/dev/video10\"\n"
      << "[calibration]\nfile = \"x.json\"\n[journal]\npath = \"" << (dir / "j.bin").string() << "\"\n[modbus.tcp]\nport = 0\n";
  }
  c = load_config(dir / "bad2.toml");
  ASSERT_TRUE(c) << c.error().message;
  s = assemble(*c);
  ASSERT_FALSE(s);
  EXPECT_NE(s.error().message.find("with role = \"right\""), std::string::npos) << s.error().message;
  // Neither a USB identity nor a node: the reader says which keys it wants, with the line.
  {
    std::ofstream f(dir / "bad3.toml");
    f << "[camera]\nbackend = \"devices\"\narch_file = \"" << (kSource / "etc/arch/paper.toml").string() << "\"\n"
      << "[[camera.device]]\nrole = \"left\"\n"
      << "[calibration]\nfile = \"x.json\"\n[journal]\npath = \"" << (dir / "j.bin").string() << "\"\n[modbus.tcp]\nport = 0\n";
  }
  c = load_config(dir / "bad3.toml");
  ASSERT_FALSE(c);
  EXPECT_NE(c.error().message.find("bad3.toml:"), std::string::npos) << c.error().message;
  EXPECT_NE(c.error().message.find("expected exactly one of usb_serial, usb_port"), std::string::npos) << c.error().message;
}

// The site's calibration (palvol calibrate's JSON): missing = fault 3; once written, its poses are
// handed to the pipeline before the next measurement; a broken one is fault 3 again.
TEST_F(HardwarePath, CalibrationFileIsAppliedWhenItAppearsAndRefusedWhenBroken) {
  const auto cal_path = dir / "calibration.json";
  const DaemonConfig cfg = config("", cal_path.string());
  auto source = assemble(cfg);
  ASSERT_TRUE(source) << source.error().message;
  ArchFrameSource& src = *source->source;
  ASSERT_TRUE(src.start());
  Feeder feeder(loaded, empty, 0, {0, 0, 0});
  std::this_thread::sleep_for(200ms);
  EXPECT_EQ(src.check(), FaultCode::CalibrationMissing);
  ArchGeometry g;
  EXPECT_FALSE(src.take_geometry(g));
  // Commissioning moved every camera 10 mm along x.
  calib::Calibration cal;
  cal.method = "manual";
  cal.reference = "top";
  for (const auto& cam : arch.cameras) {
    calib::CameraCalibration cc;
    cc.name = cam.model.name;
    cc.camera_to_world = Eigen::Translation3d(0.010, 0, 0) * cam.model.camera_to_world;
    cc.reference = cc.name == "top";
    cal.cameras.push_back(cc);
  }
  ASSERT_TRUE(calib::write_calibration(cal_path, cal));
  EXPECT_EQ(src.check(), FaultCode::None);
  ASSERT_TRUE(src.take_geometry(g));
  EXPECT_FALSE(src.take_geometry(g));  // once per change
  for (int i = 0; i < 3; ++i)
    EXPECT_NEAR((g.cameras[static_cast<std::size_t>(i)].camera_to_world.translation() -
                 arch.cameras[static_cast<std::size_t>(i)].model.camera_to_world.translation())
                    .x(),
                0.010, 1e-9);
  EXPECT_NE(src.calibration_id(), 0u);
  // A broken file (a half-written copy by hand) stops the measuring until it is fixed; the
  // calibration in force keeps its identity meanwhile.
  const std::uint32_t first_id = src.calibration_id();
  std::this_thread::sleep_for(20ms);  // a new mtime
  { std::ofstream(cal_path) << "{ \"format\": \"palvol-calibration/1\", "; }
  {
    // Its reason is logged once, not at every check while it stays broken.
    const auto log_path = dir / "stderr.log";
    const int saved = ::dup(STDERR_FILENO), to = ::open(log_path.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0600);
    ASSERT_GE(to, 0);
    ::dup2(to, STDERR_FILENO);
    for (int i = 0; i < 3; ++i) EXPECT_EQ(src.check(), FaultCode::CalibrationMissing);
    ::dup2(saved, STDERR_FILENO);
    ::close(to);
    ::close(saved);
    std::stringstream text;
    text << std::ifstream(log_path).rdbuf();
    const std::string t = text.str();
    std::size_t lines = 0;
    for (std::size_t at = 0; (at = t.find("measuring waits for a valid calibration", at)) != std::string::npos; ++at) ++lines;
    EXPECT_EQ(lines, 1u) << t;
    EXPECT_NE(t.find(cal_path.string() + ": invalid JSON"), std::string::npos) << t;
    EXPECT_EQ(t.find(cal_path.string() + ": " + cal_path.string()), std::string::npos) << t;
  }
  EXPECT_FALSE(src.take_geometry(g));
  EXPECT_EQ(src.calibration_id(), first_id);
  // Written whole (the copy finished, 20 mm now): the fault clears by itself, the new poses and
  // identity apply.
  std::this_thread::sleep_for(20ms);
  for (auto& cc : cal.cameras) cc.camera_to_world = Eigen::Translation3d(0.010, 0, 0) * cc.camera_to_world;
  ASSERT_TRUE(calib::write_calibration(cal_path, cal));
  EXPECT_EQ(src.check(), FaultCode::None);
  ASSERT_TRUE(src.take_geometry(g));
  EXPECT_NEAR((g.cameras[0].camera_to_world.translation() - arch.cameras[0].model.camera_to_world.translation()).x(), 0.020,
              1e-9);
  EXPECT_NE(src.calibration_id(), first_id);
  src.stop();
}

TEST_F(HardwarePath, ACalibrationThatWouldNeverBeAppliedIsRefused) {
  auto other = dir / "site-calibration.toml";
  std::filesystem::copy_file(kSource / "etc/arch/paper.toml", other);
  const DaemonConfig cfg = config("", other.string());
  auto s = assemble(cfg);
  ASSERT_FALSE(s);
  EXPECT_NE(s.error().message.find("calibration.file: expected the calibration `palvol calibrate` writes (.json)"),
            std::string::npos)
      << s.error().message;
}
