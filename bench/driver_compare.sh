#!/usr/bin/env bash
# Two Vulkan drivers (ICD manifests) side by side, alternated round by round on one
# build: one-pair `occflow infer` with the lite preset at 448 x 384, cold (an empty Mesa
# shader cache), the next two runs, and warm, end to end; `bench infer` (the same size)
# and `bench train` (lite, batch 4, 128 x 128). Prints one line a measurement and a median table.
# Defaults: A = Debian 12's lavapipe (Mesa 22.3), B = Mesa 25.0.7's (scripts/mesa25.sh).
# Usage: bench/driver_compare.sh [ROUNDS]   (env ICD_A, ICD_B, OUT, OCCFLOW_BIN)
set -euo pipefail
cd "$(dirname "$0")/.."
rounds=${1:-2}
bin=${OCCFLOW_BIN:-build/occflow}
out=${OUT:-out/driver-compare}
icd_a=${ICD_A:-/usr/share/vulkan/icd.d/lvp_icd.x86_64.json}
icd_b=${ICD_B:-$(scripts/mesa25.sh)}
mkdir -p "$out"
log="$out/results.tsv"
: >"$log"
echo "host: $(grep -m1 'model name' /proc/cpuinfo | cut -d: -f2 | sed 's/^ *//'), $(nproc) cores"
for icd in "$icd_a" "$icd_b"; do
  echo "driver: $(VK_ICD_FILENAMES=$icd "$bin" devices | awk 'NR==2' | sed 's/  */ /g')"
done

# The pair (synthetic, 448 x 384) and a lite model at its initialisation (one step at lr 0).
if [ ! -f "$out/lite.safetensors" ]; then
  "$bin" synth --out "$out/pair" --count 1 --size 384x448 --seed 5 >/dev/null
  "$bin" synth --out "$out/tiny" --count 2 --size 96x96 --seed 5 >/dev/null
  VK_ICD_FILENAMES=$icd_a "$bin" train --quiet --preset lite --dataset "synth:$out/tiny" \
    --val none --crop 64x64 --batch 1 --steps 1,0,0 --set stages.0.lr=0 --out "$out/lite-run"
  "$bin" export "$out/lite-run/checkpoints/last.safetensors" -o "$out/lite.safetensors" >/dev/null
fi
img1=$(ls "$out"/pair/data/*_img1.ppm | head -1)
img2=${img1%_img1.ppm}_img2.ppm

# infer LABEL ICD CACHE KIND: one end-to-end run; the wall time and occflow's own split.
infer() {
  local t0 t1 line
  t0=$(date +%s.%N)
  line=$(MESA_SHADER_CACHE_DIR=$3 VK_ICD_FILENAMES=$2 "$bin" infer "$img1" "$img2" \
    --model "$out/lite.safetensors" -o "$out/flow-$1.flo" 2>&1 | grep -m1 '^flow ')
  t1=$(date +%s.%N)
  local wall build run
  wall=$(awk "BEGIN{print $t1 - $t0}")
  build=$(echo "$line" | sed -E 's/.*graph build ([0-9.]+) s.*/\1/')
  run=$(echo "$line" | sed -E 's/.*run ([0-9.]+) s.*/\1/')
  printf '%s\t%s\t%.3f\t%s\t%s\n' "$1" "$4" "$wall" "$build" "$run" | tee -a "$log"
}
bench() {  # LABEL ICD KIND ARGS...: the median step (ms) of occflow bench
  local label=$1 icd=$2 kind=$3
  shift 3
  VK_ICD_FILENAMES=$icd "$bin" bench "$@" --json "$out/bench.json" >/dev/null 2>&1
  local ms
  ms=$(python3 -c "import json,sys; print(json.load(open(sys.argv[1]))['median_step_ms'])" "$out/bench.json")
  printf '%s\t%s\t%.1f\n' "$label" "$kind" "$ms" | tee -a "$log"
}
for r in $(seq 1 "$rounds"); do
  for side in a b; do
    if [ $side = a ]; then icd=$icd_a; else icd=$icd_b; fi
    cache="$out/cache-$side-$r"
    rm -rf "$cache"
    infer $side "$icd" "$cache" infer_cold_s
    # Mesa 22.3's cache is full only after the third run (each new process misses some
    # of its compute variants: 36, 45, then 47 entries), so warm is the fourth and fifth.
    infer $side "$icd" "$cache" infer_rerun_s
    infer $side "$icd" "$cache" infer_rerun_s
    infer $side "$icd" "$cache" infer_warm_s
    infer $side "$icd" "$cache" infer_warm_s
    bench $side "$icd" bench_infer_ms infer --preset lite --size 384x448 --batch 1 --warmup 1 --repeats 5
    bench $side "$icd" bench_train_ms train --preset lite --batch 4 --size 128x128 --warmup 1 --repeats 5
    rm -rf "$cache"
  done
done
cmp -s "$out/flow-a.flo" "$out/flow-b.flo" && echo "flow: bit-identical on both drivers" ||
  echo "flow: differs between the drivers"
python3 - "$log" <<'EOF'
import statistics, sys
rows = {}
for line in open(sys.argv[1]):
    f = line.rstrip('\n').split('\t')
    rows.setdefault((f[1], f[0]), []).append([float(x) for x in f[2:]])
print('| measurement (median) | A | B |')
print('|---|---:|---:|')
for kind in ['infer_cold_s', 'infer_rerun_s', 'infer_warm_s', 'bench_infer_ms', 'bench_train_ms']:
    cells = []
    for side in 'ab':
        v = rows.get((kind, side), [])
        if not v:
            cells.append('-')
        elif kind.startswith('infer'):
            med = [statistics.median(c) for c in zip(*v)]
            cells.append('%.2f (build %.2f, run %.2f)' % tuple(med))
        else:
            cells.append('%.1f' % statistics.median(c[0] for c in v))
    print('| %s | %s | %s |' % (kind, cells[0], cells[1]))
EOF
