#!/usr/bin/env bash
# The Python package's types, on the wheel installed in a virtual environment:
#   bash .ci/python-typing.sh VENV/bin/python
# Installs mypy into that environment, then checks, from an empty directory outside the repository (so
# that only the installed wheel is imported and type-checked):
#   - the wheel holds robobo_lab/py.typed and robobo_lab/_native.pyi;
#   - mypy's stubtest: the stubs of robobo_lab._native (and the inline hints of the pure-Python modules)
#     agree with the modules at runtime, every name and signature;
#   - mypy --strict on the package itself and on crates/robobo-py/tests/typing_example.py, a typed use of
#     the API whose wrong calls the stubs must refuse; then runs that example.
set -euo pipefail
if [ $# -ne 1 ]; then
    echo "usage: $0 VENV/bin/python (the Python of a virtual environment with robobo_lab installed)" >&2
    exit 2
fi
py="$1"
repo="$(cd "$(dirname "$0")/.." && pwd)"
"$py" -m pip install --quiet mypy
"$py" -m mypy --version

work="$(mktemp -d)"
trap 'rm -rf "$work"' EXIT
cd "$work"
"$py" - <<'EOF'
import pathlib, robobo_lab
package = pathlib.Path(robobo_lab.__file__).parent
missing = [name for name in ("py.typed", "_native.pyi") if not (package / name).is_file()]
assert not missing, f"the installed robobo_lab ({package}) lacks {', '.join(missing)}"
EOF
"$py" -m mypy.stubtest robobo_lab
"$py" -m mypy --strict --cache-dir "$work/mypy-cache" -p robobo_lab
"$py" -m mypy --strict --cache-dir "$work/mypy-cache" "$repo/crates/robobo-py/tests/typing_example.py"
"$py" "$repo/crates/robobo-py/tests/typing_example.py"
