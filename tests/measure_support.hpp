// Shared by the tests that measure a rendered capture as `palvol measure` would: a pipeline made
// for the capture's cameras (its poses: the calibration the test gives it) and the arch's working
// volume, and one measurement with every method.
#pragma once

#include "palvol/hal/capture.hpp"
#include "palvol/pipeline/pipeline.hpp"

#include <gtest/gtest.h>

#include <vector>

namespace palvol::testing {

inline Measurement measure_capture(const ArchGeometry& g, const Box3& working_volume, const Capture& c) {
  PipelineConfig cfg;
  cfg.working_volume = working_volume;
  auto p = Pipeline::create(g, cfg);
  EXPECT_TRUE(p) << (p ? "" : p.error().message);
  Measurement m;
  if (!p) return m;
  std::vector<FrameView> frames;
  for (const auto& cam : c.cameras) frames.push_back(cam.view());
  p->measure(frames, kAllMethods, m);
  return m;
}

}  // namespace palvol::testing
