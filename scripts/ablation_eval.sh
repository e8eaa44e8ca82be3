#!/usr/bin/env bash
# The ablation's evaluation (issue 33), after scripts/ablation.sh: every finished row's last
# checkpoint on the held-out layered set (EPE all / noc / occ / out-of-frame / occluded in
# frame), the all-off and all-on rows on the shared real samples, the classical baselines on
# both, then the tables (scripts/ablation_table.py -> OUT/table.md) and the validation
# curves of the eight rows, mean over seeds (OUT/val_*.png). A result already written is
# kept, so it resumes when rerun and picks up rows finished since.
# Usage: scripts/ablation_eval.sh    (env: OUT=out/ablation, OCCFLOW_BIN=build/occflow,
#                                     OCCFLOW_TEST_DATA=../shared/data)
set -euo pipefail
cd "$(dirname "$0")/.."
out=${OUT:-out/ablation}
B=${OCCFLOW_BIN:-build/occflow}
data=${OCCFLOW_TEST_DATA:-../shared/data}
[ -d "$out/runs" ] || { echo "ablation_eval: no runs under $out (run scripts/ablation.sh)" >&2; exit 1; }
baselines=zero,farneback,dis-medium
eval_to() {  # JSON EVAL-ARGS...: writes JSON unless it exists (atomically)
  local json=$1
  shift
  [ -f "$json" ] && return
  $B eval "$@" --json "$json.tmp" > /dev/null
  mv "$json.tmp" "$json"
}
real_sets=(middlebury:middlebury:middlebury sintel-clean:sintel-clean:sintel
           sintel-final:sintel-final:sintel kitti2012:kitti2012:kitti2012
           kitti2015:kitti2015:kitti2015 chairs:chairs:flyingchairs)
val=(--dataset synth --root "$out/data/val" --split all)
eval_to "$out/eval-val-baselines.json" "${val[@]}" --method $baselines
for row in "$out"/runs/seed*/bdw*-occ*-inp*; do
  [ -f "$row/.complete" ] || continue
  echo "== $row"
  eval_to "$row/eval-val.json" "${val[@]}" --model "$row/checkpoints/last.safetensors"
  case $(basename "$row") in bdw0-occ0-inp0 | bdw1-occ1-inp1) ;; *) continue ;; esac
  for s in "${real_sets[@]}"; do
    IFS=: read -r name kind dir <<<"$s"
    [ -d "$data/$dir" ] || continue
    eval_to "$row/eval-real-$name.json" --dataset "$kind" --root "$data/$dir" \
      --model "$row/checkpoints/last.safetensors"
    eval_to "$out/eval-real-baselines-$name.json" --dataset "$kind" --root "$data/$dir" \
      --method $baselines
  done
done
python3 scripts/ablation_table.py "$out" > "$out/table.md"
# The validation curves: a line a row, the mean over its seeds.
for metric in epe epe_occ; do
  args=()
  for m in 0 1 2 3 4 5 6 7; do
    b=$((m & 1)) o=$(((m >> 1) & 1)) i=$(((m >> 2) & 1))
    label=$( ( [ $b = 1 ] && printf 'bdw+'; [ $o = 1 ] && printf 'occ+'; [ $i = 1 ] && printf 'inp+'; true) | sed 's/+$//')
    [ -n "$label" ] || label=none
    for row in "$out"/runs/seed*/"bdw$b-occ$o-inp$i"; do
      [ -f "$row/.complete" ] && args+=("$label=$row")
    done
  done
  [ ${#args[@]} -gt 0 ] && $B plot --compare "${args[@]}" --metric $metric --out "$out/val_$metric.png" \
    --title "ablation: validation $metric on held-out layered scenes (mean over seeds)"
done
cat "$out/table.md"
