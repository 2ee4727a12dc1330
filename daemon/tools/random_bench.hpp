// palvol simulate --random SEED and palvol bench accuracy --random N: the randomised scenes and
// arches of hal/sim/random_scene.hpp (docs/simulator.md, "Random scenes").
#pragma once

#include "cli.hpp"

namespace palvol::cli {

// palvol simulate --random SEED --out DIR [--effects all|none]: the capture, with the drawn arch
// beside it as DIR/arch.toml (for `palvol measure DIR --arch DIR/arch.toml`).
int simulate_random(const Args& args);

// palvol bench accuracy --random N [--seed S] [--json] [--effects all|none]: N scenes, seeds S,
// S+1, ..., each measured with all three methods, in two threads.
int bench_random(const Args& args);

}  // namespace palvol::cli
