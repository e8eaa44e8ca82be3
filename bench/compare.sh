#!/usr/bin/env bash
# Side-by-side training-step benchmark: occflow (build/occflow bench train) vs PyTorch on the
# CPU (bench/torch_step.py), same preset, batch, size, switches, threads = nproc.
#
#   bench/compare.sh                       # the two goal configurations of issue 9
#   bench/compare.sh lite 4 128x128 [SWITCHES]   # one configuration
#
# Environment: OCCFLOW (default build/occflow), PYTHON (default /usr/bin/python3, Debian's
# python3-torch), THREADS (default nproc), STEPS (timed steps of each side, default 5), WARMUP
# (untimed steps first, default 2; occflow's first compiles its pipelines),
# RANKS (occflow's data-parallel ranks, each with batch / N and THREADS / N lavapipe threads,
# 0 where that is one: no worker threads; default auto: THREADS where the batch splits over
# them, else 1; docs/BENCH.md), LAUNCH (how RANKS > 1 run: threads, the default, as threads
# of one process, `bench train --ranks N` as `occflow train --ranks N`; or mpirun, N
# processes under mpirun, `bench train --mpi`),
# OUT (folder for the JSON files, default bench/out), ROUNDS (default 2: occflow, PyTorch,
# occflow, PyTorch, ...; this machine's speed drifts within minutes, so the two sides are
# interleaved and each side's median over the rounds is compared, with every round's ratio).
set -u
here="$(cd "$(dirname "$0")" && pwd)"
root="$(cd "$here/.." && pwd)"
OCCFLOW="${OCCFLOW:-$root/build/occflow}"
PYTHON="${PYTHON:-/usr/bin/python3}"
THREADS="${THREADS:-$(nproc)}"
STEPS="${STEPS:-5}"
WARMUP="${WARMUP:-2}"
OUT="${OUT:-$here/out}"
ROUNDS="${ROUNDS:-2}"
RANKS="${RANKS:-auto}"
LAUNCH="${LAUNCH:-threads}"
ALL_ON="bdw=1,exclude_occlusion=1,inpainting=1,refine=1"
mkdir -p "$OUT"

