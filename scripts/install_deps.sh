#!/usr/bin/env bash
# Installs every system dependency of dwplan from Debian 12 packages.
# Idempotent and non-interactive: packages already present are left alone.
set -euo pipefail

packages=(
  build-essential cmake ninja-build pkg-config clang-format
  libeigen3-dev libsuitesparse-dev libtbb-dev libomp-dev
  libgtest-dev libgmock-dev libbenchmark-dev
  libnanoflann-dev libcli11-dev nlohmann-json3-dev libspectra-dev
  libarpack2-dev libcairo2-dev fonts-dejavu-core graphviz
  libopenblas0-pthread
)

# SuiteSparse and ARPACK call libblas.so.3 / liblapack.so.3, which Debian resolves through
# update-alternatives: libopenblas0-pthread registers itself with priority 100 over the reference
# BLAS (10), so the auto mode selects it. A machine left in manual mode on another BLAS is put
# back to auto. Benchmarks and `dwplan solve` record which BLAS a run loaded.
select_openblas() {
  local arch link
  arch=$(dpkg-architecture -qDEB_HOST_MULTIARCH 2>/dev/null || echo x86_64-linux-gnu)
  for link in "libblas.so.3-${arch}" "liblapack.so.3-${arch}"; do
    if ! update-alternatives --query "$link" 2>/dev/null | grep -q '^Value: .*openblas'; then
      echo "install_deps: selecting OpenBLAS for ${link}"
      $SUDO update-alternatives --auto "$link"
    fi
  done
}

SUDO=""
[ "$(id -u)" -ne 0 ] && SUDO="sudo"

missing=()
for p in "${packages[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done

if [ ${#missing[@]} -eq 0 ]; then
  echo "install_deps: all ${#packages[@]} packages present"
  select_openblas
  exit 0
fi

echo "install_deps: installing ${missing[*]}"
$SUDO apt-get update -q
DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -q --no-install-recommends "${missing[@]}"
select_openblas
