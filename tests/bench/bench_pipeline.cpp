// Benchmark of Pipeline::measure on the paper's 15 cases (etc/scenes/case*.json), each rendered
// once by the simulated arch (paper_arch(), seed 1). Reports per-stage times (from
// Measurement::times) as counters and the heap allocations a measurement makes after the first
// (warm-up) measurement: pipeline.hpp promises none.
//
// Allocations are counted by the tests' counter (tests/alloc_counter.hpp: the C allocation
// functions interposed, operator new included); only those the measuring thread makes while
// measure() runs are counted.
//
// PALVOL_ALLOC_TRACE=1 records the backtraces of the first allocations counted after warm-up and
// prints them, symbolised with addr2line, at exit.
//
//   bench_pipeline [--benchmark_filter=...] [--benchmark_min_time=0.01] [--benchmark_repetitions=N]

#include "palvol/base/numeric.hpp"
#include "palvol/hal/arch.hpp"
#include "palvol/hal/sim/renderer.hpp"
#include "palvol/hal/sim/scene.hpp"
#include "palvol/pipeline/pipeline.hpp"

#include "alloc_counter.hpp"

#include <benchmark/benchmark.h>
#include <sys/resource.h>
#include <unistd.h>

#include <algorithm>
#include <array>
#include <atomic>
#include <cerrno>
#include <chrono>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <new>
#include <optional>
#include <string>
#include <thread>
#include <vector>

// ---------------------------------------------------------------------------------------------
// The cases and the pipeline.

