#!/usr/bin/env bash
# The 1-hour recipe (docs/TRAINING.md, "The 1-hour recipe"): synthesises a training set and
# a held-out set of another seed, trains configs/synth-1h.json (about an hour on a 2-core
# lavapipe machine; rerunning resumes), then evaluates the model beside the baselines on
# the held-out set and on every shared real sample present (../shared/data or
# $OCCFLOW_TEST_DATA). Tables go to out/recipe-1h/eval/*.md.
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/setup.sh
B=build/occflow
out=out/recipe-1h
# The demo's scenes (fine textures, no stripes), frames larger than the 64 x 64 crop; the
# held-out set from another seed.
scene=(--detail 8 --stripes 0 --val-fraction 0)
[ -f $out/synth-train/synth.json ] ||
  $B synth --out $out/synth-train --count 2000 --size 144x144 --seed 1 "${scene[@]}"
[ -f $out/synth-val/synth.json ] ||
  $B synth --out $out/synth-val --count 48 --size 128x128 --seed 2000003 "${scene[@]}"
resume=()
[ -f $out/checkpoints/last.safetensors ] && resume=(--resume)
[ -f $out/done ] || { $B train --config configs/synth-1h.json "${resume[@]}" && touch $out/done; }

model=$out/checkpoints/last.safetensors
methods=zero,farneback,dis-medium,deepflow,tvl1
data=${OCCFLOW_TEST_DATA:-../shared/data}
mkdir -p $out/eval
run_eval() {  # NAME DATASET ROOT
  echo "== $1"
  $B eval --dataset "$2" --root "$3" --model $model --method $methods \
    --json "$out/eval/$1.json" > "$out/eval/$1.md"
  tail -n 8 "$out/eval/$1.md"
}
run_eval held-out synth $out/synth-val
if [ -d "$data" ]; then
  run_eval middlebury middlebury "$data/middlebury"
  run_eval sintel-clean sintel-clean "$data/sintel"
  run_eval sintel-final sintel-final "$data/sintel"
  run_eval kitti2012 kitti2012 "$data/kitti2012"
  run_eval kitti2015 kitti2015 "$data/kitti2015"
  run_eval chairs chairs "$data/flyingchairs"
else
  echo "recipe_1h: $data not found; the real samples are skipped"
fi
