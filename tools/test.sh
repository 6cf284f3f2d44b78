#!/usr/bin/env bash
# The README's test command: set up (Debian packages), build (Release, build/), run every test.
#   tools/test.sh            all tests (ctest), network tests inside a private namespace
#   tools/test.sh -L sim     only one label (ctest arguments are passed through)
set -euo pipefail
cd "$(dirname "$0")/.."
bash tools/setup.sh
cmake -S . -B build -DCMAKE_BUILD_TYPE=Release > build.configure.log 2>&1 || { cat build.configure.log; exit 1; }
cmake --build build -j"$(nproc)"
# LCM udpm tests need multicast on loopback: run ctest inside a private network namespace so
# that no packet can leave this machine (ttl=0 as well).
if [ "$(id -u)" -eq 0 ] && command -v unshare >/dev/null; then
  exec unshare -n sh -c "ip link set lo up; ip route add 224.0.0.0/4 dev lo; cd build && ctest --output-on-failure -j2 $*"
else
  echo "test.sh: not root: tests needing a private network namespace will skip" >&2
  cd build && exec ctest --output-on-failure -j2 "$@"
fi
