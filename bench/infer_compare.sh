#!/usr/bin/env bash
# End-to-end `occflow infer` of one 448 x 384 pair (lite at its initialisation, the pair and
# model of bench/driver_compare.sh) for two or more builds, alternated round by round. Each
# build gets its own empty Mesa shader cache each round: one cold run, two reruns, three
# warm runs (Mesa 22.3's cache is full after the third). Prints one line a run (wall,
# occflow's graph build and run) and checks that every build wrote the same flow.
# Usage: bench/infer_compare.sh ROUNDS LABEL=BINARY [LABEL=BINARY ...]
#   bench/infer_compare.sh 2 old=/path/to/old/occflow new=build/occflow
# A label may carry environment: 'nors=env OCCFLOW_CONV_TUNING=dil_shared_rate1=0 build/occflow'.
set -euo pipefail
cd "$(dirname "$0")/.."
rounds=$1
shift
out=${OUT:-out/infer-compare}
mkdir -p "$out"
export VK_ICD_FILENAMES=${VK_ICD_FILENAMES:-/usr/share/vulkan/icd.d/lvp_icd.x86_64.json}
d=out/driver-compare
if [ ! -f $d/lite.safetensors ]; then
  b=build/occflow
  $b synth --out $d/pair --count 1 --size 384x448 --seed 5 >/dev/null
  $b synth --out $d/tiny --count 2 --size 96x96 --seed 5 >/dev/null
  $b train --quiet --preset lite --dataset "synth:$d/tiny" --val none --crop 64x64 --batch 1 \
    --steps 1,0,0 --set stages.0.lr=0 --out $d/lite-run
  $b export $d/lite-run/checkpoints/last.safetensors -o $d/lite.safetensors >/dev/null
fi
img1=$(ls $d/pair/data/*_img1.ppm | head -1)
img2=${img1%_img1.ppm}_img2.ppm
echo "host: $(grep -m1 'model name' /proc/cpuinfo | cut -d: -f2 | sed 's/^ *//'), $(nproc) cores"
for r in $(seq "$rounds"); do
  for side in "$@"; do
    label=${side%%=*} cmd=${side#*=}
    cache=$out/cache-$label
    rm -rf "$cache"
    for i in 1 2 3 4 5 6; do
      t0=$(date +%s.%N)
      # shellcheck disable=SC2086  # cmd is a command line (env VAR=... BINARY)
      line=$(MESA_SHADER_CACHE_DIR=$cache $cmd infer "$img1" "$img2" --model $d/lite.safetensors \
        -o "$out/flow-$label.flo" 2>&1 | grep -m1 '^flow ')
      t1=$(date +%s.%N)
      build=$(echo "$line" | sed -E 's/.*graph build ([0-9.]+) s.*/\1/')
      run=$(echo "$line" | sed -E 's/.*run ([0-9.]+) s.*/\1/')
      kind=warm
      [ $i = 1 ] && kind=cold
      [ $i = 2 ] || [ $i = 3 ] && kind=rerun
      printf '%s\tround %s\t%s\twall %.3f\tbuild %s\trun %s\n' "$label" "$r" $kind \
        "$(awk "BEGIN{print $t1 - $t0}")" "$build" "$run"
    done
  done
done
first=${1%%=*}
for side in "$@"; do
  label=${side%%=*}
  cmp -s "$out/flow-$first.flo" "$out/flow-$label.flo" || { echo "flow of $label differs from $first"; exit 1; }
done
echo "every build wrote the same flow"
