#!/usr/bin/env bash
# Regenerates every golden recording from the scenario beside it, with the release build.
#
# Only for a deliberate, reviewed change of the rig's behaviour: read tests/README.md first,
# and look at `rig compare` between the old and the new golden before committing the new one.
set -euo pipefail

root="$(cd "$(dirname "${BASH_SOURCE[0]}")/../.." && pwd)"
cd "$root"
cargo build --release --workspace --bins
rig="$root/target/release/rig"

for scenario in tests/golden/*.toml; do
    name="$(basename "$scenario" .toml)"
    golden="tests/golden/$name.mcap"
    fresh="$(mktemp --suffix=.mcap)"
    "$rig" run "$scenario" --mode lockstep --namespace "golden-$name-$$" --quiet --output "$fresh" >/dev/null
    if [[ -f "$golden" ]] && "$rig" compare "$golden" "$fresh" >/dev/null; then
        echo "$name: unchanged"
        rm -f "$fresh"
    else
        [[ -f "$golden" ]] && "$rig" compare "$golden" "$fresh" | sed "s|^|$name: |" || true
        mv "$fresh" "$golden"
        chmod 644 "$golden"
        echo "$name: written $(stat -c %s "$golden") bytes"
    fi
done
du -cb tests/golden/*.mcap | tail -n 1
