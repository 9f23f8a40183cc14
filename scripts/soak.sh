#!/usr/bin/env bash
# Soak test (not part of CTest): a long run of many particles, checkpointed every few minutes,
# killed (SIGKILL) at random moments and resumed each time, against the same run uninterrupted.
#
#   scripts/soak.sh [MINUTES] [PARTICLES] [KILLS]      (defaults 30, 1000000, 10)
#
# It writes build/soak/: soak.toml (a periodic box of PARTICLES jittered spheres on a cubic
# lattice with random velocities, linear contacts with friction and damping, steps chosen so the
# run lasts about MINUTES here), ref/ (the uninterrupted run), killed/ (the interrupted one), and
# rss_ref.csv, rss_killed.csv (the resident memory every 5 s). It passes when every output of
# the interrupted run is the uninterrupted run's (history.csv, breaks.csv, the snapshot series and
# the final checkpoint byte for byte; summary.json but for the keys of docs/checkpoints.md that
# describe the last segment) and the memory is flat (the median resident memory of the run's
# second half within 5% of its first half's peak; the medians and the peaks of the writes are
# reported). Exit status 0 when both hold.
set -euo pipefail
cd "$(dirname "$0")/.."
minutes=${1:-30}
particles=${2:-1000000}
kills=${3:-10}
bin=build/grainlab
[ -x "$bin" ] || { echo "soak: build grainlab first (./test.sh or cmake --build build)" >&2; exit 2; }
dir=build/soak
rm -rf "$dir"
mkdir -p "$dir"
# Every run of the soak is of one executable, whatever is built meanwhile.
cp "$bin" "$dir/grainlab"
bin=$dir/grainlab
side=$(awk -v n="$particles" 'BEGIN { s = int(n ^ (1/3) + 0.5); print s }')
scenario() {  # $1: steps, $2: checkpoint interval (s)
  cat <<EOF
[scenario]
name = "soak"
description = "soak test: ${side}^3 spheres in a periodic box, checkpointed and killed (scripts/soak.sh)"
dimension = 3
seed = 4242
[domain]
lo = [0.0, 0.0, 0.0]
hi = [${side}.0e-3, ${side}.0e-3, ${side}.0e-3]
periodic = [true, true, true]
[particles]
density = 2650.0
[particles.lattice]
kind = "cubic"
counts = [${side}, ${side}, ${side}]
spacing = 1.0e-3
radius = 0.52e-3
origin = [0.5e-3, 0.5e-3, 0.5e-3]
jitter = 0.02
velocity_sd = 0.05
[contact]
emod = 1.0e8
krat = 1.5
fric = 0.5
dn = 0.2
[run]
steps = $1
[output]
history_every = 50
snapshot_every = $(( $1 / 4 ))
report = false
[checkpoint]
every_seconds = $2
keep = 2
at_end = true
EOF
}
rss_monitor() {  # $1: pid, $2: csv
  local t0=$SECONDS
  while kill -0 "$1" 2>/dev/null; do
    local kb
    kb=$(awk '/VmRSS/ { print $2 }' "/proc/$1/status" 2>/dev/null || true)
    [ -n "$kb" ] && echo "$((SECONDS - t0)),$1,$kb" >> "$2"
    sleep 5
  done
}
# Steps for the wanted duration: the rate of the steps between two short probes of the same
# specimen (40 and 240 steps), so that neither the set-up of a million particles nor the first
# steps, in which the made overlaps push apart, count in it.
probe() {  # $1: steps; prints the run's wall seconds
  scenario "$1" 100000 > "$dir/probe.toml"
  local t0
  t0=$(date +%s.%N)
  "$bin" run "$dir/probe.toml" --out "$dir/probe$1" > /dev/null 2>&1
  awk -v a="$t0" -v b="$(date +%s.%N)" 'BEGIN { print b - a }'
}
short_s=$(probe 40)
long_s=$(probe 240)
rate=$(awk -v a="$short_s" -v b="$long_s" 'BEGIN { print 200 / (b - a) }')
steps=$(awk -v r="$rate" -v m="$minutes" -v p="$short_s" 'BEGIN { s = int(r * (m * 60 - p)); if (s < 400) s = 400; print s - s % 200 }')
every=$(( minutes * 60 / 8 ))
[ "$every" -lt 20 ] && every=20
scenario "$steps" "$every" > "$dir/soak.toml"
echo "soak: ${side}^3 = $((side * side * side)) particles, $steps steps (about $minutes min at $rate steps/s), checkpoint every $every s, $kills kills"

