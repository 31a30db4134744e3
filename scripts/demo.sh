#!/usr/bin/env bash
# `make demo`: generate the bundled scene and render it. Usage: scripts/demo.sh BIN_DIR
set -euo pipefail
BIN=${1:-build/bin}
OUT=out/demo
mkdir -p "$OUT"
echo "demo: generating the bundled scene from scenes/creature.json"
"$BIN/makescene" scenes/creature.json -o "$OUT/creature.ply" --mesh "$OUT/creature.obj" --report "$OUT/makescene.json"
echo "demo: rendering a 24-view orbit at 800x600"
"$BIN/splatrender" "$OUT/creature.ply" --orbit 24 --width 800 --height 600 --elevation 15 \
  --background 0.93,0.94,0.96 --out "$OUT/orbit" --report "$OUT/render.json"
"$BIN/splatsheet" "$OUT/orbit/orbit_000.png" "$OUT/orbit/orbit_006.png" "$OUT/orbit/orbit_012.png" \
  "$OUT/orbit/orbit_018.png" --labels "azimuth 0,azimuth 90,azimuth 180,azimuth 270" -o "$OUT/overview.png"
echo "demo: done. Scene $OUT/creature.ply (mesh $OUT/creature.obj), views in $OUT/orbit/, overview $OUT/overview.png"