namespace {

using namespace palvol;

struct Case {
  std::string name;
  Capture capture;
  std::vector<FrameView> frames;
};

std::vector<Case> g_cases;
std::optional<Pipeline> g_pipeline;

// Per-measurement samples of the all-methods benchmark, for the medians printed at the end.
struct Sample {
  StageTimes times;
  std::array<float, kMethodCount> method_ms;
  bool valid;
};
std::vector<Sample> g_samples;
std::array<std::vector<float>, kMethodCount> g_method_samples;  // BM_MeasureMethod: the method's own time
std::array<std::vector<float>, kMethodCount> g_method_totals;   // ... and the whole measurement's
constexpr std::size_t kMaxSamples = 200'000;

std::uint64_t g_counted_allocations = 0;   // after warm-up
std::uint64_t g_counted_measurements = 0;  // after warm-up
std::uint64_t g_warmup_allocations = 0;
bool g_trace = false;  // PALVOL_ALLOC_TRACE=1

// One measurement, with the allocations it makes counted.
void measure_counted(const Case& c, MethodMask methods, Measurement& out, std::uint64_t& allocs) {
  long counted = 0;
  {
    const palvol::testing::AllocationCounter count;
    g_pipeline->measure(c.frames, methods, out);
    counted = count.count();
  }
  allocs += static_cast<std::uint64_t>(counted);
  benchmark::DoNotOptimize(out);
  benchmark::ClobberMemory();
}

void set_stage_counters(benchmark::State& state, const StageTimes& sum, const std::array<double, kMethodCount>& msum,
                        std::uint64_t allocs, MethodMask methods) {
  using benchmark::Counter;
  auto avg = [&](double v) { return Counter(v, Counter::kAvgIterations); };
  state.counters["deproject_ms"] = avg(sum.deproject_ms);
  state.counters["pallet_ms"] = avg(sum.pallet_ms);
  state.counters["reflection_ms"] = avg(sum.reflection_ms);
  state.counters["cluster_ms"] = avg(sum.cluster_ms);
  state.counters["volume_ms"] = avg(sum.volume_ms);
  state.counters["placement_ms"] = avg(sum.placement_ms);
  state.counters["pose_ms"] = avg(sum.pose_ms);
  state.counters["total_ms"] = avg(sum.total_ms);
  for (int k = 0; k < kMethodCount; ++k)
    if (methods & method_bit(static_cast<VolumeMethod>(k)))
      state.counters[std::string(method_name(static_cast<VolumeMethod>(k))) + "_ms"] = avg(msum[static_cast<std::size_t>(k)]);
  state.counters["allocs/meas"] = avg(static_cast<double>(allocs));
}

void accumulate(StageTimes& sum, const StageTimes& t) {
  sum.deproject_ms += t.deproject_ms;
  sum.pallet_ms += t.pallet_ms;
  sum.reflection_ms += t.reflection_ms;
  sum.cluster_ms += t.cluster_ms;
  sum.volume_ms += t.volume_ms;
  sum.placement_ms += t.placement_ms;
  sum.pose_ms += t.pose_ms;
  sum.total_ms += t.total_ms;
}

void run_measurements(benchmark::State& state, MethodMask methods, bool record_all, int single_method) {
  Measurement m;
  StageTimes sum;
  std::array<double, kMethodCount> msum{};
  std::uint64_t allocs = 0;
  std::size_t next = 0;
  for (auto _ : state) {
    const Case& c = g_cases[next];
    next = (next + 1) % g_cases.size();
    measure_counted(c, methods, m, allocs);
    // Bookkeeping below is a few stores into reserved vectors: negligible next to a measurement.
    accumulate(sum, m.times);
    for (std::size_t k = 0; k < static_cast<std::size_t>(kMethodCount); ++k) msum[k] += m.methods[k].time_ms;
    if (record_all && g_samples.size() < kMaxSamples)
      g_samples.push_back({m.times, {m.methods[0].time_ms, m.methods[1].time_ms, m.methods[2].time_ms}, m.valid()});
    if (single_method >= 0 && g_method_samples[static_cast<std::size_t>(single_method)].size() < kMaxSamples) {
      g_method_samples[static_cast<std::size_t>(single_method)].push_back(
          m.methods[static_cast<std::size_t>(single_method)].time_ms);
      g_method_totals[static_cast<std::size_t>(single_method)].push_back(m.times.total_ms);
    }
  }
  g_counted_allocations += allocs;
  g_counted_measurements += static_cast<std::uint64_t>(state.iterations());
  set_stage_counters(state, sum, msum, allocs, methods);
}

// All three methods, the cases round-robin.
void BM_Measure(benchmark::State& state) {
  run_measurements(state, kAllMethods, true, -1);
  state.SetLabel(std::to_string(g_cases.size()) + " cases, all methods");
}
BENCHMARK(BM_Measure)->Unit(benchmark::kMillisecond)->UseRealTime();

// One volume method at a time (segmentation included): Arg 0 voxel, 1 planes, 2 heightmap.
void BM_MeasureMethod(benchmark::State& state) {
  const auto k = static_cast<int>(state.range(0));
  run_measurements(state, method_bit(static_cast<VolumeMethod>(k)), false, k);
  state.SetLabel(method_name(static_cast<VolumeMethod>(k)));
}
BENCHMARK(BM_MeasureMethod)->DenseRange(0, kMethodCount - 1)->Unit(benchmark::kMillisecond)->UseRealTime();

float median_of(std::vector<float> v) { return palvol::median_inplace(std::span<float>(v)); }
float quantile_of(std::vector<float> v, double q) { return palvol::quantile_inplace(std::span<float>(v), q); }

// The memory bandwidth one core gets here: best of a few memcpy of a buffer far larger than the
// caches (read + write counted), in GB/s.
double memcpy_bandwidth_gbs() {
  constexpr std::size_t kBytes = 64u << 20;
  std::vector<unsigned char> a(kBytes, 1), b(kBytes, 2);
  double best = 0;
  for (int r = 0; r < 5; ++r) {
    const auto t0 = std::chrono::steady_clock::now();
    std::memcpy(b.data(), a.data(), kBytes);
    benchmark::DoNotOptimize(b.data());
    benchmark::ClobberMemory();
    const double s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    best = std::max(best, 2.0 * static_cast<double>(kBytes) / s / 1e9);
    a.swap(b);
  }
  return best;
}

// Bytes a measurement must read: every frame's depth, colour and intensity, once.
std::size_t input_bytes(const Case& c) {
  std::size_t n = 0;
  for (const FrameView& f : c.frames) {
    const auto px = static_cast<std::size_t>(f.depth.width) * static_cast<std::size_t>(f.depth.height);
    n += px * sizeof(std::uint16_t);
    if (!f.color.empty()) n += px * sizeof(Rgb8);
    if (!f.intensity.empty()) n += px * sizeof(std::uint16_t);
  }
  return n;
}

bool load_cases() {
  namespace fs = std::filesystem;
  const fs::path dir = fs::path(PALVOL_SOURCE_DIR) / "etc" / "scenes";
  std::vector<fs::path> files;
  std::error_code ec;
  for (const auto& e : fs::directory_iterator(dir, ec)) {
    const std::string n = e.path().filename().string();
    if (n.rfind("case", 0) == 0 && e.path().extension() == ".json") files.push_back(e.path());
  }
  if (ec || files.empty()) {
    std::fprintf(stderr, "bench_pipeline: no etc/scenes/case*.json under %s\n", dir.c_str());
    return false;
  }
  std::sort(files.begin(), files.end());
  const Arch arch = paper_arch();
  const auto t0 = std::chrono::steady_clock::now();
  g_cases.reserve(files.size());
  for (const auto& f : files) {
    auto scene = sim::load_scene(f);
    if (!scene) {
      std::fprintf(stderr, "bench_pipeline: %s\n", scene.error().message.c_str());
      return false;
    }
    Case c;
    c.name = f.stem().string();
    c.capture = sim::simulate(arch, *scene, 1);
    g_cases.push_back(std::move(c));
  }
  // Views only once the captures have stopped moving.
  for (auto& c : g_cases)
    for (const auto& cc : c.capture.cameras) c.frames.push_back(cc.view());
  const double secs = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();

  auto geometry = g_cases.front().capture.geometry();
  if (!geometry) {
    std::fprintf(stderr, "bench_pipeline: %s\n", geometry.error().message.c_str());
    return false;
  }
  PipelineConfig cfg;
  cfg.working_volume = arch.working_volume;
  auto p = Pipeline::create(*geometry, cfg);
  if (!p) {
    std::fprintf(stderr, "bench_pipeline: %s\n", p.error().message.c_str());
    return false;
  }
  g_pipeline.emplace(std::move(*p));
  std::printf("bench_pipeline: %zu cases rendered on arch %s (seed 1) in %.2f s\n", g_cases.size(), arch.name.c_str(), secs);
  return true;
}

}  // namespace

