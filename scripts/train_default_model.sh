#!/usr/bin/env bash
# Reproduces the shipped model, models/default.safetensors (docs/TRAINING.md, "The default
# model"): fetches the photographs and videos (scripts/fetch_photos.sh), generates the
# layered training set and a held-out set of another seed, trains configs/default-model.json
# (unsupervised, SPEC's stage-1 losses; its last four stages add opencv-doc's videos as
# real footage, the last two scenes with larger motions too), fine-tunes those weights with
# configs/default-model-census.json (the census stage: lambda_p 0.1, lambda_c 0.02), then
# with configs/default-model-frames.json and configs/default-model-frames2.json (two cycles
# of the same lambdas with chair-like frames added to the mix), exports the last
# checkpoint's weights, then evaluates them on the shared real samples beside the
# baselines (out/default-model/eval/*.md). Rerunning resumes each run from its last
# checkpoint. Run it in the background:
#   nohup scripts/train_default_model.sh > out/default-model.log 2>&1 &
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/setup.sh
photos=$(scripts/fetch_photos.sh)
B=build/occflow
out=out/default-model
[ -f $out/layered-train/layered.json ] ||
  $B layered --photos "$photos" --out $out/layered-train --count 1600 --size 320x320 --seed 1
# Larger motions (foreground up to 96 px, camera up to 48; the last stage's extra scenes).
[ -f $out/layered-large/layered.json ] ||
  $B layered --photos "$photos" --out $out/layered-large --count 800 --size 320x320 --seed 2 \
    --motion 96 --bg-motion 48 --min-motion 1
# Chair-like frames: 60 % of the layers are a seat on thin legs (the frames stage's scenes).
[ -f $out/layered-frames/layered.json ] ||
  $B layered --photos "$photos" --out $out/layered-frames --count 800 --size 320x320 --seed 4 \
    --frames 0.6 --motion 96 --min-motion 1
[ -f $out/layered-val/layered.json ] ||
  $B layered --photos "$photos" --out $out/layered-val --count 48 --size 320x320 \
    --seed 1000003 --val-fraction 0
# The config names the videos by a path inside the output folder (no user's home in it).
mkdir -p $out
ln -sfn "$photos/videos" $out/videos
# Trains CONFIG, resuming its run in RUN_DIR when it has a checkpoint (a finished run
# resumes into nothing: its last checkpoint is the last step).
train_run() {  # CONFIG RUN_DIR
  local resume=()
  [ -f "$2/checkpoints/last.safetensors" ] && resume=(--resume)
  $B train --config "$1" "${resume[@]}"
}
train_run configs/default-model.json $out/run
$B export $out/run/checkpoints/last.safetensors -o $out/stage1f.safetensors \
  --note "scripts/train_default_model.sh: configs/default-model.json, layered photo scenes"
# The census stage: 2,000 steps from those weights (Adam from zero) with the photometric term at a
# tenth and the census term at twice SPEC's weight (docs/TRAINING.md, "The photometric term
# chooses the water's wrong flow").
train_run configs/default-model-census.json $out/census-run
$B export $out/census-run/checkpoints/last.safetensors -o $out/census.safetensors \
  --note "scripts/train_default_model.sh: after configs/default-model-census.json"
# The frames stages: twice 3,000 steps at 3e-5 (cosine), each from the weights before it
# with Adam at zero, the chair-like frames added (docs/TRAINING.md, "The default model").
train_run configs/default-model-frames.json $out/frames-run
$B export $out/frames-run/checkpoints/last.safetensors -o $out/frames.safetensors \
  --note "scripts/train_default_model.sh: after configs/default-model-frames.json"
train_run configs/default-model-frames2.json $out/frames2-run
$B export $out/frames2-run/checkpoints/last.safetensors -o models/default.safetensors \
  --note "scripts/train_default_model.sh: configs/default-model.json, then -census, -frames and -frames2 (lambda_p 0.1, lambda_c 0.02; chair-like frames in the last two)"
scripts/eval_real.sh models/default.safetensors $out/eval
