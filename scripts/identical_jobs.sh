#!/usr/bin/env bash
# The comparison set of a restructuring: a fixed set of jobs whose outputs must stay byte-identical.
# Run it with the binaries before and after the change and compare the manifests (sha256 of every
# scene, mesh, image, signal and camera file, the generated inputs included; reports are left
# out, they hold timings):
#   scripts/identical_jobs.sh OLD_BIN /tmp/old && scripts/identical_jobs.sh NEW_BIN /tmp/new
#   diff /tmp/old/manifest.txt /tmp/new/manifest.txt
# Every job is deterministic (the field's training too, for its seed), so two runs of the same
# binaries agree. Usage: scripts/identical_jobs.sh BIN_DIR OUT_DIR   (about 30 s on 2 cores)
set -euo pipefail
BIN=$(cd "$1" && pwd)
OUT=$2
rm -rf "$OUT"
mkdir -p "$OUT"
OUT=$(cd "$OUT" && pwd)
ROOT=$(cd "$(dirname "$0")/.." && pwd)
SHARED="$ROOT/../shared/data"
IN=$OUT/inputs
q=--quiet

# The inputs: the creature at 20k Gaussians, and a radiance field trained briefly on its renders.
mkdir -p "$IN"
"$BIN/makescene" "$ROOT/scenes/creature.json" --gaussians 20000 -o "$IN/creature.ply" --mesh "$IN/creature.obj" $q
"$BIN/nerfdata" --recipe "$ROOT/scenes/creature_nerf.json" "$IN/creature.ply" -o "$IN/nerf" --train 24 --val 0 --test 1 --size 64 $q
"$BIN/nerftrain" "$IN/nerf/transforms_train.json" -o "$IN/field.ngp" --steps 150 \
  --box=-2,-0.5,-1.2,2,3.2,1.2 $q
S=$IN/creature.ply

cd "$OUT"
# The main job: an automatic cage, a scripted cage edit, the deformation (MVC exact, Green,
# sampled Jacobians) with before/after renders.
"$BIN/splatdeform" "$S" --auto-cage 120 --export-cage cage.obj $q
"$BIN/cageedit" cage.obj --op bend --region box:0.45,1.15,-1,2,3,1 --axis y --along 0.5,0.87,0 \
  --center 0.45,1.15,0 --angle 60 -o edit.obj $q
"$BIN/splatdeform" "$S" --cage cage.obj --target edit.obj -o mvc.ply --render-dir mvc --orbit 2 --width 160 --height 120 $q
"$BIN/splatdeform" "$S" --cage cage.obj --target edit.obj -o green.spz --coords green --outside drop $q
"$BIN/splatdeform" "$S" --cage cage.obj --target edit.obj -o sampled.ply --jacobian sampled --outside deform $q
# Lattices: exported, twisted by cageedit, applied.
"$BIN/splatdeform" "$S" --lattice 4,5,3 --export-lattice lattice.obj $q
"$BIN/cageedit" lattice.obj --op twist --region box:-3,1,-3,3,4,3 --axis y --center 0,1,0 --angle 30 -o lattice_edit.obj $q
"$BIN/splatdeform" "$S" --lattice 4,5,3 --lattice-target lattice_edit.obj --lattice-basis bernstein -o lattice.ply \
  --render-dir lattice --orbit 2 --width 160 --height 120 $q
# Edit files: the demo's nested-cage tail lift (stills and a 3-frame animation), a chain of a box
# edit and a lattice edit, and the same tail lift on the radiance field.
"$BIN/splatdeform" --edit "$ROOT/scenes/edits/creature_tail_lift.json" "$S" -o tail.ply --render-dir tail --frames 3 $q
cat > chain.json << EOF
{"splatdeform_edit": 1, "scene": "$S",
 "edits": [
  {"name": "head", "inner": {"box": [[0.6, 1.4, -0.6], [1.6, 2.6, 0.6]]}, "outer": {"offset": 0.8},
   "target": {"ops": [{"op": "translate", "by": [0.1, 0.2, 0]}, {"op": "scale", "factors": 1.1, "center": [1.1, 2.0, 0]}]}},
  {"name": "body", "lattice": {"nodes": [3, 3, 3], "basis": "bernstein"},
   "target": {"ops": [{"op": "twist", "axis": [1, 0, 0], "center": [0, 1, 0], "angle": 20, "region": "box:-9,-9,-9,9,9,9"}]}}],
 "render": {"cameras": {"orbit": 2, "width": 128, "height": 96}}}
EOF
"$BIN/splatdeform" --edit chain.json -o chain.ply --render-dir chain --frames 2 $q
cat > field_edit.json << EOF
{"splatdeform_edit": 1, "scene": "$IN/field.ngp",
 "edits": [{"name": "lift the tail", "inner": {"auto": {"region": "box:-3,0.3,-1,-0.75,1.6,1", "vertices": 60}},
   "outer": {"offset": 0.4}, "target": {"ops": [{"op": "rotate", "axis": [0, 0, 1], "angle": -30, "center": [-0.75, 1.0, 0]}]}}],
 "render": {"cameras": {"orbit": 2, "width": 96, "height": 96}}}
EOF
"$BIN/nerfedit" field_edit.json -o field_edit --frames 2 $q
# A cage fitted to the MVC job's silhouettes (Ceres, 6 iterations at 64 px).
"$BIN/splatrender" mvc.ply --cameras mvc/cameras.json --format mask --out masks $q
"$BIN/cagefit" "$S" --cage cage.obj --masks masks --cameras mvc/cameras.json -o fitted.obj --resolution 64 --iterations 6 $q
# Cages for meshes and signal transfer, when the shared data is there.
if [ -f "$SHARED/meshes/spot.obj" ]; then
  "$BIN/cagebuild" "$SHARED/meshes/spot.obj" --vertices 150 -o spot_cage.obj $q
  "$BIN/cagetransfer" --cage spot_cage.obj --harmonic y --bands 4 --target "$SHARED/meshes/spot.obj" -o spot_bands.ply \
    --values spot_bands.csv $q
fi
"$BIN/cagetransfer" --cage cage.obj --harmonic x --target "$S" -o harmonic.spz $q

# Every output but the reports (cameras.json and transforms files are outputs, not reports).
{ find . -type f ! -name '*.json'; find . -type f \( -name cameras.json -o -name 'transforms_*.json' \); } |
  sort | xargs sha256sum > "$OUT.manifest.tmp"
mv "$OUT.manifest.tmp" manifest.txt
echo "identical_jobs: $(wc -l < manifest.txt) files in $OUT/manifest.txt"
