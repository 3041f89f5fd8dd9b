#!/usr/bin/env bash
# tests/fuzz/run.sh [SECONDS_PER_READER] [READER ...]: builds the libFuzzer target with clang,
# ASan and UBSan into build/fuzz, makes seed files with the release CLI (a tiny synthetic city,
# a model trained on it, its labelling), then fuzzes each reader (all by default) for
# SECONDS_PER_READER (default 60). Corpora grow in build/fuzz/corpus/<reader>; an input that
# crashes is kept in build/fuzz/findings/<reader>/ and the script exits 1 after the last reader.
set -euo pipefail
cd "$(dirname "$0")/../.."
seconds=${1:-60}
shift || true
readers=("$@")
all_readers=(png png_synth model uai patches config classmap output frame calib poses times scan labels pairwise timings)
[ ${#readers[@]} -gt 0 ] || readers=("${all_readers[@]}")
cli=build/release/apps/urbanlabel
dir=build/fuzz
mkdir -p "$dir"
command -v clang++ > /dev/null || { echo "fuzz: clang++ is missing (apt-get install clang)"; exit 2; }
[ -x "$cli" ] || make build
build=${FUZZ_BUILD:-$dir/build}  # the clang build folder (FUZZ_BUILD: another one, e.g. kept between checkouts)
CC=clang CXX=clang++ cmake -S . -B "$build" -DCMAKE_BUILD_TYPE=RelWithDebInfo -DUL_BUILD_TESTS=OFF \
  -DUL_ASSERTIONS=ON -DUL_FUZZ=ON \
  "-DCMAKE_CXX_FLAGS=-fsanitize=fuzzer-no-link,address,undefined -fno-sanitize-recover=undefined -fno-omit-frame-pointer" \
  > "$dir.cmake.log" || { cat "$dir.cmake.log"; exit 1; }
cmake --build "$build" -j "$(nproc)" --target ul_reader_fuzzer
fuzzer=$build/tests/fuzz/ul_reader_fuzzer

seeds=$dir/seeds
# Made again when a reader has no seed folder (seeds of an older checkout).
for r in "${all_readers[@]}"; do [ -d "$seeds/$r" ] || rm -rf "$seeds"; done
if [ ! -d "$seeds" ]; then
  work=$(mktemp -d)
  echo "== seeds: a 3-frame city, a model and its labelling (log: $dir/seeds.log)"
  {
    "$cli" synth --out "$work/city" --sequences 1 --frames 3 --width 96 --height 48 --beams 16 --seed 3
    "$cli" train --data "$work/city" --sequences 00 --classmap paper7 --out "$work/m.ulm"
    "$cli" label --model "$work/m.ulm" --data "$work/city" --out "$work/out" --progress off
  } > "$dir/seeds.log" 2>&1 || { cat "$dir/seeds.log"; exit 1; }
  s=$work/city/sequences/00
  mkdir -p "$seeds".tmp/{png,png_synth,model,uai,patches,config,classmap,output,frame,calib,poses,times,scan,labels,pairwise,timings}
  cp "$s/image_2/000000.png" "$seeds.tmp/png/"
  cp "$s/image_2_labels/000000.png" "$seeds.tmp/png/labels.png"
  head -c 300 /dev/urandom > "$seeds.tmp/png_synth/random"
  cp "$work/m.ulm" "$seeds.tmp/model/"
  cp "$work/out/sequences/00/patches/000000.patches" "$seeds.tmp/patches/"
  cp data/classmaps/*.json "$seeds.tmp/classmap/"
  { cat "$work/out/sequences/00/labelling.json"; printf '\n====\n'; cat "$work/out/failures.json"
    printf '\n====\n'; cat "$work/out/.ul_done/00/000000.done"; } > "$seeds.tmp/output/out.txt"
  cp "$s/calib.txt" "$seeds.tmp/calib/"
  cp "$s/poses.txt" "$seeds.tmp/poses/"
  cp "$s/times.txt" "$seeds.tmp/times/"
  head -c 4096 "$s/velodyne/000000.bin" > "$seeds.tmp/scan/000000.bin"     # 256 points
  head -c 16384 "$s/velodyne/000000.bin" > "$seeds.tmp/frame/000000.bin"   # 1024 points, a quarter in view
  head -c 1024 "$s/labels/000000.label" > "$seeds.tmp/labels/000000.label"
  cp "$work/out/timings.jsonl" "$seeds.tmp/timings/"
  rm -rf "$work"
  mv "$seeds.tmp" "$seeds"
fi

status=0
for r in "${readers[@]}"; do
  mkdir -p "$dir/corpus/$r" "$dir/findings/$r"
  echo "== fuzz $r for ${seconds}s"
  if ! UL_FUZZ_READER=$r "$fuzzer" -max_total_time="$seconds" -timeout=10 -rss_limit_mb=4096 -print_final_stats=1 \
      -artifact_prefix="$dir/findings/$r/" "$dir/corpus/$r" "$seeds/$r" $([ -d "tests/fuzz/corpus/$r" ] && echo "tests/fuzz/corpus/$r") \
      2> "$dir/$r.log"; then
    finding=$(ls -t "$dir/findings/$r" | head -1)
    if [ -n "$finding" ]; then
      echo "   FOUND: $dir/findings/$r/$finding (log: $dir/$r.log)"
    else
      echo "   the fuzzer stopped without a finding: $(tail -1 "$dir/$r.log")"
    fi
    status=1
  fi
  grep -E "stat::number_of_executed_units|DONE" "$dir/$r.log" | tail -2 | sed 's/^/   /' || true
done
exit $status
