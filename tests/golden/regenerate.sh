#!/usr/bin/env bash
# Reruns every golden scenario in lockstep with the release build and shows, for each golden
# whose new recording differs, the lines of `rig compare` that say what changed. A golden is
# replaced only with --accept; a scenario without a recording yet gets one.
#
#   tests/golden/regenerate.sh            # show what changed; exit 1 if anything did
#   tests/golden/regenerate.sh --accept   # the same, and replace the goldens that changed
#   tests/golden/regenerate.sh --new-law NAME
#                                         # a new law's two goldens: its scenarios written
#                                         # from the pd pair (law = NAME), then recorded
#
# Accept only a deliberate, reviewed change of the rig's behaviour: read tests/README.md first,
# and put the comparison lines in the commit message.
set -euo pipefail

accept=false
case "${1:-}" in
    --accept) accept=true ;;
    --new-law)
        law="${2:?usage: $0 --new-law NAME}"
        dir="$(dirname "${BASH_SOURCE[0]}")"
        for kind in disturbed undisturbed; do
            new="$dir/$law-$kind.toml"
            [[ -e "$new" ]] && { echo "$new exists already" >&2; exit 2; }
            sed -e "s/^law = \"pd\"$/law = \"$law\"/" \
                -e "s/golden-pd-$kind/golden-$law-$kind/" \
                -e "s/PD-type kinematic prescription through the rough model/the $law law/" \
                "$dir/pd-$kind.toml" > "$new"
            grep -qx "law = \"$law\"" "$new" || { echo "$new: no law line to set" >&2; exit 1; }
            echo "$new: written from pd-$kind.toml"
        done
        ;;
    "") ;;
    *) echo "usage: $0 [--accept | --new-law NAME]" >&2; exit 2 ;;
esac

root="$(cd "$(dirname "${BASH_SOURCE[0]}")/../.." && pwd)"
cd "$root"
cargo build --release --workspace --bins
rig="$root/target/release/rig"
tmp="$(mktemp -d)"
trap 'rm -rf "$tmp"' EXIT

changed=0
for scenario in tests/golden/*.toml; do
    name="$(basename "$scenario" .toml)"
    golden="tests/golden/$name.mcap"
    fresh="$tmp/$name.mcap"
    "$rig" run "$scenario" --mode lockstep --namespace "golden-$name-$$" --quiet --output "$fresh" >/dev/null
    if [[ ! -f "$golden" ]]; then
        cp "$fresh" "$golden"
        chmod 644 "$golden"
        echo "$name: new golden, $(stat -c %s "$golden") bytes"
        continue
    fi
    if diff_lines="$("$rig" compare "$golden" "$fresh" 2>&1)"; then
        echo "$name: unchanged"
        continue
    fi
    changed=$((changed + 1))
    printf '%s\n' "$diff_lines" | sed "s|^|$name: |"
    if $accept; then
        cp "$fresh" "$golden"
        chmod 644 "$golden"
        echo "$name: replaced, $(stat -c %s "$golden") bytes"
    else
        echo "$name: NOT replaced (rerun with --accept to replace it)"
    fi
done
du -cb tests/golden/*.mcap | tail -n 1
if [[ $changed -gt 0 ]] && ! $accept; then
    echo "$changed golden(s) changed; nothing was replaced" >&2
    exit 1
fi
