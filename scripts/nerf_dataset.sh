#!/usr/bin/env bash
# Renders the NeRF-synthetic dataset of the bundled scene from its recipe scenes/creature_nerf.json
# (run `make demo` first for out/demo/creature.ply). Usage: scripts/nerf_dataset.sh [BIN_DIR]
set -euo pipefail
BIN=${1:-build/bin}
"$BIN/nerfdata" --recipe scenes/creature_nerf.json
