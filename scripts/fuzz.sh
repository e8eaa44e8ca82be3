#!/usr/bin/env bash
# Builds the libFuzzer targets (clang, build-fuzz/) and runs each for a bounded time on a
# copy of its seed corpus (fuzz/corpus/<target>), $(nproc) at a time. A crash, a sanitizer
# report or an unexpected exception fails the script; the input is kept under
# build-fuzz/artifacts/. Usage: scripts/fuzz.sh [SECONDS]  (default $OCCFLOW_FUZZ_SECONDS or 10)
set -euo pipefail
cd "$(dirname "$0")/.."
seconds="${1:-${OCCFLOW_FUZZ_SECONDS:-10}}"
if [ ! -f build-fuzz/build.ninja ]; then
  cmake --preset fuzz >/dev/null
fi
targets=(flo kitti_png image safetensors train_config)
# Quiet when it works; ninja prints compile and link errors on stdout, so show them if not.
if ! cmake --build build-fuzz -j"$(nproc)" --target "${targets[@]/#/fuzz_}" >build-fuzz/build.log 2>&1; then
  echo "fuzz: building the targets failed:" >&2
  grep -E "error|FAILED|undefined" build-fuzz/build.log | head -40 >&2
  exit 1
fi
mkdir -p build-fuzz/artifacts
work="$(mktemp -d)"
trap 'rm -rf "$work"' EXIT
run() {
  local t="$1"
  mkdir -p "$work/$t"
  if build-fuzz/fuzz/fuzz_"$t" "$work/$t" "fuzz/corpus/$t" -max_total_time="$seconds" \
      -rss_limit_mb=2048 -artifact_prefix="build-fuzz/artifacts/$t-" >"$work/$t.log" 2>&1; then
    echo "fuzz: $t: $(grep -o 'Done [0-9]* runs' "$work/$t.log" | tail -1) in ${seconds} s, no failure"
  else
    echo "fuzz: $t FAILED (input in build-fuzz/artifacts/):" >&2
    tail -40 "$work/$t.log" >&2
    return 1
  fi
}
pids=()
status=0
for t in "${targets[@]}"; do
  run "$t" &
  pids+=($!)
  if [ ${#pids[@]} -ge "$(nproc)" ]; then
    wait "${pids[0]}" || status=1
    pids=("${pids[@]:1}")
  fi
done
for p in "${pids[@]}"; do wait "$p" || status=1; done
exit $status
