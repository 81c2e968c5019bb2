#!/bin/sh
# The GPU measured on the machine it runs on, in one call: `bench --backend gpu` in f32 and
# f64, `check` (CPU against GPU) on the Fig. 10 sweep, a map-sized sweep, and the sprung
# rail-vehicle bench (`bench --case rail`, f64 and f32); then one table
# (adapter, precision, workload, scenario-steps/s, lockstep efficiency, largest CPU/GPU
# difference). Made for a GPU machine with no Rust toolchain and no network: it runs a
# release binary built elsewhere, finds the Vulkan loader and the NVIDIA driver's ICD, or
# says what is missing (exit 3).
#
#   sh sweeps/bench/gpu.sh [BINARY]          (default: target/release/vbisweep, ./vbisweep)
#
# Sizes (defaults for an H100; the test on lavapipe sets them small):
#   VBISWEEP_GPU_SCENARIOS  bench scenarios                 (default 1000000)
#   VBISWEEP_GPU_SAMPLE     scenarios `check` compares      (default 64)
#   VBISWEEP_GPU_CHECK      the check's sweep               (default sweeps/paper/fig10-speed.toml)
#   VBISWEEP_GPU_MAP        the map-sized sweep             (default sweeps/paper/beyond-map.toml)
#   VBISWEEP_GPU_OUT        scratch folder                  (default a fresh one under /tmp)
set -u
cd "$(dirname "$0")/../.." || exit 3

bin=${1:-}
if [ -z "$bin" ]; then
    for b in target/release/vbisweep ./vbisweep; do
        [ -x "$b" ] && { bin=$b; break; }
    done
fi
if [ -z "$bin" ] || [ ! -x "$bin" ]; then
    echo "gpu.sh: no vbisweep binary (give its path, or build one: cargo build --release)" >&2
    exit 3
fi

# --- the Vulkan loader ---
have_loader() {
    ldconfig -p 2>/dev/null | grep -q 'libvulkan\.so\.1' && return 0
    for d in $(echo "${LD_LIBRARY_PATH:-}" | tr ':' ' ') /usr/lib/x86_64-linux-gnu /usr/lib64 /usr/lib; do
        [ -e "$d/libvulkan.so.1" ] && return 0
    done
    return 1
}
if ! have_loader && [ -d .gl ] && [ "$(id -u)" = 0 ]; then
    # Loader packages carried beside the checkout (`apt-get download libvulkan1` elsewhere).
    for f in .gl/*.deb; do [ -e "$f" ] && dpkg -x "$f" /; done
    ldconfig
fi
if ! have_loader; then
    echo "gpu.sh: no Vulkan loader (libvulkan.so.1) on this machine: install libvulkan1, or put its .deb in .gl/ beside the checkout (then run as root)" >&2
    exit 3
fi

# --- the driver (ICD): the NVIDIA one unless the caller chose one ---
if [ -z "${VK_ICD_FILENAMES:-}" ] && [ -z "${VK_DRIVER_FILES:-}" ]; then
    icd=""
    for f in /usr/share/vulkan/icd.d/nvidia_icd.json /etc/vulkan/icd.d/nvidia_icd.json \
        /usr/local/nvidia/share/vulkan/icd.d/nvidia_icd.json /usr/local/share/vulkan/icd.d/nvidia_icd.json; do
        [ -e "$f" ] && { icd=$f; break; }
    done
    if [ -n "$icd" ]; then
        export VK_ICD_FILENAMES="$icd" VK_DRIVER_FILES="$icd"
    else
        echo "gpu.sh: note: no NVIDIA Vulkan ICD (nvidia_icd.json) in the usual places; trying whatever driver the loader finds (set VK_ICD_FILENAMES to choose)" >&2
    fi
fi
export WGPU_BACKEND=vulkan
[ -n "${XDG_RUNTIME_DIR:-}" ] || export XDG_RUNTIME_DIR=/tmp

scenarios=${VBISWEEP_GPU_SCENARIOS:-1000000}
sample=${VBISWEEP_GPU_SAMPLE:-64}
check_sweep=${VBISWEEP_GPU_CHECK:-sweeps/paper/fig10-speed.toml}
map_sweep=${VBISWEEP_GPU_MAP:-sweeps/paper/beyond-map.toml}
out=${VBISWEEP_GPU_OUT:-$(mktemp -d /tmp/vbisweep-gpu.XXXXXX)}
mkdir -p "$out"
failed=0

# A field of a one-line JSON object (numbers and strings; null → "–").
field() {
    v=$(tr -d '\n' <"$1" | sed -n "s/.*\"$2\": *\(\"[^\"]*\"\|[^,}]*\).*/\1/p" | tr -d '"' | sed 's/ *$//')
    [ -z "$v" ] || [ "$v" = null ] && v="–"
    echo "$v"
}
# The largest difference `check` reports (its judged rows), and its verdict.
check_max() {
    awk '/^verdict:/ { next } NR > 2 && $2 ~ /^[0-9.]+e-?[0-9]+$/ && $0 !~ /not judged/ { if ($2 + 0 > m) m = $2 + 0 } END { printf "%.3e", m }' "$1"
}

