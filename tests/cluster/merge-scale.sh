#!/usr/bin/env bash
# Measures `rig sweep merge` on a million rows: its wall time and peak memory.
#
# The shard folders are real `rig sweep --shard` output, made cheap by a short run: the grid
# and the laws of configs/sweeps/cluster-start-disturbance.toml with 200 values of the
# disturbance instead of 1001 (1001 x 200 cells x 5 laws = 1 001 000 rows) and 4 ticks per run
# instead of 5000. Every column of every row is filled as in a real sweep; only the numbers
# are those of 4 ms runs. Takes minutes (the shards' runs); not run in CI. The README's
# "Past one machine: shards" quotes what it prints.
# Usage: tests/cluster/merge-scale.sh [SHARDS [KEEP_DIR]]   (default 8 shards in a temporary
# folder; needs target/release/rig). With KEEP_DIR the shards and the merge stay there.
set -euo pipefail
cd "$(dirname "$0")/../.."
repo=$PWD
rig=$repo/target/release/rig
shards=${1:-8}
if [[ -n ${2:-} ]]; then
  work=$2
  mkdir -p "$work"
else
  work=$(mktemp -d /tmp/hilrig-merge.XXXXXX)
  trap 'rm -rf "$work"' EXIT
fi
cat >"$work/merge-scale.toml" <<TOML
name = "merge-scale"
description = "A million rows to merge: cluster-start-disturbance's grid in x, 200 disturbances, 4 ms runs."
base = "$repo/configs/paper/rfpt-disturbed.toml"
laws = ["pd", "sliding-mode", "slotine-li", "rfpt", "rfpt-norm"]
duration = 0.004

[[axes]]
key = "initial-error[0]"
from = -3.0
to = 3.0
steps = 1001

[[axes]]
key = "disturbance.scale"
from = 0.0
to = 8.0
steps = 200

[converged]
after = 0.001
rms-error = [2e-2, 1e-1]

[diverged]
error = [10.0, 5.0]
TOML
t=$(date +%s)
for ((i = 0; i < shards; i++)); do
  "$rig" sweep "$work/merge-scale.toml" --shard "$i/$shards" --out "$work/shard-$i" >/dev/null 2>&1
done
echo "merge-scale.sh: $shards shards written in $(($(date +%s) - t)) s:" \
  "$(cat "$work"/shard-*/results.csv | wc -l) lines, $(du -shc "$work"/shard-*/results.csv | tail -n 1 | cut -f1)"
/usr/bin/time -v "$rig" sweep merge "$work"/shard-* --out "$work/merged" >/dev/null 2>"$work/time.txt"
rows=$(($(wc -l <"$work/merged/results.csv") - 1))
wall=$(sed -n 's/.*Elapsed (wall clock) time (h:mm:ss or m:ss): //p' "$work/time.txt")
cpu=$(awk -F': ' '/User time|System time/ { s += $2 } END { print s }' "$work/time.txt")
rss=$(sed -n 's/.*Maximum resident set size (kbytes): //p' "$work/time.txt")
echo "merge-scale.sh: rig sweep merge of $rows rows from $shards shards: $wall wall, $cpu s CPU, peak RSS $((rss / 1024)) MiB"
