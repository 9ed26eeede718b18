"""Runs a paper experiment (``experiments.configs.EXPERIMENTS[env]``) and writes its figures
to ``results/<env>.json`` and ``results/<env>.md``, with the card and the versions.

    python -m experiments.reproduce --env pointmass [section.field=value ...]

On HIRO's scenes (antmaze, antpush, antfall and the point-mass maze) it runs the comparison
of composite HIRO against standard HIRO instead: ``experiments/hiro_comparison.py``, to
``results/hiro_<scene>.*``, and takes that script's options (``--time-limit``, ``--methods``).
On Table 1's scenes (ant_random_goal, ant_cross_maze, pusher, halfcheetah_hurdle) it runs
Table 1's comparison, ``experiments/table1.py``, to ``results/<scene>.*`` and
``results/table1.md``, with that script's options.
"""

from __future__ import annotations

import argparse
import json
import pathlib
import shutil
import sys
import time

from composer import config as C
from composer import runner
from envs_mjx.registry import canonical
from experiments import hiro_comparison, table1
from experiments.comparison import commit
from experiments.configs import EXPERIMENTS, TABLE1_SCENES

RESULTS = pathlib.Path(__file__).resolve().parent.parent / "results"
# What the issue asks of each experiment: (metric, comparison, threshold).
CRITERIA = {"pointmass": [("eval_success", ">=", 0.9)]}


def experiment_args(argv, description: str):
    """``--env``, ``--out`` and overrides of an experiment script, checked: exits with 2 on bad input."""
    parser = argparse.ArgumentParser(description=description)
    parser.add_argument("--env", default="pointmass")
    parser.add_argument("--out", default=str(RESULTS))
    parser.add_argument("overrides", nargs="*", help="section.field=value")
    args = parser.parse_args(argv)
    args.env = canonical(args.env)  # antpush is ant_push
    if args.env not in EXPERIMENTS:
        parser.exit(2, f"error: unknown ENV {args.env!r}; known: {', '.join(sorted(EXPERIMENTS))}\n")
    try:
        return args, C.validate(C.apply_overrides(EXPERIMENTS[args.env], args.overrides))
    except C.ConfigError as err:
        parser.exit(2, f"error: {err}\n")


def main(argv=None) -> int:
    # HIRO's scenes are a comparison of methods, not one run (experiments/hiro_comparison.py)
    probe = argparse.ArgumentParser(add_help=False)
    probe.add_argument("--env", default="pointmass")
    scene = canonical(probe.parse_known_args(argv)[0].env)
    if scene in hiro_comparison.HIRO_SCENES:
        return hiro_comparison.main(argv)
    if scene in TABLE1_SCENES:
        return table1.main(argv)
    args, config = experiment_args(argv, __doc__)
    config = C.Config(**{**config.__dict__, "run_name": f"reproduce-{args.env}-{time.strftime('%Y%m%d-%H%M%S')}"})
    summary = runner.run(config)
    summary.pop("final_state")
    checks = []
    for metric, op, threshold in CRITERIA.get(args.env, []):
        per_seed = summary["final"][metric]["per_seed"]
        mean = summary["final"][metric]["mean"]
        ok = mean >= threshold if op == ">=" else mean <= threshold
        checks.append({"metric": metric, "mean": mean, "min_over_seeds": min(per_seed), "op": op,
                       "threshold": threshold, "met": ok})
    summary["criteria"] = checks
    summary["config"] = C.to_dict(config)
    summary["commit"] = commit()
    out = pathlib.Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    (out / f"{args.env}.json").write_text(json.dumps(summary, indent=2) + "\n")
    run_dir = pathlib.Path(summary["run_dir"])
    for picture in ("learning_curve.png", "attention.png"):
        if (run_dir / picture).exists():
            shutil.copy(run_dir / picture, out / f"{args.env}_{picture}")
    (out / f"{args.env}.md").write_text(table(args.env, summary))
    print(table(args.env, summary))
    return 0 if all(c["met"] for c in checks) else 1


def table(env: str, summary: dict) -> str:
    lines = [
        f"# {env}: {summary['policy']} {summary.get('learner', 'sac').upper()}, {summary['seeds']} seeds in one "
        f"vmapped program",
        "",
        f"Card: {summary['device']}; jax {summary['versions']['jax']}, mujoco {summary['versions']['mujoco']}; "
        f"{summary['env_steps_per_seed']:,} env steps per seed; wall-clock {summary['wall_clock_s']:.0f} s "
        f"(compile included); {summary['eval_episodes_per_seed']} evaluation episodes per seed; commit "
        f"{summary.get('commit', '?')}.",
        "",
        "| metric | mean | std | min | max |",
        "|---|---|---|---|---|",
    ]
    for key, v in summary["final"].items():
        if key.startswith("eval_mean_") or key == "eval_invalid_action":
            continue
        lines.append(f"| {key} | {v['mean']:.3f} | {v['std']:.3f} | {v['min']:.3f} | {v['max']:.3f} |")
    for c in summary.get("criteria", []):
        lines.append("")
        lines.append(f"Criterion {c['metric']} {c['op']} {c['threshold']}: mean {c['mean']:.3f} "
                     f"(worst seed {c['min_over_seeds']:.3f}) -> {'met' if c['met'] else 'NOT met'}")
    return "\n".join(lines) + "\n"


if __name__ == "__main__":
    sys.exit(main())
