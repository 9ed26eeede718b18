#!/bin/bash
# One call of the device tool for the training benchmark and the update profile, on the
# offline GPU host (PYTHONPATH set as in ../shared/gpu/README.md). Results go to $OUT (at most
# 4 files: card.txt, command.log, bench_train.{json,md} and profile_<scene>.json), and
# results/bench_train.json is continued if it came along in the working tree (--resume).
# Bring a call's file back with `python -m experiments.collect_gpu DIR`, which merges its new
# calls into results/bench_train.json (two calls on one warm host each start from the committed one).
#
#   experiments/gpu_bench.sh profile ant_random_goal
#   experiments/gpu_bench.sh bench --settings 128x32,4096x1 --time-limit 400 [--resume]
#   experiments/gpu_bench.sh scenes --scenes brax_ant,ant_maze,ant_push,ant_push-no_block
set -u
OUT=${OUT:?set OUT to the folder that comes back}
what=$1; shift
# several invocations may share one call (one $OUT): the card is written once, and the bench
# continues the file the first one brought or made
source "$(dirname "$0")/gpu_card.sh"
write_card mujoco brax
case $what in
  profile) python -m experiments.profile_update --scene "$1" --out "$OUT" >> "$OUT/command.log" 2>&1 ;;
  bench) [ -e "$OUT/bench_train.json" ] || cp results/bench_train.json "$OUT/" 2>/dev/null
         python -m experiments.bench --out "$OUT" "$@" >> "$OUT/command.log" 2>&1 ;;
  scenes) python -m experiments.profile_scene --out "$OUT" "$@" >> "$OUT/command.log" 2>&1 ;;
  *) echo "unknown: $what (profile, bench or scenes)"; exit 2 ;;
esac
echo "rc=$?" >> "$OUT/command.log"
tail -30 "$OUT/command.log"
