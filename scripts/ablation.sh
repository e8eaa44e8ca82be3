#!/usr/bin/env bash
# The paper's Table 2 on our data (issue 33), training part: the 8 rows (every combination
# of boundary dilated warping, occlusion exclusion and inpainting) x SEEDS, each trained by
# `occflow train` with configs/ablation.json's shortened three-stage schedule (the same
# steps per stage for every row), on layered photo scenes whose camera motion carries
# content out of the frame and whose layers occlude one another.
#
# Rows that agree up to a stage boundary share that stage's run: stage 1 depends on BDW
# alone, stage 2 on BDW and exclusion, stage 3 on all three. Each stage is its own
# `occflow train --steps S1,0,0` (then S1,S2,0, then S1,S2,S3) with --resume, and a row
# is copied to its siblings at the boundary, so a seed trains 2 + 4 + 8 stages instead of
# 24. A resumed run continues bit for bit where the uninterrupted one would be (the
# loader, Adam and the schedules are functions of the step), so every row is exactly the
# run it would be alone. Resumes when rerun: finished stages are skipped, an interrupted
# one continues from its last checkpoint.
# Usage: scripts/ablation.sh      (env: SEEDS="1 2 3", OUT=out/ablation, STEPS=800,400,400,
#                                   OCCFLOW_BIN=build/occflow,
#                                   COUNT=1000 training pairs, SIZE=160x160)
set -euo pipefail
cd "$(dirname "$0")/.."
out=${OUT:-out/ablation}
seeds=${SEEDS:-1 2 3}
steps=${STEPS:-800,400,400}
count=${COUNT:-1000}
size=${SIZE:-160x160}
IFS=, read -r s1 s2 s3 <<<"$steps"
B=${OCCFLOW_BIN:-build/occflow}  # a copy keeps a long run safe from rebuilds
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
tf() { [ "$1" = 1 ] && echo true || echo false; }
# train SEED BDW OCC INP STAGE: the row's run up to the end of STAGE (1, 2 or 3).
train() {
  local seed=$1 bdw=$2 occ=$3 inp=$4 k=$5
  local dir="$out/runs/seed$seed/bdw$bdw-occ$occ-inp$inp" marker
  marker=$([ "$k" = 3 ] && echo .complete || echo ".stage$k")
  [ -f "$dir/$marker" ] && return
  local st=("$s1" 0 0)
  [ "$k" -ge 2 ] && st[1]=$s2
  [ "$k" -ge 3 ] && st[2]=$s3
  local resume=()
  [ -f "$dir/checkpoints/last.safetensors" ] && resume=(--resume)
  local b o i
  b=$(tf "$bdw") o=$(tf "$occ") i=$(tf "$inp")
  echo "== seed $seed, stage $k: bdw $bdw, exclude_occlusion $occ, inpainting $inp ($dir)"
  # The row's switches on top of each stage's own: exclusion in stages 2 and 3, the
  # refinement and its inpainting loss in stage 3 (off with inpainting, as --ablation).
  $B train --config configs/ablation.json --out "$dir" --seed "$seed" \
    --steps "${st[0]},${st[1]},${st[2]}" \
    --dataset "synth:$out/data/train:all" --val "synth:$out/data/val:all" \
    --set "stages.0.bdw=$b" --set "stages.1.bdw=$b" --set "stages.2.bdw=$b" \
    --set "stages.1.exclude_occlusion=$o" --set "stages.2.exclude_occlusion=$o" \
    --set "stages.2.refine=$i" --set "stages.2.inpainting=$i" --quiet "${resume[@]}"
  touch "$dir/$marker"
}
# branch SEED FROM TO: TO starts as a copy of FROM at FROM's stage boundary.
branch() {
  local from="$out/runs/seed$1/$2" to="$out/runs/seed$1/$3"
  [ -d "$to" ] && return
  rm -rf "$to.tmp"
  cp -r "$from" "$to.tmp"
  mv "$to.tmp" "$to"
}
# lane SEED BDW: the four rows of one BDW value, which share nothing with the other four.
lane() {
  local seed=$1 b=$2 o
  train "$seed" "$b" 0 0 1
  branch "$seed" "bdw$b-occ0-inp0" "bdw$b-occ1-inp0"
  for o in 0 1; do train "$seed" "$b" "$o" 0 2; done
  for o in 0 1; do branch "$seed" "bdw$b-occ$o-inp0" "bdw$b-occ$o-inp1"; done
  for m in 0 1 2 3; do train "$seed" "$b" $((m & 1)) $((m >> 1)) 3; done
}
# Two lanes side by side, one lavapipe thread each: on 2 cores that trains ~1.75x the steps
# of one process on two threads (docs/TRAINING.md), and the rows stay bit-identical.
lanes=${LANES:-2}
start=$(date +%s)
jobs=()
for seed in $seeds; do for b in 0 1; do jobs+=("$seed $b"); done; done
failed() {
  echo "ablation: a lane failed (its log: $out/lane-*.log); stopping the others" >&2
  kill $(jobs -rp) 2>/dev/null
  wait
  exit 1
}
for j in "${jobs[@]}"; do
  while [ "$(jobs -rp | wc -l)" -ge "$lanes" ]; do wait -n || failed; done
  echo "ablation: lane seed ${j% *}, bdw ${j#* } (log $out/lane-${j/ /-}.log)"
  # shellcheck disable=SC2086
  (
    [ "$lanes" -gt 1 ] && export LP_NUM_THREADS=1
    lane $j
  ) > "$out/lane-${j/ /-}.log" 2>&1 &
done
while [ "$(jobs -rp | wc -l)" -gt 0 ]; do wait -n || failed; done
echo "ablation: all rows trained ($(( ($(date +%s) - start) / 60 )) minutes this run); checkpoints under $out/runs"
