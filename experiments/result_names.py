"""The names a comparison gives its files, for the shell (``experiments/gpu_comparison.sh``),
so that the scripts do not spell them out again:

    python -m experiments.result_names table1|tune|hiro SCENE [METHOD] [--paper-budget] [--tag NAME]

prints the scene's registry name, the stem of the result files (``results/<stem>.json``) and
the start of the run folders' names (``<runs>/<run prefix>-<method>-<hash>``), one line,
space-separated. METHOD (the tuned baseline) is for ``tune`` only; ``--paper-budget``, for
``table1`` only, names Table 1's files at the paper's budget; ``--tag``, for ``table1``,
``tune`` and ``hiro``, a variant's (``experiments/table1.py``, ``experiments/tune_baselines.py``,
``experiments/hiro_comparison.py``).
"""

from __future__ import annotations

import sys

from envs_mjx import registry
from experiments import hiro_comparison, table1, tune_baselines


def names(what: str, scene: str, method: str | None = None, paper_budget: bool = False,
          tag: str | None = None) -> tuple[str, str, str]:
    """(registry name, result stem, run prefix) of comparison ``what`` on ``scene``."""
    scene = registry.canonical(scene)
    if paper_budget and what != "table1":
        raise ValueError(f"--paper-budget is Table 1's option, not {what}'s")
    if tag and what not in ("table1", "tune", "hiro"):
        raise ValueError(f"--tag is Table 1's, tune's and HIRO's option, not {what}'s")
    if what == "table1":
        return scene, table1.prefix(scene, paper_budget, tag), table1.run_prefix(scene)
    if what == "tune":
        if not method:
            raise ValueError(f"tune needs the tuned method ({', '.join(tune_baselines.BASELINES)})")
        return scene, tune_baselines.prefix(scene, method, tag), table1.run_prefix(scene)
    if what == "hiro":
        return scene, hiro_comparison.prefix(scene, tag), hiro_comparison.run_prefix(scene)
    raise ValueError(f"the comparison must be table1, tune or hiro, got {what!r}")


def main(argv=None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    paper_budget = "--paper-budget" in argv
    argv = [a for a in argv if a != "--paper-budget"]
    tag = None
    if "--tag" in argv and argv.index("--tag") + 1 < len(argv):
        at = argv.index("--tag")
        tag, argv = argv[at + 1], argv[:at] + argv[at + 2:]
    if len(argv) not in (2, 3) or "--tag" in argv:
        print("usage: python -m experiments.result_names table1|tune|hiro SCENE [METHOD] [--paper-budget] [--tag NAME]",
              file=sys.stderr)
        return 2
    try:
        print(" ".join(names(*argv, paper_budget=paper_budget, tag=tag)))
    except ValueError as err:
        print(f"error: {err}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
