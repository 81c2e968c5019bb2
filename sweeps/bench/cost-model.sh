#!/usr/bin/env bash
# A cost model of the CPU lockstep engine that does not drift with the machine: on a
# shared 2-core machine without hardware counters, timings of one binary wander by ±25 %
# within minutes, so a change of a few per cent cannot be timed; these counts can be
# compared exactly between two builds.
#
#   sweeps/bench/cost-model.sh [BINARY] [extra bench arguments]
#
# Runs `BINARY bench --threads 1 --scenarios 64` (default BINARY target/release/vbisweep;
# SCENARIOS sets the 64, TOP the number of costliest blocks listed, MCPU the core, LANES
# the lanes a group when a trial build changes lockstep::W from its 8) under
# Valgrind (callgrind, per instruction, with its cache model, which takes this machine's
# cache sizes), then, for the lockstep engine's code (the functions `pulp` compiles per
# instruction set, and the out-of-line slow path of its shape lookup), prints:
#   - instructions per lane-step and per group step (W lanes);
#   - the hot code's size in 64-byte lines (executed at least once per two group steps)
#     and the most of them that share one set of a 32 KB, 8-way instruction cache (Zen 3's
#     and most x86 cores'; over 8: those lines evict each other every step);
#   - Valgrind's first-level instruction and data misses per group step;
#   - llvm-mca's estimate of the cycles per group step on the core given by MCPU
#     (default znver3): each executed basic block's steady-state cycles, weighted by how
#     often it ran. The back end only (no front end, caches or mispredictions), and a
#     block's cycles as if it looped on itself (a short block whose result feeds itself
#     counts its whole latency); beside it the ports' bound alone (each block's
#     throughput without its dependencies). Comparisons between builds, not times;
#   - the masked stores executed (which neither model charges: see below);
#   - the blocks that cost most, each with its ports' bound (far below its cycles: a
#     dependency chain);
#   - with SOURCE=1 and a build with line tables, the cycles and instructions by source
#     line (see SOURCE below).
# Both models missed what timing showed: changes that cut the
# modelled cycles by up to 9 %, or the instructions by 3.5 %, ran 0.5-3.5 % slower
# (docs/speed.md). Time a change with ab.sh before keeping it.
# Needs valgrind, objdump, python3 and llvm-mca (Debian: valgrind, binutils, python3,
# llvm-14), and addr2line (binutils) for SOURCE. Not part of the tests.
set -euo pipefail

bin=${1:-target/release/vbisweep}
shift || true
mcpu=${MCPU:-znver3}
mca=$(command -v llvm-mca || command -v llvm-mca-14 || true)
for tool in valgrind objdump python3; do
    command -v "$tool" >/dev/null || { echo "cost-model: $tool not found" >&2; exit 2; }
done
[ -n "$mca" ] || { echo "cost-model: llvm-mca not found (Debian: llvm-14)" >&2; exit 2; }
[ -x "$bin" ] || { echo "cost-model: $bin is not an executable (build it: cargo build --release)" >&2; exit 2; }

tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
valgrind --tool=callgrind --dump-instr=yes --cache-sim=yes \
    --callgrind-out-file="$tmp/callgrind" \
    "$bin" bench --threads 1 --scenarios "${SCENARIOS:-64}" --json "$@" >"$tmp/bench" 2>"$tmp/valgrind" || {
    cat "$tmp/valgrind" >&2
    exit 2
}

python3 - "$tmp" "$bin" "$mca" "$mcpu" <<'PY'
import collections, json, os, re, subprocess, sys

tmp, binary, mca, mcpu = sys.argv[1:5]
bench = json.loads(open(f"{tmp}/bench").read())
lanes = int(os.environ.get("LANES", "8"))  # lockstep::W, on every instruction set
group_steps = bench["scenario_steps"] / bench["lockstep_efficiency"] / lanes
print(f"bench {bench['case']}: {bench['scenarios']} scenarios, {bench['scenario_steps']} "
      f"scenario-steps, {bench['instruction_set']}, "
      f"{bench['mean_iterations_per_step']:.3f} iterations/step, "
      f"lockstep efficiency {bench['lockstep_efficiency']:.3f}")

