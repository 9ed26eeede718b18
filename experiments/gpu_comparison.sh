#!/bin/bash
# One device call of a comparison on one scene, on the offline GPU host (PYTHONPATH set as in
# ../shared/gpu/README.md): Table 1 (experiments/table1.py), a baseline's tuning grid
# (experiments/tune_baselines.py: METHOD is the one baseline) or HIRO's figure
# (experiments/hiro_comparison.py). At most 8 files come back in $OUT: card.txt,
# comparison.log, the scene's results (.json, .md, _curves.png; Table 1 also table1.md), the
# first method's per-epoch log (tune: the newest run of its one method) and, for a composite,
# its attention picture (<scene>_attention.png the paper variant's, <scene>_<method>_attention.png
# an ablation's or HIRO's smoothed composite's; with --tag T, <scene>_T_attention.png and <scene>_T_<method>_attention.png).
#
#   experiments/gpu_comparison.sh table1|tune|hiro SCENE METHODS SECONDS [section.field=value ...]
#   experiments/gpu_comparison.sh table1 ant_random_goal composite 450
#   experiments/gpu_comparison.sh table1 ant_cross_maze composite,flat 450 --paper-budget
#   experiments/gpu_comparison.sh tune ant_random_goal flat 450 --grid sac.reward_scale=1,20 train.seeds=3
#   experiments/gpu_comparison.sh hiro ant_maze composite,flat 450
#
# SECONDS is the comparison's --time-limit: a method still training checkpoints and stops
# before an epoch that would end past it (composer/time_limit.py: the next epoch is taken to
# last as long as the quickest so far), and a next method is started only when the one before
# it finished with time left for a first epoch as long as that one's first (compile included:
# a method's first epoch always runs, so leave the call the margin of one); the run folder stays
# on the GPU host, so a next call made while that machine is still warm (within its idle
# release) continues it.
set -u
OUT=${OUT:?set OUT to the folder that comes back}
what=${1:-}
case $what in
  table1) module=experiments.table1; pick=--methods ;;
  tune) module=experiments.tune_baselines; pick=--method ;;
  hiro) module=experiments.hiro_comparison; pick=--methods ;;
  *) echo "error: first argument must be table1, tune or hiro, got '${1:-}'" >&2; exit 2 ;;
esac
[ $# -ge 4 ] || { echo "usage: $0 table1|tune|hiro SCENE METHODS SECONDS [section.field=value ...]" >&2; exit 2; }
scene=$2; methods=$3; seconds=$4; shift 4
source "$(dirname "$0")/gpu_card.sh"
write_card mujoco
# the options of the comparison's that name its files: --runs (where its run folders go),
# --paper-budget (Table 1's <scene>_3M files) and --tag (a variant's <scene>_<tag> files)
runs=runs; budget=; tag=(); previous=
for arg in "$@"; do
  case $arg in --runs=*) runs=${arg#--runs=} ;; --paper-budget) budget=--paper-budget ;;
    --tag=*) tag=(--tag "${arg#--tag=}") ;; esac
  [ "$previous" = --runs ] && runs=$arg
  [ "$previous" = --tag ] && tag=(--tag "$arg")
  previous=$arg
done
# the registry's name of the scene (antpush -> ant_push), the stem of the result files and the
# start of the run folders' names, as the comparison gives them (experiments/result_names.py)
read -r name result run_prefix < <(python -m experiments.result_names "$what" "$scene" "$methods" $budget ${tag[@]+"${tag[@]}"}) \
  || { echo "error: could not name the result files of $what on $scene" >&2; exit 2; }
# the checkout's result file goes first into $OUT: its complete rows, measured on machines gone
# since, are kept beside this call's (experiments/comparison.py), so the file that comes back
# holds every method measured so far
[ -e "results/$result.json" ] && cp "results/$result.json" "$OUT/"
python -m "$module" --env "$scene" "$pick" "$methods" --time-limit "$seconds" --out "$OUT" "$@" \
  >> "$OUT/comparison.log" 2>&1
echo "rc=$?" >> "$OUT/comparison.log"
first=${methods%%,*}
run=$(ls -td "$runs/$run_prefix-$first"-* 2>/dev/null | head -1)  # the newest: this call's
if [ -n "$run" ]; then
  [ -e "$run/log.jsonl" ] && cp "$run/log.jsonl" "$OUT/${first}_log.jsonl"  # (PPO: once all its seeds are done)
  # a run draws its attention picture when it finishes, and only then: copied as it is (drawing
  # it here would restore the whole checkpoint, replay and all, and compile a rollout: on Cross
  # Maze that outlasted the call's margin); a run stopped by the time limit brings none back.
  # <scene>_attention.png is the composite's; an ablation's (or HIRO's smoothed composite's)
  # picture is named by its method, a tagged call's by its tag too
  # (<scene>_<tag>[_<method>]_attention.png), so that a variant's picture does not overwrite the
  # one its scene's untagged or other-tagged rows drew.
  stem=$name${tag[1]+_${tag[1]}}
  case $first in composite) picture=${stem}_attention.png ;; no-brnn|released|composite-smoothed) picture=${stem}_${first}_attention.png ;;
    *) picture= ;; esac
  [ -n "$picture" ] && [ -e "$run/attention.png" ] && cp "$run/attention.png" "$OUT/$picture"
fi
tail -25 "$OUT/comparison.log"
