#!/usr/bin/env bash
# The demo: the most complete job the project can do so far, end to end.
set -euo pipefail
cli=$1
out=$2
mkdir -p "$out"
data=""
for c in "${UL_SHARED_DATA:-}/semantickitti-mini" ../shared/data/semantickitti-mini /work/shared/data/semantickitti-mini; do
  if [ -d "$c/sequences" ]; then data=$c; break; fi
done
if [ -z "$data" ]; then
  echo "demo: no dataset found (../shared/data/semantickitti-mini)" >&2
  exit 1
fi
echo "== urbanlabel info $data"
"$cli" info "$data" --json "$out/info.json"
echo "demo: summary written to $out/info.json"
