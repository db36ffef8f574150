#!/usr/bin/env bash
# CPU dependence of the test suite, seen on one box: runs the tests that rest on training
# trajectories (perception, policy, reproduce, the trainer's unit tests) under every libtorch
# instruction-set cap this CPU allows and at 1 and 2 OpenMP threads. libtorch's oneDNN and MKL
# pick their kernels (AVX-512, AVX2, SSE4.1) at run time, so a cap makes this box round like an
# older CPU would. Every combination must pass; see docs/training.md ("Portability").
#
# Usage: bash scripts/test-portability.sh [CAP ...]   (default: every cap this CPU allows)
# Prints one line per combination and a closing "N passed, N failed" line; exits 1 if any failed.
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/.."
source scripts/test-env.sh

# oneDNN's names (ONEDNN_MAX_CPU_ISA) and MKL's (MKL_ENABLE_INSTRUCTIONS) for each cap.
declare -A MKL=([AVX512_CORE]=AVX512 [AVX2]=AVX2 [SSE41]=SSE4_2)
flags=$(grep -m1 '^flags' /proc/cpuinfo)
has() { [[ " $flags " == *" $1 "* ]]; }
if [ $# -gt 0 ]; then
  caps=("$@")
else
  caps=(native)
  has avx512f && caps+=(AVX512_CORE)
  has avx2 && caps+=(AVX2)
  has sse4_1 && caps+=(SSE41)
fi

TESTS=(--test perception --test policy --test reproduce)
echo "==> building the tests once" >&2
cargo test --workspace --locked --no-run >&2
passed=0
failed=0
for cap in "${caps[@]}"; do
  for threads in 1 2; do
    envs=(OMP_NUM_THREADS="$threads" EVR_TEST_THREADS="$threads")
    if [ "$cap" != native ]; then
      envs+=(ONEDNN_MAX_CPU_ISA="$cap" MKL_ENABLE_INSTRUCTIONS="${MKL[$cap]:-$cap}")
    fi
    log="/tmp/evr-portability-$cap-$threads.log"
    t0=$(date +%s)
    if env "${envs[@]}" cargo test --locked -p evr "${TESTS[@]}" >"$log" 2>&1 &&
      env "${envs[@]}" cargo test --locked -p evr-trainer --lib >>"$log" 2>&1; then
      passed=$((passed + 1))
      verdict=ok
    else
      failed=$((failed + 1))
      verdict="FAILED (log: $log)"
    fi
    summary=$(grep -E '^test result:' "$log" | awk '{p += $4; f += $6} END {print p " tests passed, " f " failed"}')
    echo "cap=$cap threads=$threads: $verdict — $summary, $(($(date +%s) - t0)) s"
  done
done
echo "$passed passed, $failed failed"
[ "$failed" -eq 0 ]
