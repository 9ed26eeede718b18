"""When a job that must fit a time slot stops: before a piece of work that would end past it.

A device call is killed at its own timeout, so a training sitting's ``time_limit_s`` has to be
a bound, not a floor: stopping after the first epoch that *ends* past the limit overran it by
a whole epoch (and, on Ant Cross Maze's composite, by more than the call's margin). The next
epoch is taken to last as long as the quickest one seen, in this sitting or in the run's earlier
ones (the first epoch of a sitting carries its compile, so it overstates the rest). The caller
adds to the elapsed time what stopping itself will cost (the runner: its last checkpoint's
save). A sitting always does one piece of work: without one nothing is known of how long they
take.
"""

from __future__ import annotations

from typing import Iterable


def logged_seconds(records: Iterable[dict]) -> list[float]:
    """The ``seconds`` of a run log's epoch records (earlier sittings'), where they have one."""
    return [r["seconds"] for r in records if isinstance(r.get("seconds"), (int, float))]


def next_fits(time_limit_s: float | None, elapsed_s: float, seconds_seen: Iterable[float]) -> bool:
    """Whether one more piece of work (an epoch, a seed), taking as long as the quickest of
    ``seconds_seen`` (the wall seconds of those done), ends within ``time_limit_s`` of the
    sitting's start, ``elapsed_s`` ago (plus whatever the caller reserves for stopping). No
    limit: always; nothing seen yet: always (a sitting does at least one)."""
    if time_limit_s is None:
        return True
    seen = [float(s) for s in seconds_seen if s is not None and s >= 0]
    if not seen:
        return True
    return elapsed_s + min(seen) <= time_limit_s
