#!/usr/bin/env bash
# The paper's Table 2 on our data (issue 33), training part: the 8 rows (every combination
# of boundary dilated warping, occlusion exclusion and inpainting) x SEEDS, each trained by
# `occflow train` with configs/ablation.json's shortened three-stage schedule (the same
# steps per stage for every row), on layered photo scenes whose camera motion carries
# content out of the frame and whose layers occlude one another. Resumes when rerun: a
# finished row is skipped, an interrupted one continues with --resume.
# Usage: scripts/ablation.sh      (env: SEEDS="1 2 3", OUT=out/ablation, STEPS=800,400,400,
#                                   COUNT=1000 training pairs, SIZE=160x160)
set -euo pipefail
cd "$(dirname "$0")/.."
out=${OUT:-out/ablation}
seeds=${SEEDS:-1 2 3}
steps=${STEPS:-800,400,400}
count=${COUNT:-1000}
size=${SIZE:-160x160}
B=build/occflow
[ -x "$B" ] || scripts/setup.sh
photos=${OCCFLOW_PHOTO_DIR:-$HOME/.cache/occflow/photos}
[ -d "$photos" ] || scripts/fetch_photos.sh
make_set() {  # DIR COUNT SEED
  [ -f "$1/.complete" ] && return
  rm -rf "$1"
  $B layered --out "$1" --count "$2" --size "$size" --seed "$3"
  touch "$1/.complete"
}
make_set "$out/data/train" "$count" 1
make_set "$out/data/val" 64 1000003
start=$(date +%s)
for seed in $seeds; do
  for m in 0 1 2 3 4 5 6 7; do
    bdw=$((m & 1)) occ=$(((m >> 1) & 1)) inp=$(((m >> 2) & 1))
    dir="$out/runs/seed$seed/bdw$bdw-occ$occ-inp$inp"
    [ -f "$dir/.complete" ] && continue
    resume=()
    [ -f "$dir/checkpoints/last.safetensors" ] && resume=(--resume)
    t=true f=false
    b=$([ $bdw = 1 ] && echo $t || echo $f)
    o=$([ $occ = 1 ] && echo $t || echo $f)
    i=$([ $inp = 1 ] && echo $t || echo $f)
    echo "== seed $seed: bdw $bdw, exclude_occlusion $occ, inpainting $inp ($dir)"
    # The row's switches on top of each stage's own: exclusion in stages 2 and 3, the
    # refinement and its inpainting loss in stage 3 (off with inpainting, as --ablation).
    $B train --config configs/ablation.json --out "$dir" --seed "$seed" --steps "$steps" \
      --dataset "synth:$out/data/train:train" --val "synth:$out/data/val:train" \
      --set "stages.0.bdw=$b" --set "stages.1.bdw=$b" --set "stages.2.bdw=$b" \
      --set "stages.1.exclude_occlusion=$o" --set "stages.2.exclude_occlusion=$o" \
      --set "stages.2.refine=$i" --set "stages.2.inpainting=$i" --quiet "${resume[@]}"
    touch "$dir/.complete"
  done
done
echo "ablation: all rows trained ($(( ($(date +%s) - start) / 60 )) minutes this run); checkpoints under $out/runs"