int main(int argc, char** argv) {
  const char* trace = std::getenv("PALVOL_ALLOC_TRACE");
  g_trace = trace && std::strcmp(trace, "1") == 0;
  if (g_trace) palvol::testing::enable_allocation_traces();  // before anything is counted
  benchmark::Initialize(&argc, argv);
  if (benchmark::ReportUnrecognizedArguments(argc, argv)) return 1;
  if (!load_cases()) return 1;

  // The counter must see both kinds of allocation, or a count of 0 would mean nothing.
  {
    const palvol::testing::AllocationCounter count;
    int* p = new int(7);
    benchmark::DoNotOptimize(p);
    delete p;
    void* q = std::malloc(16);
    benchmark::DoNotOptimize(q);
    std::free(q);
    if (count.count() != 2) {
      std::fprintf(stderr, "bench_pipeline: the allocation counter saw %ld of 2 test allocations\n", count.count());
      return 1;
    }
  }

  // The warm-up: the pipeline's first measurement, excluded from the count (and from the trace).
  {
    Measurement m;
    measure_counted(g_cases.front(), kAllMethods, m, g_warmup_allocations);
    palvol::testing::clear_allocation_traces();
    std::printf("bench_pipeline: warm-up measurement (%s): %llu allocations\n", g_cases.front().name.c_str(),
                static_cast<unsigned long long>(g_warmup_allocations));
  }
  g_samples.reserve(kMaxSamples);
  for (auto& v : g_method_samples) v.reserve(kMaxSamples);
  for (auto& v : g_method_totals) v.reserve(kMaxSamples);

  benchmark::RunSpecifiedBenchmarks();
  benchmark::Shutdown();

  if (!g_samples.empty()) {
    std::vector<float> v[10];
    std::size_t invalid = 0;
    for (const Sample& s : g_samples) {
      v[0].push_back(s.times.deproject_ms);
      v[1].push_back(s.times.pallet_ms);
      v[2].push_back(s.times.reflection_ms);
      v[3].push_back(s.times.cluster_ms);
      v[4].push_back(s.times.volume_ms);
      v[5].push_back(s.times.total_ms);
      for (std::size_t k = 0; k < 3; ++k) v[6 + k].push_back(s.method_ms[k]);
      v[9].push_back(s.times.pose_ms);
      invalid += !s.valid;
    }
    std::printf(
        "\np99 ms per stage: deproject %.3f | pallet %.3f | reflection %.3f | cluster %.3f | volume %.3f "
        "(voxel %.3f, planes %.3f, heightmap %.3f) | total %.3f\n",
        static_cast<double>(quantile_of(v[0], 0.99)), static_cast<double>(quantile_of(v[1], 0.99)),
        static_cast<double>(quantile_of(v[2], 0.99)), static_cast<double>(quantile_of(v[3], 0.99)),
        static_cast<double>(quantile_of(v[4], 0.99)), static_cast<double>(quantile_of(v[6], 0.99)),
        static_cast<double>(quantile_of(v[7], 0.99)), static_cast<double>(quantile_of(v[8], 0.99)),
        static_cast<double>(quantile_of(v[5], 0.99)));
    std::printf("\nmedian ms per stage over %zu measurements (all methods, %zu cases round-robin; %zu flagged invalid):\n",
                g_samples.size(), g_cases.size(), invalid);
    std::printf(
        "  deproject %.3f | pallet %.3f | reflection %.3f | cluster %.3f | volume %.3f "
        "(voxel %.3f, planes %.3f, heightmap %.3f) | pose check %.3f | total %.3f\n",
        static_cast<double>(median_of(v[0])), static_cast<double>(median_of(v[1])), static_cast<double>(median_of(v[2])),
        static_cast<double>(median_of(v[3])), static_cast<double>(median_of(v[4])), static_cast<double>(median_of(v[6])),
        static_cast<double>(median_of(v[7])), static_cast<double>(median_of(v[8])), static_cast<double>(median_of(v[9])),
        static_cast<double>(median_of(v[5])));
    std::printf("  the pose check (step 7, docs/calibration.md \"Drift\"): %.1f %% of the median measurement\n",
                100.0 * static_cast<double>(median_of(v[9])) / static_cast<double>(median_of(v[5])));
  }
  for (int k = 0; k < kMethodCount; ++k)
    if (!g_method_samples[static_cast<std::size_t>(k)].empty())
      std::printf("  %s alone: median %.3f ms for the method, %.3f ms end to end (p99 %.3f) (%zu measurements)\n",
                  method_name(static_cast<VolumeMethod>(k)),
                  static_cast<double>(median_of(g_method_samples[static_cast<std::size_t>(k)])),
                  static_cast<double>(median_of(g_method_totals[static_cast<std::size_t>(k)])),
                  static_cast<double>(quantile_of(g_method_totals[static_cast<std::size_t>(k)], 0.99)),
                  g_method_samples[static_cast<std::size_t>(k)].size());
  const double per =
      g_counted_measurements ? static_cast<double>(g_counted_allocations) / static_cast<double>(g_counted_measurements) : 0.0;
  std::printf("\nallocations per measurement after warm-up: %g (%llu allocations in %llu measurements)\n", per,
              static_cast<unsigned long long>(g_counted_allocations), static_cast<unsigned long long>(g_counted_measurements));
  {
    // The limits: what a measurement must read, and what that costs at this machine's bandwidth.
    const double gbs = memcpy_bandwidth_gbs();
    const std::size_t bytes = input_bytes(g_cases.front());
    rusage ru{};
    getrusage(RUSAGE_SELF, &ru);
    std::printf(
        "\nmemcpy bandwidth (one core, 64 MiB, read+write): %.1f GB/s; a frame set is %zu bytes of input "
        "-> %.3f ms to read once at that rate\n",
        gbs, bytes, static_cast<double>(bytes) / (gbs * 1e9) * 1e3);
    std::printf("peak resident memory of this process (%zu rendered cases held): %ld KiB\n", g_cases.size(), ru.ru_maxrss);
  }
  // Continuous processing: every frame set at the sensors' 30 fps for PALVOL_STREAM_SECONDS
  // (default 5) s, the 15 cases round-robin; the share of one core it takes is the thread's CPU
  // time over the wall time. Run once with the product's method (height map) and once with all.
  {
    const char* env = std::getenv("PALVOL_STREAM_SECONDS");
    const double seconds = env ? std::atof(env) : 5.0;
    for (const MethodMask methods : {method_bit(VolumeMethod::HeightMap), kAllMethods}) {
      if (seconds <= 0) break;
      const auto period = std::chrono::nanoseconds(33'333'333);
      const int sets = static_cast<int>(seconds * 30.0);
      Measurement m;
      rusage r0{}, r1{};
      getrusage(RUSAGE_THREAD, &r0);
      const auto t0 = std::chrono::steady_clock::now();
      int late = 0;
      for (int k = 0; k < sets; ++k) {
        const auto due = t0 + k * period;
        std::this_thread::sleep_until(due);
        g_pipeline->measure(g_cases[static_cast<std::size_t>(k) % g_cases.size()].frames, methods, m);
        late += std::chrono::steady_clock::now() > due + period;  // did not finish within its frame
      }
      const auto wall = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
      getrusage(RUSAGE_THREAD, &r1);
      auto secs = [](const timeval& t) { return static_cast<double>(t.tv_sec) + static_cast<double>(t.tv_usec) * 1e-6; };
      const double cpu = secs(r1.ru_utime) - secs(r0.ru_utime) + secs(r1.ru_stime) - secs(r0.ru_stime);
      std::printf("continuous at 30 fps (%s): %d frame sets in %.2f s, CPU %.3f s = %.1f %% of one core, %d late\n",
                  methods == kAllMethods ? "all methods" : "height map", sets, wall, cpu, 100.0 * cpu / wall, late);
    }
  }
  if (g_counted_allocations > 0 && !g_trace)
    std::printf("(run with PALVOL_ALLOC_TRACE=1 for the backtraces of the first %d)\n", palvol::testing::kMaxAllocationTraces);
  if (g_trace) palvol::testing::print_allocation_traces(stdout);
  return 0;
}
