#!/usr/bin/env bash
# Builds the libFuzzer targets (clang, AddressSanitizer + UBSan) and runs each for SECONDS
# (default 60) from its seed corpus (fuzz/corpus/<target>, plus the examples). A crash, a hang
# (over 10 s for one input), a leak or a sanitizer report fails the script and leaves the input
# that caused it in build-fuzz/findings/<target>/; such an input becomes a regression test.
# Usage: scripts/fuzz.sh [SECONDS] [TARGET...]   (targets: scenario checkpoint lammps_data vtu specimen calibration)
# Inputs grow to 1 MiB (-max_len): the size at which a TOML key of tens of thousands of parts, a
# specimen of thousands of grains or a data file of thousands of atoms first breaks a reader.
# GRAINLAB_FUZZ_SEED=N fixes libFuzzer's random seed (CI uses 1).
set -euo pipefail
cd "$(dirname "$0")/.."
seconds=${1:-60}
shift || true
targets=("$@")
[ ${#targets[@]} -eq 0 ] && targets=(scenario checkpoint lammps_data vtu specimen calibration)
./scripts/install-deps.sh clang libclang-rt-14-dev
cmake --preset fuzz >/dev/null
cmake --build build-fuzz -j"$(nproc 2>/dev/null || echo 2)" --target $(printf 'fuzz_%s ' "${targets[@]}")
for t in "${targets[@]}"; do
  corpus=build-fuzz/corpus/$t
  findings=build-fuzz/findings/$t
  mkdir -p "$corpus" "$findings"
  cp -n fuzz/corpus/"$t"/* "$corpus"/ 2>/dev/null || true
  if [ "$t" = scenario ]; then find examples -name '*.toml' -exec cp -n {} "$corpus"/ \; ; fi
  dict=()
  case $t in
    scenario | calibration) dict=(-dict=fuzz/dict/toml.dict) ;;
    specimen) dict=(-dict=fuzz/dict/json.dict) ;;
  esac
  echo "grainlab fuzz: $t for ${seconds} s"
  ASAN_OPTIONS=detect_leaks=1 UBSAN_OPTIONS=print_stacktrace=1 LSAN_OPTIONS=suppressions=$PWD/scripts/lsan.supp \
    build-fuzz/fuzz/fuzz_"$t" -max_total_time="$seconds" -timeout=10 -rss_limit_mb=4096 -max_len=1048576 "${dict[@]}" \
    ${GRAINLAB_FUZZ_SEED:+-seed=$GRAINLAB_FUZZ_SEED} \
    -artifact_prefix="$findings"/ -print_final_stats=1 "$corpus" 2>&1 | tail -n 14
done
