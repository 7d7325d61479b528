#!/usr/bin/env bash
# Sets up a fresh Debian 12 machine and runs dwplan's main job on the fractal rooms world
# (paper Section VI-A, depth 2: 25 rooms, 2,500 states):
#   phase (i)   chain: states, density, Markov chain P      → OUT/chain
#   phase (ii)  tree:  the diffusion wavelet tree of Pᵀ      → OUT/tree
#   phase (iii) plan:  multiscale global planning vs exact    → OUT/plan
# Usage: scripts/run_fractal.sh [OUT_DIR]   (default: out/fractal)
set -euo pipefail
cd "$(dirname "$0")/.."
out=${1:-out/fractal}

bash scripts/install_deps.sh
cmake --preset release
cmake --build --preset release -j "$(nproc)" --target dwplan_cli
dwplan=./build/release/apps/dwplan

"${dwplan}" chain --world fractal --out "${out}/chain"
"${dwplan}" tree --chain "${out}/chain" --out "${out}/tree"
"${dwplan}" plan --chain "${out}/chain" --tree "${out}/tree/tree.dwt" --out "${out}/plan"
echo "run_fractal: results in ${out}/{chain,tree,plan}/summary.json"