# Per-instruction event counts of the functions pulp compiles per instruction set, and of
# the shape lookup's slow path (`HermiteShapes::relocate`, kept out of line on purpose).
events, counts, names = [], {}, {}
current, address, after_call = "", 0, False
for line in open(f"{tmp}/callgrind"):
    line = line.rstrip("\n")
    if line.startswith("events:"):
        events = line.split()[1:]
        continue
    m = re.match(r"^(c?fn)=\((\d+)\)(?: (.*))?$", line)
    if m:
        kind, key, name = m.groups()
        if name:
            names[key] = name
        if kind == "fn":
            current = names.get(key, "")
        continue
    if line.startswith("calls="):
        after_call = True
        continue
    if not line or line[0] not in "0123456789+-*":
        continue
    fields = line.split()
    a = fields[0]
    if a.startswith("0x"):
        address = int(a, 16)
    elif a.startswith("+"):
        address += int(a[1:])
    elif a.startswith("-"):
        address -= int(a[1:])
    if after_call:  # the inclusive cost of a call, not this instruction's own
        after_call = False
        continue
    if ("pulp::x86" in current and "imp_fastcall" in current) or "HermiteShapes::relocate" in current:
        values = [int(v) for v in fields[2:]] + [0] * len(events)
        old = counts.get(address, [0] * len(events))
        counts[address] = [o + v for o, v in zip(old, values)]
if not counts:
    sys.exit("cost-model: no lockstep code ran (the bench's CPU engine is lockstep?)")
ev = {e: i for i, e in enumerate(events)}
total = {e: sum(c[i] for c in counts.values()) for e, i in ev.items()}
print(f"\nlockstep code: {total['Ir'] / group_steps / lanes:.0f} instructions per lane-step, "
      f"{total['Ir'] / group_steps:.0f} per group step of {lanes} lanes")

# Hot code and its instruction-cache sets (32 KB, 8 ways, 64-byte lines: 64 sets).
line_runs = collections.Counter()
for a, c in counts.items():
    line_runs[a >> 6] = max(line_runs[a >> 6], c[ev["Ir"]])
hot = [l for l, n in line_runs.items() if n >= 0.5 * group_steps]
per_set = collections.Counter(l % 64 for l in hot)
over = sum(1 for v in per_set.values() if v > 8)
print(f"hot code: {len(hot)} lines of 64 B ({len(hot) * 64 / 1024:.1f} KB); "
      f"most in one set of a 32 KB 8-way cache: {max(per_set.values())} "
      f"({over} sets over 8 ways)")
for e, label in (("I1mr", "instruction"), ("D1mr", "data read"), ("D1mw", "data write")):
    if e in ev:
        print(f"Valgrind's first-level {label} misses: {total[e] / group_steps:.1f} per group step")

# Basic blocks of the executed instructions, each through llvm-mca.
lo, hi = min(counts), max(counts)
dis = subprocess.run(["objdump", "-d", "--no-show-raw-insn", f"--start-address={lo}",
                      f"--stop-address={hi + 16}", binary],
                     capture_output=True, text=True, check=True).stdout
blocks, block, masked = [], [], 0
for line in dis.splitlines():
    m = re.match(r"\s*([0-9a-f]+):\s+(\S+)\s*(.*)", line)
    if not m:
        continue
    a, op, args = int(m.group(1), 16), m.group(2), m.group(3)
    if a in counts and "maskmov" in op and args.split("#")[0].strip().endswith(")"):
        masked += counts[a][ev["Ir"]]
    if a not in counts:
        if block:
            blocks.append(block)
            block = []
        continue
    if block and counts[block[-1][0]][ev["Ir"]] != counts[a][ev["Ir"]]:
        blocks.append(block)
        block = []
    block.append((a, op, re.sub(r"<[^>]*>", "", args.split("#")[0]).strip()))
    if op.startswith(("j", "call", "ret")):
        blocks.append(block)
        block = []
if block:
    blocks.append(block)
