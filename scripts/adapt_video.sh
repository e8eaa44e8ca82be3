#!/usr/bin/env bash
# Test-time adaptation on a clip, measured on frames it did not see (docs/INFERENCE.md,
# "On video"): adapt a model on the first half of a video's pairs, then compare SPEC's
# unsupervised losses of the model before and after on the second half (and on the first
# half, which it saw). A loss is measured as an adaptation at learning rate 0 over every
# pair once, on whole frames. Usage:
#   scripts/adapt_video.sh [VIDEO [STEPS [OUT [MODEL]]]]
# Defaults: opencv-doc's tree.avi from scripts/fetch_photos.sh, 200 steps, out/adapt-video,
# the shipped model.
set -euo pipefail
cd "$(dirname "$0")/.."
photos=${OCCFLOW_PHOTO_DIR:-$HOME/.cache/occflow/photos}
video=${1:-$photos/videos/tree.avi}
steps=${2:-200}
out=${3:-out/adapt-video}
model=${4:-models/default.safetensors}
B=build/occflow
[ -f "$video" ] || { echo "adapt_video: $video not found (run scripts/fetch_photos.sh)" >&2; exit 1; }
mkdir -p "$out"
total=$($B infer --model "$model" --video "$video" --pairs 0:1 --out "$out/probe" 2>&1 |
  sed -n 's/.* of \([0-9]*\)),.*/\1/p')
[ -n "$total" ] && [ "$total" -ge 4 ] || { echo "adapt_video: $video has too few pairs" >&2; exit 1; }
half=$((total / 2))
seen="0:$half"                     # pairs 0..half-1: frames 0..half
unseen="$((half + 1)):$total"      # frames half+1..total: none of them seen
n_seen=$half n_unseen=$((total - half - 1))
echo '{"max_crop_pixels": 16777216, "early_stop": {"enabled": false}}' > "$out/measure.json"

loss_of() {  # MODEL RANGE PAIRS -> "loss photo census"
  $B infer --model "$1" --video "$video" --pairs "$2" --adapt "$3" --adapt-lr 0 \
    --adapt-config "$out/measure.json" --out "$out/measure" 2>&1 |
    sed -n 's/.*means over the steps: loss \([0-9.]*\), photo \([0-9.]*\), census \([0-9.]*\)).*/\1 \2 \3/p'
}

echo "== adapting on pairs $seen of $total ($steps steps at most)"
start=$(date +%s.%N)
$B infer --model "$model" --video "$video" --pairs "$seen" --adapt "$steps" \
  --save-adapted "$out/adapted.safetensors" --out "$out/flows-seen" 2>&1 | grep -v '^\[' || true
secs=$(awk -v a="$start" -v b="$(date +%s.%N)" 'BEGIN { printf "%.0f", b - a }')
read -r b_l b_p b_c <<< "$(loss_of "$model" "$unseen" $n_unseen)"
read -r a_l a_p a_c <<< "$(loss_of "$out/adapted.safetensors" "$unseen" $n_unseen)"
read -r bs_l bs_p bs_c <<< "$(loss_of "$model" "$seen" $n_seen)"
read -r as_l as_p as_c <<< "$(loss_of "$out/adapted.safetensors" "$seen" $n_seen)"
pct() { awk -v a="$1" -v b="$2" 'BEGIN { printf "%+.1f", 100 * (b - a) / a }'; }
{
  echo "Adaptation on $(basename "$video") pairs $seen ($steps steps at most, $secs s with prediction), losses at lr 0, one step a pair on the crop adaptation uses (each side of the frame rounded down to 64):"
  echo
  echo "| pairs | model | loss | photometric | census |"
  echo "|---|---|---:|---:|---:|"
  echo "| unseen ($unseen) | before | $b_l | $b_p | $b_c |"
  echo "| unseen ($unseen) | adapted | $a_l ($(pct $b_l $a_l) %) | $a_p ($(pct $b_p $a_p) %) | $a_c ($(pct $b_c $a_c) %) |"
  echo "| seen ($seen) | before | $bs_l | $bs_p | $bs_c |"
  echo "| seen ($seen) | adapted | $as_l ($(pct $bs_l $as_l) %) | $as_p ($(pct $bs_p $as_p) %) | $as_c ($(pct $bs_c $as_c) %) |"
} | tee "$out/result.md"
