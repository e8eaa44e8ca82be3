#!/usr/bin/env bash
# The ablation's inpainting panel (issue 33): one held-out layered pair predicted by two
# rows that differ in inpainting alone (default: BDW on, exclusion off; seed SEED), each as
# `occflow render`'s panel (frame | flow | ground truth | error | occlusion), at one colour
# scale. The pair is the one with the most occluded pixels that stay in the frame (the
# pixels inpainting is for), chosen from the ground truth alone, not from the results.
# Writes OUT/panel/*.png; with ImageMagick installed, also the two rows stacked (doc image).
# Usage: scripts/ablation_panel.sh [SEED [ROW_WITHOUT ROW_WITH]]
#        (rows as bdw1-occ0-inp0; env: OUT=out/ablation, OCCFLOW_BIN)
set -euo pipefail
cd "$(dirname "$0")/.."
out=${OUT:-out/ablation}
seed=${1:-1}
without=${2:-bdw1-occ0-inp0}
with=${3:-bdw1-occ0-inp1}
B=${OCCFLOW_BIN:-build/occflow}
runs="$out/runs/seed$seed"
base="$out/eval-val-baselines.json"
[ -f "$base" ] || { echo "ablation_panel: $base missing (run scripts/ablation_eval.sh)" >&2; exit 1; }
# The pair with the most occluded-in-frame pixels, and a colour scale from its ground truth.
read -r pair maxflow < <(python3 - "$base" "$out/data/val/data" <<'PY'
import json, math, struct, sys
ev = json.load(open(sys.argv[1]))
ev = ev[0] if isinstance(ev, list) else ev
best = max(ev["pairs"], key=lambda p: p["occ_pixels"] - p["oof_pixels"])
with open(f"{sys.argv[2]}/{best['name']}_flow.flo", "rb") as f:
    tag, w, h = struct.unpack("<fii", f.read(12))
    v = struct.unpack(f"<{2 * w * h}f", f.read(8 * w * h))
mags = sorted(math.hypot(v[2 * i], v[2 * i + 1]) for i in range(w * h))
print(best["name"], f"{mags[int(0.99 * (len(mags) - 1))]:.2f}")
PY
)
d="$out/data/val/data"
mkdir -p "$out/panel"
echo "ablation_panel: pair $pair (max flow $maxflow px)"
rows=()
for r in "$without" "$with"; do
  ck="$runs/$r/checkpoints/last.safetensors"
  [ -f "$ck" ] || { echo "ablation_panel: $ck missing" >&2; exit 1; }
  $B infer --model "$ck" "$d/${pair}_img1.ppm" "$d/${pair}_img2.ppm" -o "$out/panel/$r.flo" > /dev/null
  $B render "$out/panel/$r.flo" -o "$out/panel/$r.png" --max-flow "$maxflow" \
    --gt "$d/${pair}_flow.flo" --panel "$d/${pair}_img1.ppm" --occ "$d/${pair}_occ.png"
  rows+=("$out/panel/${r}_panel.png")
done
if command -v convert > /dev/null; then
  convert \( "${rows[0]}" -filter point -resize 200% -background white -gravity north \
      -splice 0x26 -pointsize 20 -annotate +0+3 "$without: no inpainting" \) \
    \( "${rows[1]}" -filter point -resize 200% -background white -gravity north \
      -splice 0x26 -pointsize 20 -annotate +0+3 "$with: inpainting" \) \
    -append "$out/panel/inpainting-seed$seed-$without.png"
  echo "ablation_panel: wrote $out/panel/inpainting-seed$seed-$without.png (top: without inpainting)"
else
  echo "ablation_panel: wrote ${rows[*]} (ImageMagick's convert stacks them)"
fi
