#!/usr/bin/env bash
# Sets up a fresh Debian 12 machine and runs the whole test suite:
#   1. installs the system packages (scripts/install_deps.sh),
#   2. checks formatting (scripts/check_format.sh),
#   3. builds the release preset and runs ctest,
#   4. builds the sanitizer preset (ASan + UBSan) and runs ctest again.
set -euo pipefail
cd "$(dirname "$0")/.."

bash scripts/install_deps.sh
bash scripts/check_format.sh

jobs=$(nproc)
for preset in release sanitize; do
  echo "=== preset ${preset} ==="
  cmake --preset "${preset}"
  cmake --build --preset "${preset}" -j "${jobs}"
  ctest --preset "${preset}" -j "${jobs}"
done
