#!/usr/bin/env bash
# The operator room never uses simulator truth: no include of sim/ and no link to vhmmt::sim.
set -euo pipefail
cd "$(dirname "$0")/../.."
if grep -rnE '#include +["<]sim/' operator/; then
  echo "FAIL: operator/ includes sim/" >&2
  exit 1
fi
if grep -nE 'vhmmt::sim|vhmmt_sim|vhmmt::chain|vhmmt::runner' operator/CMakeLists.txt; then
  echo "FAIL: operator/ links the simulator (or the chain that links it)" >&2
  exit 1
fi
# the check itself must be able to fail: a planted include is found
tmp=$(mktemp -d)
mkdir -p "$tmp/operator" && printf '#include "sim/world.hpp"\n' > "$tmp/operator/x.cpp"
if ! grep -rqE '#include +["<]sim/' "$tmp/operator/"; then echo "FAIL: grep does not detect includes" >&2; exit 1; fi
rm -rf "$tmp"
echo "operator/ is free of simulator truth"
