#!/usr/bin/env bash
# A grid's report.html in a real browser: headless Chromium (Debian's `chromium`, installed when
# missing) opens the smoke grid's report through the DevTools protocol; `.ci/browser_check.py` checks that
# every image loads and every file link resolves from the disk, no resource fails, nothing is logged as an
# error, and the screenshot is not blank. Then the same check must fail on a copy with a plot and a linked
# file removed. Runs target/debug/robobo-lab, built by `cargo test --workspace`.
set -euo pipefail
cd "$(dirname "$0")/.."
if ! command -v chromium > /dev/null; then
    apt-get update -qq
    DEBIAN_FRONTEND=noninteractive apt-get install -y -qq chromium > /dev/null
fi
venv="${CARGO_TARGET_DIR:-$PWD/target}/browser-venv"
[ -x "$venv/bin/python" ] || python3 -m venv "$venv"
"$venv/bin/pip" install --quiet websocket-client pillow
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
RAYON_NUM_THREADS=1 target/debug/robobo-lab grid --preset smoke --out "$work/smoke" > "$work/grid.log" 2>&1
"$venv/bin/python" .ci/browser_check.py "$work/smoke/report.html" "$work/shot.png"

cp -r "$work/smoke" "$work/broken"
rm "$work/broken/plots/overview.png" "$work/broken/comparisons.csv"
if "$venv/bin/python" .ci/browser_check.py "$work/broken/report.html" "$work/broken.png" > "$work/broken.log"; then
    echo "FAIL: a report with a missing plot and a missing file passed the browser check"
    exit 1
fi
if ! grep -q "^FAIL every image loads" "$work/broken.log" || ! grep -q "^FAIL every file link resolves" "$work/broken.log"; then
    echo "FAIL: the broken report failed for another reason:"
    cat "$work/broken.log"
    exit 1
fi
echo "browser check: the report passes, and a report missing a plot and a file is caught"
