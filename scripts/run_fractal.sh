#!/usr/bin/env bash
# Sets up a fresh Debian 12 machine and runs dwplan's main job on the fractal rooms world
# (paper Section VI-A, depth 2: 25 rooms, 2,500 states) with `dwplan fractal`:
#   phase (i)   states, density, Markov chain P
#   phase (ii)  the diffusion wavelet tree of Pᵀ
#   phase (iii) multiscale global planning vs the exact solution, per-level table
#   phase (iv)  local planning at the start room (Algorithm 3 and the refinement + region variant)
#   phase (v)   100 seeded receding-horizon closed-loop runs per policy
# writing OUT/summary.json, OUT/values.csv and the figures OUT/*.png (paper Figs. 2-5 and the
# trajectories); about 90 s on an idle 2-core machine after the build.
# Usage: scripts/run_fractal.sh [OUT_DIR]   (default: out/fractal)
set -euo pipefail
cd "$(dirname "$0")/.."
out=${1:-out/fractal}

bash scripts/install_deps.sh
cmake --preset release
cmake --build --preset release -j "$(nproc)" --target dwplan_cli
dwplan=./build/release/apps/dwplan

"${dwplan}" fractal --out "${out}"
echo "run_fractal: results in ${out}/summary.json and figures ${out}/*.png"
