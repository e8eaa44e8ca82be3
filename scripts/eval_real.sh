#!/usr/bin/env bash
# Evaluates a model beside the classical baselines on every shared real sample present
# (../shared/data or $OCCFLOW_TEST_DATA) and writes one Markdown and one JSON table a set
# to OUT. Usage: scripts/eval_real.sh MODEL OUT   (MODEL may be "default")
set -euo pipefail
cd "$(dirname "$0")/.."
[ $# -eq 2 ] || { echo "usage: scripts/eval_real.sh MODEL OUT" >&2; exit 2; }
model=$1 out=$2
B=build/occflow
methods=zero,farneback,dis-medium,deepflow,tvl1
data=${OCCFLOW_TEST_DATA:-../shared/data}
[ -d "$data" ] || { echo "eval_real: $data not found; nothing to evaluate" >&2; exit 1; }
mkdir -p "$out"
run_eval() {  # NAME DATASET ROOT
  echo "== $1"
  $B eval --dataset "$2" --root "$3" --model "$model" --method $methods \
    --json "$out/$1.json" > "$out/$1.md"
  tail -n 8 "$out/$1.md"
}
run_eval middlebury middlebury "$data/middlebury"
run_eval sintel-clean sintel-clean "$data/sintel"
run_eval sintel-final sintel-final "$data/sintel"
run_eval kitti2012 kitti2012 "$data/kitti2012"
run_eval kitti2015 kitti2015 "$data/kitti2015"
run_eval chairs chairs "$data/flyingchairs"
