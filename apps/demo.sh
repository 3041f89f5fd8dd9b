#!/usr/bin/env bash
# apps/demo.sh, run by `make demo`: the main job end to end on a small synthetic city the project renders itself:
# generate drives (train on sequences 00 and 01, test on the unseen 02), train, label, evaluate.
set -euo pipefail
cli=$1
out=$2
sequences=${UL_DEMO_SEQUENCES:-3}
frames=${UL_DEMO_FRAMES:-30}
mkdir -p "$out"
city="$out/city"
step() { printf '\n== %s\n' "$*"; }

step "1/4 synth: $sequences sequences x $frames frames of a procedural city -> $city"
if [ -f "$city/.complete" ] && [ "$(cat "$city/.complete")" = "$sequences x $frames" ]; then
  echo "(already generated; delete $city to regenerate)"
else
  rm -rf "$city"
  "$cli" synth --out "$city" --sequences "$sequences" --frames "$frames" --seed 7 \
    --preview "$out/city_preview.png"
  echo "$sequences x $frames" > "$city/.complete"
fi
last=$(printf '%02d' $((sequences - 1)))
train=$(seq -f '%02g' 0 $((sequences - 2)) | paste -sd, -)

step "2/4 train on sequences $train (paper7 classes)"
"$cli" train --data "$city" --sequences ${train//,/ } --classmap paper7 --out "$out/model.ulm"

step "2b/4 tune the MRF's pairwise weights on held-out blocks of sequences $train (not $last)"
"$cli" tune --model "$out/model.ulm" --data "$city" --sequences ${train//,/ } --quiet

step "3/4 label the unseen sequence $last (window 3, history 1, TRW-S, the tuned weights)"
rm -rf "$out/labels"
"$cli" label --model "$out/model.ulm" --data "$city" --sequences "$last" --out "$out/labels" \
  --overlays --progress plain

step "4/4 evaluate sequence $last against the exact synthetic ground truth"
"$cli" eval --pred "$out/labels" --data "$city" --sequences "$last" --classmap paper7 \
  --json "$out/eval.json" --plots "$out/plots"

cat <<MSG

demo: done. Pictures to look at:
  $out/city_preview.png                      synthetic frames, label images, lidar over image
  $out/labels/sequences/$last/overlays/*.png  labelled frames (top: class colours; bottom: green right, red wrong)
  $out/plots/                                 confusion matrices
  $out/eval.json                              every figure above as JSON
MSG