echo "time_s,pid,rss_kB" > "$dir/rss_ref.csv"
"$bin" run "$dir/soak.toml" --out "$dir/ref" > "$dir/ref.log" 2>&1 &
ref=$!
rss_monitor "$ref" "$dir/rss_ref.csv" &
wait "$ref"
wait
echo "soak: uninterrupted run done"

echo "time_s,pid,rss_kB" > "$dir/rss_killed.csv"
wall=$(( minutes * 60 ))
first=1
for k in $(seq 1 "$kills"); do
  if [ "$first" = 1 ]; then args=(--out "$dir/killed"); else args=(--resume "$dir/killed"); fi
  "$bin" run "$dir/soak.toml" "${args[@]}" >> "$dir/killed.log" 2>&1 &
  pid=$!
  rss_monitor "$pid" "$dir/rss_killed.csv" &
  mon=$!
  # A moment at random within the run's remaining tenth, so that the kills spread over it all.
  delay=$(awk -v w="$wall" -v k="$kills" -v s="$RANDOM" 'BEGIN { srand(s); printf "%.1f", 5 + rand() * (w / k) }')
  sleep "$delay"
  if kill -0 "$pid" 2>/dev/null; then
    kill -9 "$pid"
    wait "$pid" 2>/dev/null || true
    echo "soak: kill $k after ${delay} s"
  else
    wait "$pid"
    echo "soak: the run finished before kill $k"
    wait "$mon" || true
    first=0
    break
  fi
  wait "$mon" || true
  first=0
done
if [ ! -f "$dir/killed/summary.json" ]; then
  "$bin" run "$dir/soak.toml" --resume "$dir/killed" >> "$dir/killed.log" 2>&1 &
  pid=$!
  rss_monitor "$pid" "$dir/rss_killed.csv" &
  wait "$pid"
  wait
fi

status=0
for f in history.csv breaks.csv snapshots/series.pvd; do
  if cmp -s "$dir/ref/$f" "$dir/killed/$f"; then echo "soak: $f identical"; else echo "soak: $f DIFFERS"; status=1; fi
done
last_ref=$(ls "$dir/ref/checkpoints" | tail -n 1)
last_killed=$(ls "$dir/killed/checkpoints" | tail -n 1)
if [ "$last_ref" = "$last_killed" ]; then
  # The header holds the writer's thread count and revision only; the system and outputs
  # sections follow: compare the files past their headers' common length.
  if cmp -s "$dir/ref/checkpoints/$last_ref" "$dir/killed/checkpoints/$last_killed"; then
    echo "soak: final checkpoint $last_ref identical"
  else
    echo "soak: final checkpoint $last_ref DIFFERS"; status=1
  fi
else
  echo "soak: final checkpoints differ in step ($last_ref, $last_killed)"; status=1
fi
python3 - "$dir" <<'PY' || status=1
import csv, json, sys
d = sys.argv[1]
skip = {"wall_time_s", "loop_time_s", "steps_per_s", "particle_steps_per_s", "peak_memory_bytes",
        "peak_memory_bytes_per_particle", "resumed_from_step"}
a = {k: v for k, v in json.load(open(d + "/ref/summary.json")).items() if k not in skip}
b = {k: v for k, v in json.load(open(d + "/killed/summary.json")).items() if k not in skip}
diff = sorted(k for k in set(a) | set(b) if a.get(k) != b.get(k))
print("soak: summary.json", "identical but for the last segment's timing" if not diff else "DIFFERS in " + ", ".join(diff))
rows = [(float(r["time_s"]), int(r["rss_kB"])) for r in csv.DictReader(open(d + "/rss_ref.csv"))]
if len(rows) >= 8:
    # Writing a snapshot or a checkpoint holds its buffers for a moment (the peaks), and the
    # allocator may keep that memory afterwards. Flat: the second half's median resident memory
    # within 5% of the first half's peak, which a leak outgrows.
    half = rows[-1][0] / 2
    a = sorted(r for t, r in rows if 0 < t <= half)
    b = sorted(r for t, r in rows if t > half)
    first, second = a[len(a) // 2], b[len(b) // 2]
    n = json.load(open(d + "/ref/summary.json"))["particles"]
    print(f"soak: resident memory of the uninterrupted run {first / 1024:.0f} MiB in its first half, {second / 1024:.0f} MiB in its "
          f"second ({(second / first - 1) * 100:+.1f}%, {second * 1024 / n:.0f} B a particle); peaks while writing "
          f"{max(a) / 1024:.0f} and {max(b) / 1024:.0f} MiB")
    if second > 1.05 * max(a):
        print("soak: memory grows")
        sys.exit(1)
sys.exit(1 if diff else 0)
PY
[ "$status" = 0 ] && echo "soak: passed" || echo "soak: FAILED"
exit "$status"
