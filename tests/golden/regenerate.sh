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
# Each scenario's golden in format 3 (tests/golden, the samples as on the bus), and in format 2
# where the archive of the old format has one (tests/golden-format-2: the goldens from before
# format 3, which the tests read as users' old recordings). rig compare reads either format.
for scenario in tests/golden/*.toml; do
    name="$(basename "$scenario" .toml)"
    for kept in "tests/golden 3" "tests/golden-format-2 2"; do
        read -r dir format <<<"$kept"
        golden="$dir/$name.mcap"
        [[ $format == 2 && ! -f "$golden" ]] && continue
        fresh="$tmp/$format-$name.mcap"
        "$rig" run "$scenario" --mode lockstep --format "$format" --namespace "golden-$format-$name-$$" --quiet --output "$fresh" >/dev/null
        if [[ ! -f "$golden" ]]; then
            cp "$fresh" "$golden"
            chmod 644 "$golden"
            echo "$golden: new golden, $(stat -c %s "$golden") bytes"
            continue
        fi
        if diff_lines="$("$rig" compare "$golden" "$fresh" 2>&1)"; then
            echo "$golden: unchanged"
            continue
        fi
        changed=$((changed + 1))
        printf '%s\n' "$diff_lines" | sed "s|^|$golden: |"
        if $accept; then
            cp "$fresh" "$golden"
            chmod 644 "$golden"
            echo "$golden: replaced, $(stat -c %s "$golden") bytes"
        else
            echo "$golden: NOT replaced (rerun with --accept to replace it)"
        fi
    done
done
du -cb tests/golden/*.mcap | tail -n 1
if [[ $changed -gt 0 ]] && ! $accept; then
    echo "$changed golden(s) changed; nothing was replaced" >&2
    exit 1
fi
