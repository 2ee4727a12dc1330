// The paper's pipeline assembled from PCL, on the same frames as bench_pipeline (the 15 paper
// cases, paper arch, seed 1), side by side with palvol's Pipeline::measure in the same run:
//   deproject (the same pinhole model and poses) -> pcl::SACSegmentation (RANSAC plane, the
//   floor) -> remove its inliers -> pcl::EuclideanClusterExtraction (2 cm) -> largest cluster ->
//   pcl::VoxelGrid (1 cm), the voxel method's input.
// PCL is used in this file only (it is slow to compile and a host-only dependency).
//
//   bench_pcl_baseline [--cases N] [--repeats N]   (defaults: all 15 cases, 1 PCL run and 21
//                                                  palvol runs per case)
#include "palvol/base/numeric.hpp"
#include "palvol/hal/arch.hpp"
#include "palvol/hal/sim/renderer.hpp"
#include "palvol/hal/sim/scene.hpp"
#include "palvol/pipeline/pipeline.hpp"

#include <pcl/ModelCoefficients.h>
#include <pcl/filters/extract_indices.h>
#include <pcl/filters/voxel_grid.h>
#include <pcl/point_cloud.h>
#include <pcl/point_types.h>
#include <pcl/search/kdtree.h>
#include <pcl/segmentation/extract_clusters.h>
#include <pcl/segmentation/sac_segmentation.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <span>
#include <string>
#include <vector>

namespace {

using namespace palvol;
using Clock = std::chrono::steady_clock;
double ms(Clock::time_point a, Clock::time_point b) { return std::chrono::duration<double, std::milli>(b - a).count(); }

struct PclTimes {
  double deproject = 0, ransac = 0, cluster = 0, voxel = 0, total = 0;
  std::size_t points = 0, after_ground = 0, load = 0, voxels = 0;
};

// Every valid depth pixel of every camera as a point in the floor frame, as the paper's pipeline
// starts (no working-volume crop: the paper removes the floor by RANSAC on the whole cloud).
void deproject(const ArchGeometry& g, const Capture& cap, pcl::PointCloud<pcl::PointXYZ>& cloud) {
  cloud.clear();
  const Eigen::Isometry3d floor = g.ground.floor_from_world();
  for (int i = 0; i < g.camera_count; ++i) {
    const CameraModel& m = g.cameras[static_cast<std::size_t>(i)];
    const Eigen::Isometry3f T = (floor * m.camera_to_world).cast<float>();
    const auto& k = m.intrinsics;
    const auto& depth = cap.cameras[static_cast<std::size_t>(i)].depth;
    for (int v = 0; v < k.height; ++v)
      for (int u = 0; u < k.width; ++u) {
        const std::uint16_t d =
            depth[static_cast<std::size_t>(v) * static_cast<std::size_t>(k.width) + static_cast<std::size_t>(u)];
        if (d == 0) continue;
        const float z = static_cast<float>(d) * 0.001f;
        const Eigen::Vector3f p =
            T * Eigen::Vector3f(static_cast<float>((u - k.cx) / k.fx) * z, static_cast<float>((v - k.cy) / k.fy) * z, z);
        cloud.push_back(pcl::PointXYZ(p.x(), p.y(), p.z()));
      }
  }
}

PclTimes run_pcl(const ArchGeometry& g, const Capture& cap) {
  PclTimes t;
  const auto t0 = Clock::now();
  pcl::PointCloud<pcl::PointXYZ>::Ptr cloud(new pcl::PointCloud<pcl::PointXYZ>);
  deproject(g, cap, *cloud);
  t.points = cloud->size();
  const auto t1 = Clock::now();

  // §3.1: the floor as the dominant plane (RANSAC), its inliers removed.
  pcl::SACSegmentation<pcl::PointXYZ> seg;
  seg.setOptimizeCoefficients(true);
  seg.setModelType(pcl::SACMODEL_PLANE);
  seg.setMethodType(pcl::SAC_RANSAC);
  seg.setDistanceThreshold(0.015);
  seg.setMaxIterations(1000);
  seg.setInputCloud(cloud);
  pcl::PointIndices::Ptr inliers(new pcl::PointIndices);
  pcl::ModelCoefficients coeffs;
  seg.segment(*inliers, coeffs);
  pcl::PointCloud<pcl::PointXYZ>::Ptr rest(new pcl::PointCloud<pcl::PointXYZ>);
  pcl::ExtractIndices<pcl::PointXYZ> extract;
  extract.setInputCloud(cloud);
  extract.setIndices(inliers);
  extract.setNegative(true);
  extract.filter(*rest);
  t.after_ground = rest->size();
  const auto t2 = Clock::now();

  // §3.2: Euclidean clusters at 2 cm; the largest is the load.
  pcl::search::KdTree<pcl::PointXYZ>::Ptr tree(new pcl::search::KdTree<pcl::PointXYZ>);
  tree->setInputCloud(rest);
  std::vector<pcl::PointIndices> clusters;
  pcl::EuclideanClusterExtraction<pcl::PointXYZ> ec;
  ec.setClusterTolerance(0.02);
  ec.setMinClusterSize(300);
  ec.setMaxClusterSize(static_cast<int>(rest->size()));
  ec.setSearchMethod(tree);
  ec.setInputCloud(rest);
  ec.extract(clusters);  // sorted by size, largest first
  pcl::PointCloud<pcl::PointXYZ>::Ptr load(new pcl::PointCloud<pcl::PointXYZ>);
  if (!clusters.empty()) pcl::copyPointCloud(*rest, clusters.front(), *load);
  t.load = load->size();
  const auto t3 = Clock::now();

  // §5.1: the voxel method's grid (1 cm) of the load.
  pcl::PointCloud<pcl::PointXYZ> voxels;
  pcl::VoxelGrid<pcl::PointXYZ> vg;
  vg.setLeafSize(0.01f, 0.01f, 0.01f);
  vg.setInputCloud(load);
  vg.filter(voxels);
  t.voxels = voxels.size();
  const auto t4 = Clock::now();
  t.deproject = ms(t0, t1);
  t.ransac = ms(t1, t2);
  t.cluster = ms(t2, t3);
  t.voxel = ms(t3, t4);
  t.total = ms(t0, t4);
  return t;
}

}  // namespace

