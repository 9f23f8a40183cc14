#!/usr/bin/env bash
# The test suite under AddressSanitizer + UndefinedBehaviorSanitizer: by default the clang build
# of the fuzz preset (build-fuzz, which scripts/fuzz.sh shares: one sanitizer build serves both),
# with `--gcc` the gcc build of the asan preset (build-asan). Runs every test but the heaviest
# (lab tests with genesis, sweeps, and those over a minute each under ASan), with leak detection
# and UBSan halting on the first report; `all` runs every test. docs/fuzzing.md.
# Usage: scripts/asan.sh [all] [--gcc]
set -euo pipefail
cd "$(dirname "$0")/.."
preset=fuzz
dir=build-fuzz
which=subset
for a in "$@"; do
  case $a in
    all) which=all ;;
    --gcc) preset=asan; dir=build-asan ;;
    *) echo "usage: scripts/asan.sh [all] [--gcc]" >&2; exit 2 ;;
  esac
done
./scripts/install-deps.sh
[ "$preset" = fuzz ] && ./scripts/install-deps.sh clang libclang-rt-14-dev
jobs=$(nproc 2>/dev/null || echo 2)
cmake --preset "$preset" >/dev/null
cmake --build "$dir" -j"$jobs"
heavy="SpringNetwork.BulkBinder|SpringNetwork.OneAndTwo|SpringNetwork.Lode|Checkpoint.ARestoredRock|Checkpoint.ASpringNetworkTest"
heavy+="|Checkpoint.AKilled|BondedMaterial.OneAndTwo|Compression|Diametral|Tension|LabTest|StrengthEnvelope.ASweep|MaterialGenesis|Sweep"
heavy+="|Resume.ALabTest"
# Over 30 s each under the clang build's coverage instrumentation (the release build runs them).
heavy+="|Decomposition|SoftCompaction.ARunContinued|SoftCompaction.ARandomSve|SoftCompaction.TheSquareLattice|Faults.AConfined"
heavy+="|Kernels.VectorBondKernel|Kernels.TheBondKernelsBiggest|Kernels.EachBond|Kernels.ForcesStay|EnergyConservation"
heavy+="|GrainAssembly|NeighborList.SystemRebuild|Outputs.Bench|SpringNetwork.WhichEnd|CalibrationFile.AReal"
exclude=()
[ "$which" = all ] || exclude=(-E "$heavy")
ASAN_OPTIONS=detect_leaks=1:abort_on_error=1 UBSAN_OPTIONS=print_stacktrace=1:halt_on_error=1 \
  LSAN_OPTIONS=suppressions=$PWD/scripts/lsan.supp \
  ctest --test-dir "$dir" --output-on-failure -j"$jobs" --timeout 600 "${exclude[@]}"
