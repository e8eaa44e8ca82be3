#!/usr/bin/env bash
# Reproduces the shipped model, models/default.safetensors (docs/TRAINING.md, "The default
# model"): fetches the photographs (scripts/fetch_photos.sh), generates the layered
# training set and a held-out set of another seed, trains configs/default-model.json
# (unsupervised, stage 1; rerunning resumes from the last checkpoint), exports the last
# checkpoint's weights, then evaluates them on the shared real samples beside the
# baselines (out/default-model/eval/*.md). Run it in the background:
#   nohup scripts/train_default_model.sh > out/default-model.log 2>&1 &
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/setup.sh
photos=$(scripts/fetch_photos.sh)
B=build/occflow
out=out/default-model
[ -f $out/layered-train/layered.json ] ||
  $B layered --photos "$photos" --out $out/layered-train --count 1600 --size 320x320 --seed 1
[ -f $out/layered-val/layered.json ] ||
  $B layered --photos "$photos" --out $out/layered-val --count 48 --size 320x320 \
    --seed 1000003 --val-fraction 0
resume=()
[ -f $out/run/checkpoints/last.safetensors ] && resume=(--resume)
[ -f $out/run/done ] || { $B train --config configs/default-model.json "${resume[@]}" && touch $out/run/done; }
$B export $out/run/checkpoints/last.safetensors -o models/default.safetensors \
  --note "scripts/train_default_model.sh: configs/default-model.json, layered photo scenes"
scripts/eval_real.sh models/default.safetensors $out/eval
