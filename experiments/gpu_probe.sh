#!/bin/bash
# One device call that trains a few variants of one composite experiment for a fixed time
# each and brings back their summaries and per-epoch logs (card.txt, then 2 files a variant):
#
#   experiments/gpu_probe.sh SCENE SECONDS "name:override override ..." ["name:..." ...]
#
# e.g. experiments/gpu_probe.sh ant_random_goal 110 "paper:" "hold25:sac.weight_noise_hold=25"
# Back here, `python -m experiments.probe_table FOLDER --commit C` puts the summaries in one table
# (the run folders stay on the GPU host, so name the variants by what they change).
# Every variant shares PROBE_BASE (the issue 16 probe's settings: 128 envs, one update per 4
# env steps, batch 256, reward scale 5, learned alpha, 2 seeds).
set -u
OUT=${OUT:?set OUT to the folder that comes back}
scene=$1; seconds=$2; shift 2
PROBE_BASE="policy=composite train.num_envs=128 train.updates_per_step=32 sac.batch_size=256 sac.reward_scale=5
 train.seeds=2 train.steps_per_epoch=25600 train.epochs=40 train.warmup_steps=10240 train.buffer_size=1000000
 train.eval_episodes=32 train.checkpoint_every=1000"
source "$(dirname "$0")/gpu_card.sh"
write_card mujoco
for variant in "$@"; do
  name=${variant%%:*}; overrides=${variant#*:}
  python -m composer train --env "$scene" --no-progress --time-limit "$seconds" --results "$OUT/$name.json" \
    $PROBE_BASE run_name=probe-$name $overrides > "/tmp/$name.log" 2>&1
  echo "$name rc=$?" >> "$OUT/card.txt"
  tail -4 "/tmp/$name.log" >> "$OUT/card.txt"
  cp "runs/probe-$name/log.jsonl" "$OUT/$name.jsonl" 2>/dev/null
done
cat "$OUT/card.txt"