int main(int argc, char** argv) {
  int max_cases = 15, repeats = 21;
  for (int i = 1; i + 1 < argc; i += 2) {
    if (!std::strcmp(argv[i], "--cases"))
      max_cases = std::atoi(argv[i + 1]);
    else if (!std::strcmp(argv[i], "--repeats"))
      repeats = std::max(1, std::atoi(argv[i + 1]));
    else {
      std::fprintf(stderr, "usage: bench_pcl_baseline [--cases N] [--repeats N]\n");
      return 2;
    }
  }
  namespace fs = std::filesystem;
  std::vector<fs::path> files;
  for (const auto& e : fs::directory_iterator(fs::path(PALVOL_SOURCE_DIR) / "etc" / "scenes"))
    if (e.path().filename().string().rfind("case", 0) == 0 && e.path().extension() == ".json") files.push_back(e.path());
  std::sort(files.begin(), files.end());
  if (static_cast<int>(files.size()) > max_cases) files.resize(static_cast<std::size_t>(max_cases));
  if (files.empty()) {
    std::fprintf(stderr, "bench_pcl_baseline: no cases\n");
    return 1;
  }
  const Arch arch = paper_arch();
  std::printf("case    points  PCL: deproject  RANSAC  cluster  voxel   total ms | palvol median ms | ratio\n");
  std::vector<double> ratios, pcl_totals, ours_all;
  for (const auto& f : files) {
    auto scene = sim::load_scene(f);
    if (!scene) {
      std::fprintf(stderr, "bench_pcl_baseline: %s\n", scene.error().message.c_str());
      return 1;
    }
    const Capture cap = sim::simulate(arch, *scene, 1);
    auto g = cap.geometry();
    if (!g) {
      std::fprintf(stderr, "bench_pcl_baseline: %s\n", g.error().message.c_str());
      return 1;
    }
    PipelineConfig cfg;
    cfg.working_volume = arch.working_volume;
    auto p = Pipeline::create(*g, cfg);
    if (!p) {
      std::fprintf(stderr, "bench_pcl_baseline: %s\n", p.error().message.c_str());
      return 1;
    }
    std::vector<FrameView> frames;
    for (const auto& c : cap.cameras) frames.push_back(c.view());
    Measurement m;
    p->measure(frames, kAllMethods, m);  // warm-up
    std::vector<double> ours;
    for (int r = 0; r < repeats; ++r) {
      p->measure(frames, kAllMethods, m);
      ours.push_back(m.times.total_ms);
    }
    const PclTimes t = run_pcl(*g, cap);
    const double ours_ms = median_inplace(std::span<double>(ours));
    ratios.push_back(t.total / ours_ms);
    pcl_totals.push_back(t.total);
    ours_all.push_back(ours_ms);
    std::printf("%-7s %6zu  %14.1f %7.1f %8.1f %6.1f %7.1f | %16.2f | %5.0fx  (ground-free %zu, load %zu, voxels %zu)\n",
                f.stem().c_str(), t.points, t.deproject, t.ransac, t.cluster, t.voxel, t.total, ours_ms, t.total / ours_ms,
                t.after_ground, t.load, t.voxels);
    std::fflush(stdout);
  }
  std::printf("\nmedian over %zu cases: PCL %.0f ms, palvol %.2f ms (all three methods), ratio %.0fx (min %.0fx)\n",
              ratios.size(), median_inplace(std::span<double>(pcl_totals)), median_inplace(std::span<double>(ours_all)),
              median_inplace(std::span<double>(ratios)), *std::min_element(ratios.begin(), ratios.end()));
  return 0;
}
