#!/bin/bash
# One call of the device tool: trains composite SAC on a scene for a time budget, then renders
# its evaluation video (headless EGL, NVIDIA's driver) and writes its report, on the offline
# GPU host without the package installed (PYTHONPATH set, .gl's loaders unpacked: README).
# Leaves under $OUT at most 7 files: card.txt, command.log, config.json, log.jsonl,
# summary.json, video.gif, report.html. The run folder itself stays in /tmp (checkpoints are
# too large to come back).
#
#   experiments/gpu_video.sh halfcheetah_hurdle 200 -- [overrides]
set -u
OUT=${OUT:?set OUT to the folder that comes back}
env=$1; budget=$2; shift 2; [ "${1:-}" = "--" ] && shift
run=/tmp/gpu_video/$env
export MUJOCO_GL=egl
source "$(dirname "$0")/gpu_card.sh"
write_card mujoco
T0=$(date +%s)
{
  python -m composer train --env "$env" --no-progress --overwrite --time-limit "$budget" \
      runs_dir=/tmp/gpu_video run_name="$env" "$@"
  echo "rc=$? train after $(( $(date +%s) - T0 )) s"
  python -m composer video "$run" --episodes 1
  echo "rc=$? video after $(( $(date +%s) - T0 )) s"
  python -m composer report "$run"
  echo "rc=$? report after $(( $(date +%s) - T0 )) s"
} > "$OUT/command.log" 2>&1
for f in config.json log.jsonl summary.json video.gif report.html; do
  [ -f "$run/$f" ] && cp "$run/$f" "$OUT/"
done
grep -a 'rc=\|Error\|error' "$OUT/command.log" | tail -8
