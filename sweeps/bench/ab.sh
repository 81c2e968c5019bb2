#!/usr/bin/env bash
# Two builds timed against each other on a machine whose speed drifts: `bench` calls of A
# and B alternate, N rounds, so that a slow minute hits both; prints each build's best and
# median lockstep rate, and its best ratio to scalar instructions in the same call.
#
#   sweeps/bench/ab.sh N BINARY_A BINARY_B [bench arguments]
#
# e.g. sweeps/bench/ab.sh 5 /tmp/before target/release/vbisweep --threads 1 --scenarios 2048
# Needs python3 (to read `bench --json`). Tested in tests/it/cli.rs.
set -euo pipefail

if [ $# -lt 3 ]; then
    echo "usage: $0 N BINARY_A BINARY_B [bench arguments]" >&2
    exit 2
fi
rounds=$1 a=$2 b=$3
shift 3
case $rounds in '' | *[!0-9]*) echo "ab: N must be a whole number, not '$rounds'" >&2; exit 2 ;; esac
for bin in "$a" "$b"; do
    [ -x "$bin" ] || { echo "ab: $bin is not an executable" >&2; exit 2; }
done
command -v python3 >/dev/null || { echo "ab: python3 not found" >&2; exit 2; }

out=$(mktemp)
trap 'rm -f "$out"' EXIT
# Each call's line is keyed by the build's place (A or B), so that one binary given twice
# still reads as two builds.
for _ in $(seq "$rounds"); do
    printf 'A ' >>"$out"
    "$a" bench --json "$@" >>"$out"
    printf 'B ' >>"$out"
    "$b" bench --json "$@" >>"$out"
done
python3 - "$out" "$a" "$b" <<'PY'
import json, statistics, sys

path, a, b = sys.argv[1:4]
runs = {"A": [], "B": []}
for line in open(path):
    key, _, doc = line.partition(" ")
    runs[key].append(json.loads(doc))
for key, name in (("A", a), ("B", b)):
    rates = [r["scenario_steps_per_s"] for r in runs[key]]
    ratios = [r["lockstep_speedup"] for r in runs[key] if r.get("lockstep_speedup")]
    best_ratio = f", best {max(ratios):.2f}x scalar instructions" if ratios else ""
    print(f"{name}: best {max(rates):.3e}, median {statistics.median(rates):.3e} "
          f"scenario-steps/s over {len(rates)} calls{best_ratio}")
PY
