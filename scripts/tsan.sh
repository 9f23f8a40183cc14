#!/usr/bin/env bash
# ThreadSanitizer build (the tsan preset: clang, LLVM's OpenMP runtime with its Archer tool, which
# tells ThreadSanitizer what OpenMP's barriers and reductions synchronise) and the tests of the
# thread-parallel parts: every test that runs the engine on 2 threads and compares with 1, the
# kernels, the checkpoint continuations on another thread count, the law symmetries. About
# 2 minutes of test time here; the build about 20 minutes on 2 cores. docs/fuzzing.md.
set -euo pipefail
cd "$(dirname "$0")/.."
./scripts/install-deps.sh clang libomp-dev
jobs=$(nproc 2>/dev/null || echo 2)
cmake --preset tsan >/dev/null
cmake --build build-tsan -j"$jobs" --target grainlab_tests grainlab
archer=$(ls /usr/lib/llvm-*/lib/libarcher.so 2>/dev/null | tail -1)
[ -n "$archer" ] || { echo "grainlab: libarcher.so (LLVM's OpenMP) not found" >&2; exit 1; }
filter="${1:-Determinism.*:Kernels.*:BondedMaterial.OneAndTwo*:SpringNetwork.OneAndTwo*:Checkpoint.ARestored*:LawSymmetry.*}"
# ignore_noninstrumented_modules: libomp's own allocator is not instrumented (its reuse of memory
# between threads would otherwise be reported); races in grainlab's code still are (checked with
# a deliberately racy loop). exitcode 66 on any report.
OMP_TOOL_LIBRARIES="$archer" OMP_NUM_THREADS=2 TSAN_OPTIONS="ignore_noninstrumented_modules=1 halt_on_error=0 exitcode=66" \
  build-tsan/tests/grainlab_tests --gtest_filter="$filter"
