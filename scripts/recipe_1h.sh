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
mkdir -p $out/eval
echo "== held-out"
$B eval --dataset synth --root $out/synth-val --model $model \
  --method zero,farneback,dis-medium,deepflow,tvl1 --json $out/eval/held-out.json > $out/eval/held-out.md
tail -n 8 $out/eval/held-out.md
scripts/eval_real.sh $model $out/eval || echo "recipe_1h: the real samples are skipped"