if [ $# -ge 3 ]; then
  configs=("$1 $2 $3 ${4:-$ALL_ON}")
else
  configs=("lite 4 128x128 $ALL_ON" "paper 1 320x320 $ALL_ON")
fi

json_field() {  # file field -> the value, or empty
  "$PYTHON" -c 'import json,sys
try: print(json.load(open(sys.argv[1]))[sys.argv[2]])
except Exception: pass' "$1" "$2" 2>/dev/null
}

json_ms() {  # file -> median_step_ms, or empty
  "$PYTHON" -c 'import json,sys
try: print(json.load(open(sys.argv[1]))["median_step_ms"])
except Exception: pass' "$1" 2>/dev/null
}

if ! "$PYTHON" -c 'import torch, numpy' >/dev/null 2>&1; then
  echo "compare.sh: $PYTHON cannot import torch and numpy (the PyTorch side);" \
       "install Debian's: apt-get install -y python3-torch python3-numpy" >&2
  exit 2
fi

# The occflow side of one configuration, as N ranks (sets occ_launch, occ_ranks, ranks).
occ_command() {  # batch
  ranks="$RANKS"
  if [ "$ranks" = auto ]; then
    ranks=1
    if [ "$THREADS" -gt 1 ] && [ $(($1 % THREADS)) -eq 0 ]; then ranks="$THREADS"; fi
  fi
  occ_launch=(env LP_NUM_THREADS="$THREADS" "$OCCFLOW")
  occ_ranks=()
  [ "$ranks" -gt 1 ] || return 0
  per=$((THREADS / ranks)); [ "$per" -ge 1 ] || per=1
  # One core a rank: no lavapipe worker threads, each rank's own thread runs its dispatches
  # (as `occflow train --ranks N` and under mpirun; docs/TRAINING.md).
  bind=none
  if [ "$per" -eq 1 ]; then per=0; bind=core; fi
  if [ "$LAUNCH" = mpirun ]; then
    if ! command -v mpirun >/dev/null; then
      echo "compare.sh: LAUNCH=mpirun needs mpirun (Debian's openmpi-bin)" >&2
      exit 2
    fi
    # Each rank bound to its core (Open MPI's default for 2 ranks; a rank of several
    # threads is left unbound).
    occ_launch=(env OMPI_ALLOW_RUN_AS_ROOT=1 OMPI_ALLOW_RUN_AS_ROOT_CONFIRM=1
      mpirun --oversubscribe --bind-to "$bind" -np "$ranks" -x LP_NUM_THREADS="$per" "$OCCFLOW")
    occ_ranks=(--mpi)
  else
    occ_launch=(env LP_NUM_THREADS="$per" "$OCCFLOW")
    occ_ranks=(--ranks "$ranks")
  fi
}

have_occflow_bench=0
if [ -x "$OCCFLOW" ]; then
  if "$OCCFLOW" bench train --help >/dev/null 2>&1; then
    have_occflow_bench=1
  else
    echo "note: $OCCFLOW has no 'bench train' command yet (issue 9); running the PyTorch side only" >&2
  fi
else
  echo "note: $OCCFLOW not found (build it: scripts/setup.sh); running the PyTorch side only" >&2
fi

summary=()
gflop_list=()
status=0
for c in "${configs[@]}"; do
  read -r preset batch size switches <<<"$c"
  tag="${preset}_b${batch}_${size}"
  occ_command "$batch"
  echo "== $preset batch $batch $size, switches $switches, threads $THREADS, occflow ranks $ranks ($LAUNCH)"
  occ_list=(); pt_list=(); rounds_txt=""
  for r in $(seq 1 "$ROUNDS"); do
    o=""; p=""
    if [ $have_occflow_bench = 1 ]; then
      rm -f "$OUT/occflow_$tag.json"
      if "${occ_launch[@]}" bench train "${occ_ranks[@]}" --preset "$preset" --batch "$batch" --size "$size" \
           --switches "$switches" --warmup "$WARMUP" --repeats "$STEPS" --json "$OUT/occflow_$tag.json"; then
        o="$(json_ms "$OUT/occflow_$tag.json")"
        [ -n "$o" ] && occ_list+=("$o")
      else
        echo "occflow bench train failed" >&2; status=1
      fi
    fi
    rm -f "$OUT/pytorch_$tag.json"
    if "$PYTHON" "$here/torch_step.py" --preset "$preset" --batch "$batch" --size "$size" \
         --switches "$switches" --threads "$THREADS" --steps "$STEPS" --warmup "$WARMUP" \
         --json "$OUT/pytorch_$tag.json"; then
      p="$(json_ms "$OUT/pytorch_$tag.json")"
      [ -n "$p" ] && pt_list+=("$p")
    else
      echo "torch_step.py failed" >&2; status=1
    fi
    if [ -n "$o" ] && [ -n "$p" ]; then
      rounds_txt+="$("$PYTHON" -c 'import sys; print(" %.2f" % (float(sys.argv[1]) / float(sys.argv[2])))' "$o" "$p")"
    fi
  done
  median() { [ $# -gt 0 ] && "$PYTHON" -c 'import statistics,sys; print("%.1f" % statistics.median(map(float, sys.argv[1:])))' "$@"; }
  occ_ms="$(median "${occ_list[@]}")"
  pt_ms="$(median "${pt_list[@]}")"
  if [ -n "$occ_ms" ] && [ -n "$pt_ms" ]; then
    ratio="$("$PYTHON" -c 'import sys; print("%.3f" % (float(sys.argv[1]) / float(sys.argv[2])))' "$occ_ms" "$pt_ms")"
    ratio+=" (per round:$rounds_txt)"
  else
    ratio="n/a"
  fi
  summary+=("$(printf '%-6s b%-2s %-8s  occflow %10s ms  pytorch %10s ms  ratio occflow/pytorch %s' \
    "$preset" "$batch" "$size" "${occ_ms:-n/a}" "${pt_ms:-n/a}" "$ratio")")
  gflop_list+=("$preset b$batch $size $(json_field "$OUT/occflow_$tag.json" gflop)")
done

# occflow's conv and correlation GFLOP a step at the best rate of the device's multiply-add
# chains (bench ops fma_peak: dependent chains, a latency figure; the CPU's own throughput,
# bench/cpu_peak.c, is higher).
peak=""
if [ $have_occflow_bench = 1 ] && LP_NUM_THREADS="$THREADS" "$OCCFLOW" bench ops --filter fma_peak \
     --json "$OUT/fma_peak.json" >/dev/null 2>&1; then
  peak="$("$PYTHON" -c 'import json,sys
print("%.1f" % max(r["gflops"] for r in json.load(open(sys.argv[1]))["ops"]))' "$OUT/fma_peak.json" 2>/dev/null)"
fi

echo
# The host's CPU: lavapipe's code has no FMA and is 256-bit vectors (512 where occflow asks
# for them on an AVX-512 CPU: engine/runtime/lavapipe_width.h), while PyTorch's kernels use
# the widest units the CPU has, so the ratio depends on the CPU model (docs/BENCH.md).
cpu="$(sed -n 's/^model name[[:space:]]*: //p' /proc/cpuinfo | head -1)"
isa="$(grep -qw avx512f /proc/cpuinfo && echo avx512f || (grep -qw avx2 /proc/cpuinfo && echo avx2 || echo 'no avx2'))"
echo "host: ${cpu:-unknown} ($isa)"
echo "threads $THREADS, occflow ranks $RANKS ($LAUNCH), $(nproc) cores, load average $(cut -d' ' -f1-3 /proc/loadavg)"
for s in "${summary[@]}"; do echo "$s"; done
if [ -n "$peak" ]; then
  echo "device multiply-add chains (occflow bench ops --filter fma_peak): $peak GFLOP/s"
  for g in "${gflop_list[@]}"; do
    read -r gp gb gs gf <<<"$g"
    [ -n "$gf" ] && "$PYTHON" -c 'import sys
gf, peak = float(sys.argv[4]), float(sys.argv[5])
print("%-6s %-3s %-8s  %.1f GFLOP a step: %.0f ms of arithmetic at that rate" % (sys.argv[1], sys.argv[2], sys.argv[3], gf, gf / peak * 1e3))' \
      "$gp" "$gb" "$gs" "$gf" "$peak"
  done
fi
exit $status
