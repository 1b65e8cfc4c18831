#!/usr/bin/env bash
# reward-fsm and the one workspace crate it depends on (ron-locate) package and build as they would be
# published: `cargo publish --dry-run` for both together, so reward-fsm's packaged manifest resolves
# ron-locate from the packaged ron-locate (cargo's local overlay, cargo >= 1.90) rather than from crates.io.
# Needs no network but crates.io's index and downloads (the crates' own dependencies), and no token.
# `--allow-dirty`: files that earlier CI steps leave in the work tree are not part of either package.
set -euo pipefail
cd "$(dirname "$0")/.."

cargo publish --dry-run -p ron-locate -p reward-fsm --allow-dirty
