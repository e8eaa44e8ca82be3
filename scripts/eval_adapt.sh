#!/usr/bin/env bash
# Test-time adaptation measured on every shared real sample present (../shared/data or
# $OCCFLOW_TEST_DATA): each pair adapted on itself alone from MODEL, its EPE and seconds
# after each step count of COUNTS (one adaptation run a pair), beside the classical
# baselines; a Markdown and a JSON table a set, and every step's losses (JSON lines), in OUT.
# Extra arguments go to `occflow eval` (e.g. --no-early-stop, --adapt-config FILE).
# Usage: scripts/eval_adapt.sh MODEL OUT [COUNTS [EVAL FLAGS...]]
#        (MODEL may be "default"; COUNTS defaults to 0,50,200,1000; OCCFLOW_BIN picks
#        another binary than build/occflow)
set -euo pipefail
cd "$(dirname "$0")/.."
[ $# -ge 2 ] || { echo "usage: scripts/eval_adapt.sh MODEL OUT [COUNTS [EVAL FLAGS...]]" >&2; exit 2; }
model=$1 out=$2 counts=${3:-0,50,200,1000}
shift $(($# < 3 ? $# : 3))
extra=("$@")
B=${OCCFLOW_BIN:-build/occflow}
methods=zero,farneback,dis-medium,deepflow,tvl1
data=${OCCFLOW_TEST_DATA:-../shared/data}
[ -d "$data" ] || { echo "eval_adapt: $data not found; nothing to evaluate" >&2; exit 1; }
mkdir -p "$out"
run_eval() {  # NAME DATASET ROOT
  echo "== $1"
  $B eval --dataset "$2" --root "$3" --model "$model" --adapt "$counts" --method $methods \
    --adapt-log "$out/$1.steps.jsonl" --json "$out/$1.json" "${extra[@]}" > "$out/$1.md"
  sed -n '/^### overall/,$p' "$out/$1.md"
}
run_eval middlebury middlebury "$data/middlebury"
run_eval sintel-clean sintel-clean "$data/sintel"
run_eval sintel-final sintel-final "$data/sintel"
run_eval kitti2012 kitti2012 "$data/kitti2012"
run_eval kitti2015 kitti2015 "$data/kitti2015"
run_eval chairs chairs "$data/flyingchairs"