rows=""
row() { rows="$rows$(printf '%-44s %-9s %-34s %14s %10s %12s' "$1" "$2" "$3" "$4" "$5" "$6")
"; }

# One `bench --backend gpu` row: $1 the case's arguments, $2 its label, $3 what it counts,
# $4 the precision, $5 the files' stem.
bench_row() {
    j="$out/$5-$4.json"
    # $1 is split into its arguments on purpose.
    # shellcheck disable=SC2086
    if "$bin" bench --backend gpu --precision "$4" $1 --json >"$j" 2>"$out/$5-$4.err"; then
        row "$(field "$j" adapter)" "$4" "$2, $(field "$j" scenarios) $3" \
            "$(field "$j" scenario_steps_per_s | awk '{ printf "%.3e", $1 }')" \
            "$(field "$j" lockstep_efficiency | awk '{ printf "%.3f", $1 }')" "–"
    else
        failed=1
        row "(failed: $(tail -n 1 "$out/$5-$4.err"))" "$4" "$2" "–" "–" "–"
    fi
}

# 1. bench, f32 and f64
for p in f32 f64; do
    bench_row "--scenarios $scenarios" "bench paper" scenarios "$p" bench
done

# 2. check on the Fig. 10 sweep, f64 and f32
for p in f64 f32; do
    if "$bin" check "$check_sweep" --sample "$sample" --precision "$p" >"$out/check-$p.txt" 2>&1; then
        verdict=PASS
    else
        verdict=FAIL
        failed=1
    fi
    row "$(sed -n 's/.* and \(.*\) (F[0-9]*); tolerance.*/\1/p' "$out/check-$p.txt")" "$p" \
        "check $(basename "$check_sweep" .toml), $sample: $verdict" "–" "–" "$(check_max "$out/check-$p.txt")"
done

# 3. a map-sized sweep on the GPU (f32), and its CPU comparison on a sample
if "$bin" run "$map_sweep" --out "$out/map" --backend gpu --force >"$out/map.log" 2>&1; then
    s="$out/map/summary.json"
    if "$bin" check "$map_sweep" --sample "$sample" --precision f32 >"$out/check-map.txt" 2>&1; then verdict=PASS; else verdict=FAIL; failed=1; fi
    row "$(field "$s" adapter)" "$(field "$s" precision)" "run $(basename "$map_sweep" .toml), $(field "$s" scenarios): $verdict" \
        "$(field "$s" scenario_steps_per_s | awk '{ printf "%.3e", $1 }')" \
        "$(field "$s" lockstep_efficiency | awk '{ printf "%.3f", $1 }')" "$(check_max "$out/check-map.txt")"
else
    failed=1
    row "(failed: $(tail -n 1 "$out/map.log"))" "f32" "run $(basename "$map_sweep" .toml)" "–" "–" "–"
fi

# 4. the sprung rail vehicles (8 coaches, 32 axles, 101 speeds), f64 and f32
for p in f64 f32; do
    bench_row "--case rail" "bench rail" passages "$p" rail
done

printf '%-44s %-9s %-34s %14s %10s %12s\n' adapter precision workload "steps/s" lockstep "max CPU/GPU"
printf '%s' "$rows"
echo "(outputs in $out)"
exit $failed
