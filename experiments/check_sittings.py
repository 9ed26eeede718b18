"""Checks a GPU queue's sittings (``experiments/gpu_queue.sh``) before any of them trains: each
one's comparison parses its arguments as the sitting would (scene, methods, a learner's
settings, config overrides, whether the checkout's result file holds measured rows the
sitting would drop) and stops there (``--check``), training and writing nothing. A typo in
the third sitting of a call must not cost the GPU time of the first two, nor be found only
after them.

    python -m experiments.check_sittings 'table1 pusher ppo 495 --ppo seeds_at_once=4' ...

Each sitting is ``WHAT SCENE METHODS SECONDS [options and overrides]``, as gpu_queue.sh takes
it. Exit 0 when every sitting passes, else 2 with one line per refused sitting on stderr.
"""

from __future__ import annotations

import contextlib
import importlib
import io
import pathlib
import sys

MODULES = {"table1": ("experiments.table1", "--methods"), "tune": ("experiments.tune_baselines", "--method"),
           "hiro": ("experiments.hiro_comparison", "--methods")}


def check(sitting: str, results: pathlib.Path = pathlib.Path("results")) -> str | None:
    """None where the sitting's comparison accepts it; else the reason, one line."""
    words = sitting.split()
    if len(words) < 4 or words[0] not in MODULES or not words[3].isdigit():
        return "must give WHAT SCENE METHODS SECONDS first, WHAT one of " + ", ".join(MODULES)
    what, scene, methods, seconds, rest = words[0], words[1], words[2], words[3], words[4:]
    module_name, pick = MODULES[what]
    module = importlib.import_module(module_name)
    # the checkout's results (whose file gpu_comparison.sh copies in first), unless the
    # sitting gives its own --out (the last one given wins, as in gpu_comparison.sh)
    argv = ["--env", scene, pick, methods, "--time-limit", seconds, "--out", str(results), *rest, "--check"]
    errors = io.StringIO()
    try:
        with contextlib.redirect_stderr(errors), contextlib.redirect_stdout(io.StringIO()):
            code = module.main(argv)
    except SystemExit as stop:
        code = stop.code if isinstance(stop.code, int) else 2
    if code == 0:
        return None
    lines = [line for line in errors.getvalue().strip().splitlines() if line.strip()]
    return lines[-1].removeprefix("error: ") if lines else f"refused (exit status {code})"


def main(argv: list[str] | None = None) -> int:
    sittings = sys.argv[1:] if argv is None else argv
    if not sittings:
        print("error: give the sittings to check, each 'WHAT SCENE METHODS SECONDS ...'", file=sys.stderr)
        return 2
    refused = [(sitting, reason) for sitting in sittings if (reason := check(sitting)) is not None]
    for sitting, reason in refused:
        print(f"error: sitting '{sitting}': {reason}", file=sys.stderr)
    return 2 if refused else 0


if __name__ == "__main__":
    sys.exit(main())
