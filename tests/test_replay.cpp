// Replay (hal/replay): captures written by the simulator come back through the camera interface
// with the simulator's pixels, in name order, looping or stopping, all cameras on the same
// capture, timestamps spaced by the rate; bad sets are refused naming the file and the camera;
// grab() allocates nothing, preloaded or streamed through the loader thread.
#include "palvol/hal/replay/replay.hpp"
#include "palvol/hal/sim/renderer.hpp"
#include "palvol/platform/clock.hpp"

#include <gtest/gtest.h>

#include <unistd.h>
#include <atomic>
#include <cstdlib>
#include <filesystem>
#include <new>

#include "alloc_counter.hpp"

namespace palvol::replay {
namespace {

namespace fs = std::filesystem;
using namespace std::chrono_literals;

const fs::path kScenes = fs::path(PALVOL_SOURCE_DIR) / "etc" / "scenes";

fs::path make_temp_dir() {
  std::string tmpl = (fs::temp_directory_path() / "palvol-replay-XXXXXX").string();
  EXPECT_NE(mkdtemp(tmpl.data()), nullptr);
  return tmpl;
}

Capture render(const Arch& arch, const char* scene_file, std::uint64_t seed) {
  auto scene = sim::load_scene(kScenes / scene_file);
  EXPECT_TRUE(scene);
  return sim::simulate(arch, *scene, seed);
}

// Three captures of different scenes, written as c00, c01, c02 (last first: the order comes
// from the names), once for the whole binary; removed at exit.
struct RecordedSet {
  fs::path root = make_temp_dir();
  std::vector<Capture> captures;
  RecordedSet() {
    const char* scenes[] = {"case09.json", "case01.json", "case14.json"};
    for (int i = 2; i >= 0; --i) {
      Capture c = render(paper_arch(), scenes[i], static_cast<std::uint64_t>(i + 1));
      EXPECT_TRUE(write_capture(c, root / ("c0" + std::to_string(i))));
      captures.insert(captures.begin(), std::move(c));
    }
  }
  ~RecordedSet() { fs::remove_all(root); }
};
const RecordedSet& recorded() {
  static const RecordedSet set;
  return set;
}
const Capture& capture(std::size_t k) { return recorded().captures[k % 3]; }

// Param: preloaded (true) or streamed through the loader's double buffer (false).
class Replay : public ::testing::TestWithParam<bool> {
 protected:
  ReplaySettings settings() const {
    ReplaySettings s;
    s.path = recorded().root;
    s.preload_limit_bytes = GetParam() ? std::size_t{1} << 30 : 0;
    return s;
  }
};

struct Started {
  std::unique_ptr<ReplayArch> arch;
  std::vector<std::unique_ptr<DepthCamera>> cams;
  std::vector<FrameBuffer> bufs;
};

Started start(const ReplaySettings& s) {
  Started r;
  auto a = ReplayArch::open(s);
  EXPECT_TRUE(a) << (a ? "" : a.error().message);
  if (!a) return r;
  r.arch = std::move(*a);
  r.cams = r.arch->cameras();
  for (auto& c : r.cams) {
    EXPECT_TRUE(c->start());
    r.bufs.push_back(make_frame_buffer(c->model()));
  }
  return r;
}

void expect_frame_of(const FrameBuffer& f, const CameraCapture& want) {
  EXPECT_EQ(f.depth, want.depth) << want.model.name;
  EXPECT_EQ(f.intensity, want.intensity) << want.model.name;
  ASSERT_EQ(f.color.size(), want.color.size()) << want.model.name;
  for (std::size_t p = 0; p < f.color.size(); p += 97) {
    EXPECT_EQ(f.color[p].r, want.color[p].r);
    EXPECT_EQ(f.color[p].b, want.color[p].b);
  }
}

TEST_P(Replay, PlaysTheCapturesInNameOrderThenLoopsAllCamerasTogether) {
  Started r = start(settings());
  ASSERT_TRUE(r.arch);
  EXPECT_EQ(r.arch->preloaded(), GetParam());
  ASSERT_EQ(r.arch->capture_count(), 3u);
  ASSERT_EQ(r.cams.size(), 3u);
  std::int64_t previous = 0;
  for (std::size_t k = 0; k < 7; ++k) {
    SCOPED_TRACE(k);
    for (std::size_t c = 0; c < 3; ++c) {
      ASSERT_EQ(r.cams[c]->grab(r.bufs[c], 2000ms), CameraStatus::Ok);
      expect_frame_of(r.bufs[c], capture(k).cameras[c]);
    }
    // One time per capture for all cameras, plus each camera's recorded skew behind the first.
    for (std::size_t c = 1; c < 3; ++c) {
      const std::int64_t recorded = *capture(k).cameras[c].timestamp_ns - *capture(k).cameras[0].timestamp_ns;
      EXPECT_EQ(r.bufs[c].timestamp_ns - r.bufs[0].timestamp_ns, recorded);
    }
    EXPECT_GT(r.bufs[0].timestamp_ns, previous);
    EXPECT_LE(r.bufs[0].timestamp_ns, monotonic_ns());
    previous = r.bufs[0].timestamp_ns;
  }
  EXPECT_FALSE(r.arch->finished());
  EXPECT_EQ(r.cams[1]->health().frames, 7u);
}

TEST_P(Replay, ACameraRunsAtMostOneCaptureAheadOfTheOthers) {
  Started r = start(settings());
  ASSERT_TRUE(r.arch);
  ASSERT_EQ(r.cams[0]->grab(r.bufs[0], 2000ms), CameraStatus::Ok);
  ASSERT_EQ(r.cams[0]->grab(r.bufs[0], 2000ms), CameraStatus::Ok);
  expect_frame_of(r.bufs[0], capture(1).cameras[0]);
  EXPECT_EQ(r.cams[0]->grab(r.bufs[0], 30ms), CameraStatus::Timeout);  // "right" and "top" still at 0
  for (std::size_t c = 1; c < 3; ++c) {
    ASSERT_EQ(r.cams[c]->grab(r.bufs[c], 2000ms), CameraStatus::Ok);
    expect_frame_of(r.bufs[c], capture(0).cameras[c]);
  }
  ASSERT_EQ(r.cams[0]->grab(r.bufs[0], 2000ms), CameraStatus::Ok);
  expect_frame_of(r.bufs[0], capture(2).cameras[0]);
}

TEST_P(Replay, StopsAtTheEndWhenNotLooping) {
  ReplaySettings s = settings();
  s.loop = false;
  Started r = start(s);
  ASSERT_TRUE(r.arch);
  for (std::size_t k = 0; k < 3; ++k)
    for (std::size_t c = 0; c < 3; ++c) {
      ASSERT_EQ(r.cams[c]->grab(r.bufs[c], 2000ms), CameraStatus::Ok);
      expect_frame_of(r.bufs[c], capture(k).cameras[c]);
    }
  EXPECT_TRUE(r.arch->finished());
  const auto t0 = std::chrono::steady_clock::now();
  EXPECT_EQ(r.cams[2]->grab(r.bufs[2], 40ms), CameraStatus::Timeout);
  EXPECT_GE(std::chrono::steady_clock::now() - t0, 40ms);
}

TEST_P(Replay, TimestampsAreSpacedByTheRateOnTheMonotonicClock) {
  ReplaySettings s = settings();
  // 200 ms: long enough for the loader to decode a capture ahead even under qemu-aarch64 (where
  // the streamed set's first PNG decode took over 500 ms and a 50 ms rate made grabs skip slots).
  s.rate_fps = 5;
  const std::int64_t period = 200'000'000;
  auto opened = ReplayArch::open(s);
  ASSERT_TRUE(opened);
  Started r;
  r.arch = std::move(*opened);
  r.cams = r.arch->cameras();
  // Slot 0 begins at the first start(), just after `before`: slot k's time lies k periods later.
  const std::int64_t before = monotonic_ns();
  for (auto& c : r.cams) {
    ASSERT_TRUE(c->start());
    r.bufs.push_back(make_frame_buffer(c->model()));
  }
  std::vector<std::vector<std::int64_t>> ts(3);
  for (int k = 0; k < 6; ++k)
    for (std::size_t c = 0; c < 3; ++c) {
      ASSERT_EQ(r.cams[c]->grab(r.bufs[c], 3000ms), CameraStatus::Ok);
      const std::int64_t at = monotonic_ns();
      ts[c].push_back(r.bufs[c].timestamp_ns - (*capture(0).cameras[c].timestamp_ns - capture(0).timestamp_ns));
      EXPECT_GE(ts[c].back(), before);
      EXPECT_LE(ts[c].back(), at);  // a slot's frame is delivered once its time has come
      // The capture follows from the slot the timestamp falls in (a slow loader may make the
      // first grab skip slots: the time, not the count of grabs, decides).
      const auto slot = static_cast<std::size_t>((ts[c].back() - before) / period);
      expect_frame_of(r.bufs[c], capture(slot).cameras[c]);
    }
  int exact = 0;
  for (std::size_t c = 0; c < 3; ++c)
    for (std::size_t k = 1; k < ts[c].size(); ++k) {
      const std::int64_t d = ts[c][k] - ts[c][k - 1];
      EXPECT_GT(d, 0);
      EXPECT_EQ(d % period, 0);  // a camera that fell behind skips whole slots
      exact += d == period ? 1 : 0;
    }
  EXPECT_GE(exact, 12);  // of 15 (a loaded machine may make a grab miss a slot)
}

TEST_P(Replay, GrabDoesNotAllocate) {
  Started r = start(settings());
  ASSERT_TRUE(r.arch);
  int ok = 0;
  long allocations = 0;
  {
    // The grabbing thread only: the loader thread decodes PNGs (libpng allocates), off the grab path.
    const palvol::testing::AllocationCounter count;
    for (int k = 0; k < 5; ++k)
      for (std::size_t c = 0; c < 3; ++c) ok += r.cams[c]->grab(r.bufs[c], 2000ms) == CameraStatus::Ok ? 1 : 0;
    allocations = count.count();
  }
  EXPECT_EQ(ok, 15);
  EXPECT_EQ(allocations, 0);
}

INSTANTIATE_TEST_SUITE_P(, Replay, ::testing::Values(true, false),
                         [](const ::testing::TestParamInfo<bool>& p) { return p.param ? "Preloaded" : "Streamed"; });

TEST(ReplayArch, GeometryIsTheFirstCapturesArch) {
  ReplaySettings s;
  s.path = recorded().root;
  auto a = ReplayArch::open(s);
  ASSERT_TRUE(a);
  const ArchGeometry want = *paper_arch().geometry();
  const ArchGeometry& g = (*a)->geometry();
  ASSERT_EQ(g.camera_count, want.camera_count);
  for (int i = 0; i < g.camera_count; ++i) {
    const auto u = static_cast<std::size_t>(i);
    EXPECT_EQ(g.cameras[u].name, want.cameras[u].name);
    EXPECT_EQ(g.cameras[u].intrinsics.width, want.cameras[u].intrinsics.width);
    EXPECT_DOUBLE_EQ(g.cameras[u].intrinsics.fx, want.cameras[u].intrinsics.fx);
    EXPECT_TRUE(g.cameras[u].camera_to_world.isApprox(want.cameras[u].camera_to_world, 1e-12));
    EXPECT_EQ(g.cameras[u].has_color, want.cameras[u].has_color);
  }
  EXPECT_NEAR(g.ground.coeffs[2], 1.0, 1e-12);
}

TEST(ReplayArch, OneCaptureDirectoryIsASetOfOne) {
  ReplaySettings s;
  s.path = recorded().root / "c01";
  Started r = start(s);
  ASSERT_TRUE(r.arch);
  EXPECT_EQ(r.arch->capture_count(), 1u);
  for (int k = 0; k < 2; ++k) {
    ASSERT_EQ(r.cams[2]->grab(r.bufs[2], 2000ms), CameraStatus::Ok);
    expect_frame_of(r.bufs[2], capture(1).cameras[2]);
    for (std::size_t c = 0; c < 2; ++c) ASSERT_EQ(r.cams[c]->grab(r.bufs[c], 2000ms), CameraStatus::Ok);
  }
}

TEST(ReplayRefusal, MismatchedCapturesNameTheFileAndTheCamera) {
  const fs::path dir = make_temp_dir();
  ASSERT_TRUE(write_capture(render(paper_arch(), "case01.json", 1), dir / "a"));
  // "top" at a quarter of the resolution in the second capture.
  Arch smaller = paper_arch();
  smaller.cameras[2].model.intrinsics = intrinsics_from_fov(88, 72, 43.6, 34.6);
  ASSERT_TRUE(write_capture(render(smaller, "case01.json", 2), dir / "b"));
  ReplaySettings s;
  s.path = dir;
  auto a = ReplayArch::open(s);
  ASSERT_FALSE(a);
  const std::string& msg = a.error().message;
  EXPECT_NE(msg.find((dir / "b" / "capture.json").string()), std::string::npos) << msg;
  EXPECT_NE(msg.find("'top'"), std::string::npos) << msg;
  EXPECT_NE(msg.find("88x72"), std::string::npos) << msg;
  EXPECT_NE(msg.find("176x144"), std::string::npos) << msg;

  // A camera missing by name.
  fs::remove_all(dir / "b");
  Capture renamed = render(paper_arch(), "case01.json", 3);
  renamed.cameras[1].model.name = "right2";
  ASSERT_TRUE(write_capture(renamed, dir / "b"));
  a = ReplayArch::open(s);
  ASSERT_FALSE(a);
  EXPECT_NE(a.error().message.find((dir / "b" / "capture.json").string()), std::string::npos) << a.error().message;
  EXPECT_NE(a.error().message.find("no camera 'right'"), std::string::npos) << a.error().message;
  fs::remove_all(dir);
}

TEST(ReplayRefusal, AMissingOrEmptyDirectoryIsRefused) {
  ReplaySettings s;
  s.path = "/nonexistent/palvol-replay";
  auto a = ReplayArch::open(s);
  ASSERT_FALSE(a);
  EXPECT_NE(a.error().message.find("/nonexistent/palvol-replay: no such directory"), std::string::npos) << a.error().message;
  const fs::path empty = make_temp_dir();
  s.path = empty;
  a = ReplayArch::open(s);
  ASSERT_FALSE(a);
  EXPECT_NE(a.error().message.find(empty.string() + ": no captures"), std::string::npos) << a.error().message;
  s.rate_fps = -1;
  EXPECT_FALSE(ReplayArch::open(s));
  fs::remove_all(empty);
}

}  // namespace
}  // namespace palvol::replay
