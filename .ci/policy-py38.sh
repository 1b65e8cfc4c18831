#!/usr/bin/env bash
# A policy bundle's runner on the oldest Python and numpy it supports, without robobo-lab:
#   bash .ci/policy-py38.sh BUNDLE_DIR
# Makes a fresh virtual environment from pyenv's Python 3.8 ($HOME/.pyenv/versions/3.8*; without it, the
# oldest python3 found, and says so), installs only numpy 1.24.4, and runs .ci/policy_standin.py on the
# bundle: the bundle's own robobo_policy.py drives a stand-in robot for 500 steps, every action is checked
# against the manifest's table, and the median act() time is printed with the versions.
# A bundle to try it on: python crates/robobo-py/tests/test_policy_runner.py DIR --machine
set -euo pipefail
if [ $# -ne 1 ]; then
    echo "usage: $0 BUNDLE_DIR (a policy bundle: manifest.json, policy.npz, robobo_policy.py)" >&2
    exit 2
fi
bundle="$(cd "$1" && pwd)"
repo="$(cd "$(dirname "$0")/.." && pwd)"

py=""
for candidate in "$HOME"/.pyenv/versions/3.8*/bin/python3.8; do
    if [ -x "$candidate" ]; then py="$candidate"; fi
done
if [ -z "$py" ]; then
    # The oldest python3 on PATH or in pyenv (versions compared as "3 008").
    best=""
    for candidate in python3 python3.6 python3.7 python3.8 python3.9 python3.10 python3.11 python3.12 python3.13 \
        "$HOME"/.pyenv/versions/3.*/bin/python3; do
        path="$(command -v "$candidate" 2>/dev/null || true)"
        [ -n "$path" ] || continue
        version="$("$path" -c 'import sys; print("%d %03d" % sys.version_info[:2])' 2>/dev/null)" || continue
        if [ -z "$best" ] || [[ "$version" < "$best" ]]; then best="$version"; py="$path"; fi
    done
    if [ -z "$py" ]; then echo "no python3 found" >&2; exit 1; fi
    echo "pyenv's Python 3.8 is absent: using the oldest python3 found, $py"
fi
echo "python: $py ($("$py" --version 2>&1))"

work="$(mktemp -d)"
trap 'rm -rf "$work"' EXIT
"$py" -m venv "$work/venv"
"$work/venv/bin/python" -m pip install --quiet --disable-pip-version-check numpy==1.24.4
# From an empty directory: only the bundle's files and numpy are importable.
cd "$work"
nice -n 19 "$work/venv/bin/python" -I "$repo/.ci/policy_standin.py" "$bundle" 500
