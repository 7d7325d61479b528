#!/usr/bin/env bash
# Sets up a fresh Debian 12 machine and runs dwplan's main job on the fractal rooms world.
# Usage: scripts/run_fractal.sh [OUT_DIR]   (default: out/fractal)
set -euo pipefail
cd "$(dirname "$0")/.."
out=${1:-out/fractal}

bash scripts/install_deps.sh
cmake --preset release
cmake --build --preset release -j "$(nproc)" --target dwplan
./build/release/apps/dwplan chain --world fractal --out "${out}"
