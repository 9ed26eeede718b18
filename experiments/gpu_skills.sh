#!/bin/bash
# Trains skill families on the offline GPU host inside one call of the device tool, each in
# its own time budget, and leaves under $OUT only what comes back small: one archive per
# family (its skill files, results, the command's log and its run's logs, not its
# checkpoints), tarred as soon as it ends, and card.txt. The device returns at most 8 files
# a call, so nothing else is written there: the log's last lines go to stdout.
#
#   experiments/gpu_skills.sh ant:330 halfcheetah:230 -- [overrides for every family]
#
# A budget is the family's whole wall-clock (s); training stops 110 s before it (the
# trainer's --time-limit), which leaves time for the fresh 256-episode evaluation and saving.
# Families start only while at least 120 s of END (default 555 s) remain.
set -u
OUT=${OUT:?set OUT to the folder that comes back}
families=(); while [ $# -gt 0 ] && [ "$1" != "--" ]; do families+=("$1"); shift; done
[ $# -gt 0 ] && shift
source "$(dirname "$0")/gpu_card.sh"
write_card mujoco
T0=$(date +%s); END=${END:-555}
for spec in "${families[@]}"; do
  env=${spec%%:*}; budget=${spec#*:}; work=/tmp/gpu_skills/$env
  left=$(( END - ($(date +%s) - T0) )); [ "$budget" -gt "$left" ] && budget=$left
  if [ "$budget" -lt 120 ]; then echo "skip $env: $left s left"; continue; fi
  echo "=== $env at $(( $(date +%s) - T0 )) s, budget $budget s"
  mkdir -p "$work"
  timeout "$budget" python -m composer skills --env "$env" --out "$work/skill_files" --results "$work/results" \
      --time-limit $(( budget - 110 )) runs_dir="$work/runs" "$@" > "$work/command.log" 2>&1
  echo "rc=$? for $env after $(( $(date +%s) - T0 )) s" | tee -a "$work/command.log"
  (cd "$work" && tar czf "$OUT/$env.tgz" command.log skill_files results runs/*/log.jsonl runs/*/summary.json \
      runs/*/config.json 2>/dev/null)
  grep -a 'saved\|Error' "$work/command.log" | tail -6
done
