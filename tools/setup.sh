#!/usr/bin/env bash
# Installs every Debian 12 package that vhmmt's build, tests and tools need. Idempotent.
# Usage: sudo tools/setup.sh   (root in CI; skips apt when everything is already present)
set -euo pipefail

PKGS=(
  build-essential cmake pkg-config git
  libeigen3-dev liburdfdom-dev liburdfdom-tools
  libmujoco-dev libmujoco-samples libqhull-dev
  libosmesa6-dev libgl-dev
  libopencv-dev libopencv-contrib-dev
  liboctomap-dev
  liblcm-dev liblcm-bin libglib2.0-dev
  libconcurrentqueue-dev
  libnlopt-dev libnlopt-cxx-dev
  libyaml-cpp-dev libcli11-dev nlohmann-json3-dev
  libgtest-dev libgmock-dev libbenchmark-dev
  ffmpeg python3 python3-numpy python3-matplotlib python3-scipy
  iproute2 util-linux
  libboost-math-dev
  slurm-wlm munge
  clang-14 libclang-rt-14-dev  # tools/fuzz.sh: libFuzzer + ASan/UBSan runtimes
)

missing=()
for p in "${PKGS[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
if [ ${#missing[@]} -eq 0 ]; then
  echo "setup: all ${#PKGS[@]} packages present"
  exit 0
fi
echo "setup: installing ${#missing[@]} packages: ${missing[*]}"
SUDO=""
[ "$(id -u)" -ne 0 ] && SUDO="sudo"
export DEBIAN_FRONTEND=noninteractive
$SUDO apt-get update -qq
$SUDO apt-get install -y -qq --no-install-recommends "${missing[@]}"