cycles, resources, costly = 0.0, 0.0, []
for b in blocks:
    runs = counts[b[0][0]][ev["Ir"]] / group_steps
    body = [f"{op} {args}" for _, op, args in b if not op.startswith(("j", "call"))]
    if runs < 0.3 or not body:
        continue
    out = subprocess.run([mca, f"-mcpu={mcpu}", "-iterations=100", "-"],
                         input="\n".join(body), capture_output=True, text=True).stdout
    m = re.search(r"Total Cycles:\s+(\d+)", out)
    r = re.search(r"Block RThroughput:\s+([0-9.]+)", out)
    if not m or not r:
        continue
    per_run = int(m.group(1)) / 100
    cycles += per_run * runs
    resources += float(r.group(1)) * runs
    costly.append((per_run * runs, b[0][0], len(b), runs, per_run, float(r.group(1))))
print(f"llvm-mca ({mcpu}): {cycles:.0f} cycles per group step (back end only); "
      f"{resources:.0f} by the execution ports' throughput alone")
# Neither model charges what a masked store costs on this core: a build with 53 per group
# step (selects on memory, "new value in these lanes, else the old") ran 20-26 % slower
# than one without at about the same modelled cycles (measured): ~15 cycles each.
print(f"masked stores (vmaskmov, vpmaskmov): {masked / group_steps:.1f} per group step")
print("costliest blocks (cycles per group step, address, instructions, runs per group step, "
      "cycles per run, ports' bound per run: far below the cycles, a dependency chain):")
for c, a, n, runs, per, rt in sorted(costly, reverse=True)[:int(os.environ.get("TOP", "10"))]:
    print(f"  {c:7.0f}  {a:#x}  {n:4d}  {runs:6.1f}  {per:6.1f}  {rt:6.1f}")

# With SOURCE=1 and a binary built with line tables (CARGO_PROFILE_RELEASE_DEBUG=
# line-tables-only), the modelled cycles and the instructions executed per group step by
# the project's source line that they were inlined from: the innermost frame in src/
# (SOURCE=outer: the outermost), passing over the frames of files matching SKIP (default
# the whole-lane operators' lockstep/lanes.rs; SKIP= keeps them), and, with AT, those of
# files not matching AT (AT=step.rs: by the step's own lines, i.e. its stages).
if os.environ.get("SOURCE"):
    outer = os.environ["SOURCE"] == "outer"
    skip = os.environ.get("SKIP", "lockstep/lanes.rs")  # frames passed over (the whole-lane operators')
    at = os.environ.get("AT")  # only frames of files matching AT (AT=step.rs: by the step's lines)
    # Each block's modelled cycles shared evenly among its instructions.
    block_at = {b[0][0]: b for b in blocks}
    share = {ia: c / len(block_at[a]) for c, a, *_ in costly for ia, _, _ in block_at[a]}
    addrs = sorted(counts)
    # -a: each address, then its frames, innermost first.
    out = subprocess.run(["addr2line", "-a", "-i", "-e", binary] + [f"{a:#x}" for a in addrs],
                         capture_output=True, text=True).stdout
    frames, cur = {}, None
    for line in out.splitlines():
        if line.startswith("0x"):
            cur = int(line, 16)
            frames[cur] = []
        elif cur is not None:
            frames[cur].append(line.split(" (discriminator")[0])

    def source_line(a):
        ours = [f for f in frames.get(a, []) if "/src/" in f and "/.cargo/" not in f
                and "/rustc/" not in f and not (skip and re.search(skip, f))
                and not (at and not re.search(at, f))]
        key = (ours[-1] if outer else ours[0]) if ours else "(other)"
        return key[key.find("/src/") + 1:] if "/src/" in key else key

    by_line = collections.defaultdict(lambda: [0.0, 0.0])
    for a in addrs:
        key = source_line(a)
        by_line[key][0] += share.get(a, 0.0)
        by_line[key][1] += counts[a][ev["Ir"]] / group_steps
    # SHOW=file:line lists that line's executed instructions (runs per group step).
    if os.environ.get("SHOW"):
        text = {ia: f"{op} {args}" for b in blocks for ia, op, args in b}
        for a in addrs:
            if source_line(a).endswith(os.environ["SHOW"]):
                print(f"  {a:#x} {counts[a][ev['Ir']] / group_steps:6.1f}  {text.get(a, '?')}")
    print("by source line (modelled cycles, instructions, per group step):")
    for k, (c, i) in sorted(by_line.items(), key=lambda kv: -kv[1][0])[:int(os.environ.get("TOP", "10"))]:
        print(f"  {c:7.0f}  {i:7.0f}  {k}")
PY
