#!/usr/bin/env bash
# One nested-cage edit's animation rendered in shards by a Slurm job array: task i of T renders
# frames [i*N/T, (i+1)*N/T) with --frame-range, all into the same folder (each frame is its own
# file, written atomically, so the shards never touch each other's output). The toolkit's
# scale-out path is an existing scheduler; nothing here is Slurm-specific except the two
# variables below, so any array scheduler (or a shell loop) can run it the same way.
#
#   sbatch --array=0-7 scripts/slurm_frames.sh                       # 8 tasks, the defaults below
#   EDIT=my_edit.json FRAMES=120 OUT=out/anim sbatch --array=0-15 scripts/slurm_frames.sh
#   TOOL=splatdeform SCENE=scene.ply sbatch --array=0-3 scripts/slurm_frames.sh   # a splat scene
#
# Afterwards OUT/frames/<view>_<frame>.png holds every frame; e.g. ffmpeg -framerate 24 -i
# OUT/frames/orbit_000_%04d.png orbit_000.mp4 makes a clip of one view.
#SBATCH --job-name=splatdeform-frames
#SBATCH --cpus-per-task=4
#SBATCH --time=01:00:00
#SBATCH --output=slurm-frames-%A_%a.out
set -euo pipefail
EDIT=${EDIT:-scenes/edits/creature_head_tilt.json}
FRAMES=${FRAMES:-48}
OUT=${OUT:-out/frames}
TOOL=${TOOL:-nerfedit}
BIN=${BIN:-build/bin}
SCENE=${SCENE:-}
ID=${SLURM_ARRAY_TASK_ID:?run as a job array (sbatch --array=0-7 ...), or set SLURM_ARRAY_TASK_ID and SLURM_ARRAY_TASK_COUNT}
COUNT=${SLURM_ARRAY_TASK_COUNT:?set SLURM_ARRAY_TASK_COUNT (Slurm sets it for arrays)}
FIRST=$(( ID * FRAMES / COUNT ))
LAST=$(( (ID + 1) * FRAMES / COUNT ))
if (( FIRST >= LAST )); then
  echo "slurm_frames: task $ID of $COUNT has no frames (only $FRAMES frames)"
  exit 0
fi
THREADS=${SLURM_CPUS_PER_TASK:-0}
mkdir -p "$OUT"
echo "slurm_frames: task $ID of $COUNT renders frames $FIRST to $(( LAST - 1 )) of $FRAMES ($TOOL)"
case "$TOOL" in
  nerfedit)
    "$BIN/nerfedit" "$EDIT" -o "$OUT" --frames "$FRAMES" --frame-range "$FIRST:$LAST" --threads "$THREADS" \
      --report "$OUT/report_$ID.json" --quiet ;;
  splatdeform)
    "$BIN/splatdeform" --edit "$EDIT" ${SCENE:+"$SCENE"} --render-dir "$OUT" --frames "$FRAMES" --frame-range "$FIRST:$LAST" \
      --threads "$THREADS" --report "$OUT/report_$ID.json" --quiet ;;
  *) echo "slurm_frames: TOOL must be nerfedit or splatdeform, not $TOOL" >&2; exit 2 ;;
esac
