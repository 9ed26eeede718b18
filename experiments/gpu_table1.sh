#!/bin/bash
# One device call of Table 1 on one scene (experiments/table1.py), on the offline GPU host
# (PYTHONPATH set as in ../shared/gpu/README.md). At most 8 files come back in $OUT:
# card.txt, table1.log, <scene>.{json,md}, <scene>_curves.png, table1.md, the first method's
# per-epoch log and, for a composite, its attention picture.
#
#   experiments/gpu_table1.sh SCENE METHODS SECONDS [section.field=value ...]
#   experiments/gpu_table1.sh ant_random_goal composite 450
#
# SECONDS is the comparison's --time-limit: a method still training checkpoints after the
# first epoch past it and stops; the run folder stays on the GPU host, so a next call made
# while that machine is still warm (within its idle release) continues it.
set -u
OUT=${OUT:?set OUT to the folder that comes back}
scene=$1; methods=$2; seconds=$3; shift 3
source "$(dirname "$0")/gpu_card.sh"
write_card mujoco
python -m experiments.table1 --env "$scene" --methods "$methods" --time-limit "$seconds" --out "$OUT" "$@" \
  >> "$OUT/table1.log" 2>&1
echo "rc=$?" >> "$OUT/table1.log"
first=${methods%%,*}
run=$(ls -d runs/table1-"$scene"-"$first"-* 2>/dev/null | head -1)
if [ -n "$run" ]; then
  cp "$run/log.jsonl" "$OUT/${first}_log.jsonl"
  case $first in composite|no-brnn|released)
    python -m composer attention "$run" --out "$OUT/${scene}_attention.png" >> "$OUT/table1.log" 2>&1 ;;
  esac
fi
tail -25 "$OUT/table1.log"
