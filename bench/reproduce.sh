#!/usr/bin/env bash
# bench/reproduce.sh: re-measures the headline figures of bench/RESULTS.md in one go, on this
# machine, into one folder (JSON per benchmark plus the printed tables in log.txt).
#   bench/reproduce.sh [OUT_DIR]      (after `make build`; needs ../shared/data/semantickitti-mini)
# Run it on an otherwise idle machine: the figures are ratios measured in one run, but the
# absolute times are wall clock for the pipeline and thread CPU time elsewhere.
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
cli=$root/build/release/apps/urbanlabel
bench=$root/build/release/bench/ul_bench
data=${UL_KITTI_MINI:-$root/../shared/data/semantickitti-mini}
out=${1:-$root/build/reproduce}
mkdir -p "$out"
for tool in "$cli" "$bench"; do
  [ -x "$tool" ] || { echo "reproduce: $tool missing; run 'make build' first" >&2; exit 1; }
done
[ -d "$data/sequences" ] || { echo "reproduce: no KITTI data at $data (set UL_KITTI_MINI)" >&2; exit 1; }
log=$out/log.txt
: > "$log"
run() { printf '\n$ %s\n' "$*" | tee -a "$log"; "$@" 2>&1 | tee -a "$log"; }

echo "reproduce: $(date -u +%FT%TZ), $(nproc) cores, load $(cut -d' ' -f1-3 /proc/loadavg)" | tee -a "$log"
run "$cli" train --data "$data" --sequences 00 --out "$out/kitti00.ulm" --quiet
# The MRF's pairwise weights from held-out blocks of the training sequence (kitti00.ulm.mrf.json,
# which label reads); the last label run below ignores it for the untuned defaults.
run "$cli" tune --model "$out/kitti00.ulm" --data "$data" --sequences 00 --quiet
run "$cli" bench frontend --data "$data" --repeats 3 --json "$out/frontend.json"
run "$bench" --benchmark_filter='QuantiseKitti' --benchmark_min_time=0.2
run "$cli" bench kernels --random --patches 200 --json "$out/kernels_random.json"
# The floors under a per-exemplar inverted-index kernel on the random model (one add per
# correction), beside simd_bailout and sparse_exact in the same run: what the blocks of
# sparse_exact (~3 corrections an add) have to beat.
run "$bench" --benchmark_filter='BM_LikelihoodKernel(/kernel:[34]/levels:2$|CorrectionsFloor)' \
  --benchmark_repetitions=3 --benchmark_report_aggregates_only=true
run "$cli" bench kernels --model "$out/kitti00.ulm" --data "$data" --sequences 02 \
  --json "$out/kernels_kitti.json"
run "$cli" bench mrf --data "$data" --json "$out/mrf.json"
run "$cli" bench pipeline --model "$out/kitti00.ulm" --data "$data" --json "$out/pipeline.json"
for mode in online batch; do
  rm -rf "$out/label_$mode"
  run "$cli" label --model "$out/kitti00.ulm" --data "$data" --sequences 02 --mode "$mode" \
    --out "$out/label_$mode" --progress off
  run "$cli" eval --pred "$out/label_$mode" --data "$data" --sequences 02 \
    --json "$out/eval_$mode.json"
done
rm -rf "$out/label_default"
run "$cli" label --model "$out/kitti00.ulm" --data "$data" --sequences 02 --pairwise none \
  --out "$out/label_default" --progress off
run "$cli" eval --pred "$out/label_default" --data "$data" --sequences 02 \
  --json "$out/eval_default.json"
echo "reproduce: done -> $out (log.txt, *.json)"
