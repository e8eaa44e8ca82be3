#!/usr/bin/env bash
# The independent check of one training step (SPEC §8): occflow writes a step dump of a
# tiny configuration with every switch on (refine, BDW, exclude_occlusion, inpainting,
# final_refine), and the PyTorch implementation (bench/check_dump.py, Debian's
# python3-torch) recomputes outputs, loss terms and every gradient from it. Run four
# times: with the correlation's feature normalisation (corr_normalize, SPEC §2.2 step 3) on
# and off, and with it on and one of L_s's edge weighting (lambdas.smooth_edge) and the
# multi-scale term (lambdas.multiscale) set; neither is SPEC.
# Usage: bench/dump_check.sh [WORKDIR]   (needs build/occflow and /usr/bin/python3 + torch)
set -euo pipefail
cd "$(dirname "$0")/.."
work=${1:-out/dump-check}
mkdir -p "$work"
build/occflow synth --out "$work/synth" --count 4 --size 80x80 --seed 3 > /dev/null
for variant in moments none edge multiscale; do
  norm=$variant lambdas='{"smooth": 0.05}'
  if [[ $variant == edge ]]; then norm=moments lambdas='{"smooth": 0.05, "smooth_edge": 10}'; fi
  # Weight 2: the multi-scale terms then carry most of every gradient, so the check tests
  # them hardest (docs/LOSSES.md has the errors at 0.05, 0.5 and 2).
  if [[ $variant == multiscale ]]; then norm=moments lambdas='{"smooth": 0.05, "multiscale": 2}'; fi
  cat > "$work/cfg-$variant.json" <<JSON
{"model": {"preset": "custom", "pyramid_channels": [8, 8, 8, 8, 8, 8], "nc": 8,
  "estimator_widths": [8, 8, 8, 8, 8], "context_widths": [8, 8, 8, 8, 8, 8],
  "appflow_encoder": [8, 8], "appflow_estimator": [8, 8, 8, 8, 8],
  "appflow_context": [8, 8, 8, 8, 8, 8], "final_refine": true, "corr_normalize": "$norm"},
 "crop": [64, 64], "batch": 1, "seed": 7, "loader_threads": 1,
 "train": [{"kind": "synth", "root": "$work/synth", "split": "train"}], "val": null,
 "stages": [{"name": "stage3", "steps": 1, "lr": 1e-5, "refine": true,
             "exclude_occlusion": true, "inpainting": true, "lambdas": $lambdas}],
 "out_dir": "$work/run-$variant"}
JSON
  echo "dump_check: corr_normalize $norm, lambdas $lambdas"
  build/occflow train --quiet --config "$work/cfg-$variant.json" \
    --dump-step "$work/step-$variant.safetensors"
  /usr/bin/python3 bench/check_dump.py "$work/step-$variant.safetensors" \
    "$work/step-$variant.checkpoint.safetensors"
done
