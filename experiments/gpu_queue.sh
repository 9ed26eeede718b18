#!/bin/bash
# Several short comparison sittings in one device call (experiments/gpu_comparison.sh each),
# one after another within SECONDS, so a 10-minute call is not spent on one 2-minute row.
# A call brings back at most 8 files: each sitting's files go into one archive,
# $OUT/<k>-<what>-<scene>.tar.gz, beside card.txt and queue.log (so at most 6 sittings).
# Unpack them into results/ with `python -m experiments.collect_gpu DIR`.
#
#   experiments/gpu_queue.sh SECONDS 'table1 pusher trpo 150' 'table1 ant_cross_maze trpo 150' ...
#
# queue.log says, per sitting, its exit status, when it ended and which rows it left begun but
# not finished (their epochs are on this host only: continue them before it is given back).
#
# Each sitting is gpu_comparison.sh's arguments, its own time limit last but its options
# (that limit is cut to what is left of SECONDS, and a sitting is not started once SECONDS
# are spent). A sitting stops before an epoch that would end past its limit, but a method it
# starts always runs its first epoch (with its compile), and writing the results follows: leave
# the call's timeout a margin of about a minute beyond SECONDS.
set -u
OUT=${OUT:?set OUT to the folder that comes back}
total=${1:-}
case $total in ''|*[!0-9]*) echo "error: first argument must be the queue's seconds, got '${1:-}'" >&2; exit 2 ;; esac
shift
[ $# -ge 1 ] && [ $# -le 6 ] || { echo "error: give 1 to 6 sittings (8 files come back: card, log, one archive each), got $#" >&2; exit 2; }
here=$(dirname "$0")
for sitting in "$@"; do  # all checked before any runs: a typo must not cost the call
  read -ra words <<< "$sitting"
  case ${words[0]:-} in table1|tune|hiro) ;; *)
    echo "error: sitting '$sitting' must start with table1, tune or hiro" >&2; exit 2 ;; esac
  case ${words[3]:-} in ''|*[!0-9]*)
    echo "error: sitting '$sitting' must give WHAT SCENE METHODS SECONDS first" >&2; exit 2 ;; esac
done
# and each sitting's comparison takes its arguments (settings, overrides, no measured row of the
# checkout's result file dropped: experiments/check_sittings.py, which trains nothing), all before any runs
python -m experiments.check_sittings "$@" || exit 2
source "$here/gpu_card.sh"
write_card mujoco
start=$(date +%s)
k=0
for sitting in "$@"; do
  k=$((k + 1))
  read -ra words <<< "$sitting"
  spent=$(( $(date +%s) - start ))
  left=$(( total - spent ))
  if [ $left -le 0 ]; then
    echo "$k '$sitting': not started, the queue's $total s were spent" >> "$OUT/queue.log"
    continue
  fi
  [ "${words[3]}" -gt $left ] && words[3]=$left
  name="$k-${words[0]}-${words[1]}"
  mkdir -p "$OUT/$name"
  OUT="$OUT/$name" bash "$here/gpu_comparison.sh" "${words[@]}" > "$OUT/$name/stdout.txt" 2>&1
  rc=$?
  # rows begun but not finished: their epochs live in this host's run folders only (PPO's
  # finished seeds travel in the result file), so say so before the host is given back
  partial=$(grep -ho '^| [^|]* | not yet run ([1-9][0-9]* of [0-9]* [a-z]*)' "$OUT/$name"/*.md 2>/dev/null \
    | sed 's/^| //; s/ | not yet run / /' | paste -sd ';' -)
  tar -czf "$OUT/$name.tar.gz" -C "$OUT" "$name" && rm -rf "${OUT:?}/$name"
  echo "$k '${words[*]}': rc=$rc, done at $(( $(date +%s) - start )) s${partial:+; begun, not finished: $partial}" \
    >> "$OUT/queue.log"
done
cat "$OUT/queue.log"
