"""A sweep over a skill task's reward weights, every setting in one vmapped program.

A skill task's task parameters include its reward's weights and end rules (for the ant:
``survive_reward``, ``control_cost``, ``drift_cost``, ``velocity_cap``, ``tilt_cost``,
``max_height`` and ``min_upright`` beside the direction), so a grid of settings trains side
by side like a family's skills do. Each setting is judged by the skill's own checks
(``composer.skill_training.CHECKS``) on a fresh deterministic evaluation of its trained
policy, and the learning curve of each is kept.

    python -m experiments.skill_sweep --env ant --skill up \\
        --grid survive_reward=0.25,1 control_cost=0.01,0.5 train.epochs=30

Config overrides (section.field=value) may come before or after the --grid words.

Writes ``<out>/<env>_<skill>_sweep.{json,md}``.
"""

from __future__ import annotations

import argparse
import dataclasses
import itertools
import json
import pathlib
import sys
import time

import jax
import numpy as np

from composer import config as C
from composer import runlog, runner, skill_training
from composer import skills as skill_files
from envs_mjx import registry

RESULTS = pathlib.Path(__file__).resolve().parent.parent / "results"


def split_overrides(words: list[str]) -> tuple[list[str], list[str]]:
    """(grid words, config overrides): argparse hands every word after --grid to it, so a
    config override written there (a dotted name, section.field=value) is taken back out."""
    dotted = ["." in w.partition("=")[0] for w in words]
    return [w for w, d in zip(words, dotted) if not d], [w for w, d in zip(words, dotted) if d]


def parse_grid(words: list[str], task) -> dict[str, list[float]]:
    grid = {}
    for word in words:
        name, _, values = word.partition("=")
        if name not in task.task_param_names or name == "direction":
            raise SystemExit(f"error: --grid {word!r}: {task.name} sweeps {[n for n in task.task_param_names]}"
                             " (not direction)")
        try:
            grid[name] = [float(v) for v in values.split(",")]
        except ValueError:
            raise SystemExit(f"error: --grid {word!r}: values must be comma-separated numbers") from None
    if not grid:
        raise SystemExit("error: --grid needs at least one name=v1,v2 word")
    return grid


def settings(grid: dict[str, list[float]]) -> list[dict[str, float]]:
    names = list(grid)
    return [dict(zip(names, values)) for values in itertools.product(*(grid[n] for n in names))]


def label(setting: dict[str, float]) -> str:
    return ",".join(f"{k}={v:g}" for k, v in setting.items())


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--env", default="ant", help="a skill family")
    parser.add_argument("--skill", default="up")
    parser.add_argument("--grid", nargs="+", required=True, help="name=v1,v2 ... (task parameters)")
    parser.add_argument("--time-limit", type=float)
    parser.add_argument("--out", default=str(RESULTS))
    parser.add_argument("overrides", nargs="*", help="section.field=value, over the family's skill config "
                        "(before or after the --grid words)")
    args = parser.parse_args(argv)
    from experiments import configs

    family = registry.skill_family(args.env)
    task = registry.make_skill_task(family, args.skill)
    grid_words, late_overrides = split_overrides(args.grid)
    grid = parse_grid(grid_words, task)
    chosen = settings(grid)
    base = configs.SKILLS.get(family, C.Config(env=family, policy="flat"))
    try:
        config = C.validate(C.apply_overrides(dataclasses.replace(base, env=family, policy="flat"),
                                                args.overrides + late_overrides))
    except C.ConfigError as err:
        parser.exit(2, f"error: {err}\n")
    config = dataclasses.replace(config, run_name=f"sweep-{family}-{args.skill}-{time.strftime('%Y%m%d-%H%M%S')}")
    tasks = {label(s): {**task.task_params, **{k: np.float32(v) for k, v in s.items()}} for s in chosen}
    tic = time.time()
    summary = runner.run(config, scene=task, tasks=tasks, time_limit_s=args.time_limit, progress=False)
    wall = time.time() - tic
    seeds = config.train.seeds
    per_trial = {k: v["per_seed"] for k, v in summary["final"].items()}
    policies = summary["final_state"].learner.policy_params
    kept = [skill_files.Skill({"name": args.skill, "network": {"hidden": list(config.sac.hidden)}},
                              jax.tree.map(lambda x, j=j: np.asarray(x[j]), policies))
            for j in range(len(summary["trials"]))]
    # Every trial is evaluated afresh on the skill's own task with its default parameters, all
    # in one program, on the same episodes, with the evaluation's end rule (a fall, not a hop:
    # skill_training.EVALUATION_PARAMS), so the figures do not depend on the swept weights.
    fresh = skill_training.evaluate_skills(family, kept)
    rows = []
    for i, (name, params) in enumerate(tasks.items()):
        trials = [{"trial": summary["trials"][j], "last_training_evaluation": {k: v[j] for k, v in per_trial.items()},
                   "fresh": fresh[j], "checks": skill_training.check(family, args.skill, fresh[j])}
                  for j in range(i * seeds, (i + 1) * seeds)]
        rows.append({"setting": name, "params": {k: np.asarray(v).tolist() for k, v in params.items()},
                     "trials": trials})
        print(name, [[f"{c['figure']}={c['value']:.3f}" for c in t["checks"]] for t in trials], flush=True)
    result = {"env": family, "skill": args.skill, "grid": grid, "device": summary["device"],
              "versions": summary["versions"], "env_steps_per_trial": summary["env_steps_per_seed"],
              "seeds": seeds, "wall_clock_s": wall, "stopped_by_time_limit": summary["stopped_by_time_limit"],
              "config": json.loads(C.dumps(config)), "run_dir": summary["run_dir"], "rows": rows,
              "history": [{"env_steps": h["env_steps"], **{k: h[k] for k in h if k.startswith("eval_mean_velocity")
                                                           or k in ("eval_drift_across", "eval_episode_length",
                                                                    "eval_episode_fraction")}}
                          for h in _history(summary["run_dir"])]}
    out = pathlib.Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    stem = out / f"{family}_{args.skill}_sweep"
    skill_files.write_atomic(stem.with_suffix(".json"), (json.dumps(result, indent=1) + "\n").encode())
    skill_files.write_atomic(stem.with_suffix(".md"), table(result).encode())
    print(table(result))
    return 0


def _history(run_dir: str) -> list[dict]:
    return runlog.read(pathlib.Path(run_dir) / "log.jsonl")[0]


def table(result: dict) -> str:
    lines = [f"# Sweep of {result['env']}/{result['skill']}'s reward weights, one vmapped program",
             "", (f"{result['device']}; {result['env_steps_per_trial']:,} env steps per trial, {result['seeds']} "
                  f"seed(s) per setting, {result['wall_clock_s']:.0f} s in all. Figures: a fresh deterministic "
                  "evaluation (256 episodes) on the skill's own task, and its checks."), "",
             "| setting | trial | " + " | ".join(c["figure"] for c in result["rows"][0]["trials"][0]["checks"])
             + " | checks met |", "|---|---|" + "---|" * (len(result["rows"][0]["trials"][0]["checks"]) + 1)]
    for row in result["rows"]:
        for t in row["trials"]:
            lines.append(f"| {row['setting']} | {t['trial']} | "
                         + " | ".join(f"{c['value']:.3f}" for c in t["checks"])
                         + f" | {sum(c['passed'] for c in t['checks'])} of {len(t['checks'])} |")
    return "\n".join(lines) + "\n"


if __name__ == "__main__":
    sys.exit(main())
