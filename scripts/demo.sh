#!/usr/bin/env bash
# `make demo`: the main job on the bundled scene. Generate the creature, build its cage
# automatically, bend the neck and raise the tail by script, deform the scene through the cage and
# write before/after images and reports; then one nested-cage edit file applied to the splats and to
# a radiance field trained on their renders. Usage: scripts/demo.sh BIN_DIR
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

echo "demo: building a 200-vertex cage around the scene"
"$BIN/splatdeform" "$OUT/creature.ply" --auto-cage 200 --export-cage "$OUT/cage.obj" --report "$OUT/cage.json"
echo "demo: editing the cage: turn the neck 60 degrees, raise the tail 50 degrees"
"$BIN/cageedit" "$OUT/cage.obj" --op bend --region box:0.45,1.15,-1,2,3,1 --axis y --along 0.5,0.87,0 \
  --center 0.45,1.15,0 --angle 60 -o "$OUT/edit_neck.obj"
"$BIN/cageedit" "$OUT/edit_neck.obj" --op bend --region box:-3,0.3,-1,-0.6,1.6,1 --axis z --along -1,-0.35,0 \
  --center -0.6,1.0,0 --angle -50 -o "$OUT/edit.obj"
echo "demo: deforming the scene through the cage"
"$BIN/splatdeform" "$OUT/creature.ply" --cage "$OUT/cage.obj" --target "$OUT/edit.obj" -o "$OUT/creature_deformed.ply" \
  --render-dir "$OUT/deform" --orbit 4 --width 640 --height 480 --elevation 20 --background 0.93,0.94,0.96 \
  --report "$OUT/deform.json" --html "$OUT/deform.html"
echo "demo: the same nested-cage edit (scenes/edits/creature_tail_lift.json) on the splats and on a radiance field"
"$BIN/splatdeform" --edit scenes/edits/creature_tail_lift.json "$OUT/creature.ply" -o "$OUT/splat_edit/creature_edited.ply" \
  --render-dir "$OUT/splat_edit" --report "$OUT/splat_edit/report.json"
test -f out/nerf/creature/transforms_test.json || { rm -rf out/nerf/creature && bash scripts/nerf_dataset.sh "$BIN"; }
echo "demo: training the creature's radiance field (a short recipe: 1500 steps)"
# The box leaves room around the creature: content an edit moves out of a field's box is not drawn
# (the head tilt lifts the head above the data's tight box, sd_box).
"$BIN/nerftrain" out/nerf/creature/transforms_train.json -o out/nerf/creature.ngp --steps 1500 --box=-2,-0.5,-1.2,2,3.2,1.2 \
  --report "$OUT/nerf_train.json"
"$BIN/nerfedit" scenes/edits/creature_tail_lift.json -o "$OUT/nerf_edit" --report "$OUT/nerf_edit/report.json"
echo "demo: done."
echo "  scene       $OUT/creature.ply (mesh $OUT/creature.obj), orbit views $OUT/orbit/, overview $OUT/overview.png"
echo "  cage        $OUT/cage.obj, edited $OUT/edit.obj"
echo "  deformed    $OUT/creature_deformed.ply, before/after sheets $OUT/deform/sheet_orbit_00{0..3}.png, report $OUT/deform.json"
echo "              before/after page $OUT/deform.html (open it in a browser; the 3D view needs scripts/install-deps.sh --with-node-tools)"
echo "  nested-cage edit: splats $OUT/splat_edit/sheet_orbit_00{0..3}.png, field $OUT/nerf_edit/sheet_orbit_00{0..3}.png (field out/nerf/creature.ngp)"
