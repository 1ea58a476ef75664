#!/usr/bin/env bash
# Build the FRI core's fuzz driver with AddressSanitizer + UBSan and run it on
# the recorded sessions (tests/data/fri_corpus/).  Needs cmake (>= 3.18) and a
# C++17 compiler; no Python.
#
#   scripts/fuzz_fri_core.sh                     # CI: 100000 datagrams (well under a minute)
#   scripts/fuzz_fri_core.sh 10000000 7          # the long run: datagrams, seed
set -euo pipefail
root="$(cd "$(dirname "$0")/.." && pwd)"
iterations="${1:-100000}"
seed="${2:-1}"
build="${FRI_FUZZ_BUILD:-$root/build/fuzz}"
cmake -S "$root" -B "$build" -DFRI_CORE_PYTHON=OFF -DFRI_CORE_FUZZ=ON -DCMAKE_BUILD_TYPE=Debug >/dev/null
cmake --build "$build" --target fri_core_fuzz -j 2 >/dev/null
export ASAN_OPTIONS="abort_on_error=1:detect_leaks=1"
export UBSAN_OPTIONS="halt_on_error=1:print_stacktrace=1"
exec "$build/fri_core_fuzz" --iterations "$iterations" --seed "$seed" \
  "$root/tests/data/fri_corpus/fri1.bin" "$root/tests/data/fri_corpus/fri2.5.bin" \
  "$root/tests/data/fri_corpus/fri2.7.bin"
