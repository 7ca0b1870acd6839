#!/usr/bin/env bash
# The README's Kubernetes Indexed Job is not run (no cluster here); its YAML is validated
# offline against the Kubernetes API's schemas of the PyPI package kubernetes-validate, strictly
# (an unknown key fails). `kubectl --dry-run=client` needs an API server, so it cannot check it.
# Usage: tests/cluster/kubernetes.sh
set -euo pipefail
cd "$(dirname "$0")/../.."
command -v kubernetes-validate >/dev/null ||
  python3 -m pip install --quiet --disable-pip-version-check kubernetes-validate
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
# The fenced block after the `kubernetes-job` marker of README.md.
awk 'index($0, "<!-- kubernetes-job:") == 1 { marker = 1; next }
     marker && /^```/ && !fence { fence = 1; next }
     fence && /^```/ { exit }
     fence { print }' README.md >"$work/job.yaml"
grep -q '^kind: Job$' "$work/job.yaml" || { echo "README.md: no Job after the kubernetes-job marker"; exit 1; }
kubernetes-validate --strict "$work/job.yaml"
