"""The paper's HIRO comparison (its Fig. 4) on one of HIRO's scenes: composite HIRO against
the standard HIRO variants, each over the same seeds, budget and evaluation.

Methods, on Ant Maze / Push / Fall (the experiment's config, ``experiments.configs``, is the
composite's; the others change only what the method changes):

* composite HIRO on the paper's 150-torque ant: the low level is the composite over the
  frozen ant skills (the paper's Algorithm 2);
* HIRO on the 150-torque ant: a flat TD3 low level;
* HIRO on the low-torque ant (HIRO's own, gear 30, 0.1 s per action): flat, and the high
  level still acts every ``hiro.high_level_seconds`` (10 of its steps);
* the same, pretrained: given as many extra env steps as the composite's skills took to
  train (the paper's Appendix C.1: the four ant skills' total, about 1M; its Fig. 4 caption
  says 4M). HIRO has no other task to pretrain on, so this is the low-torque run trained on
  for those extra steps: one run gives both rows (the low-torque row at the budget, the
  pretrained one at budget + extra), and the pretrained curve is drawn shifted left by the
  extra steps.

On the point-mass maze (the CPU stand-in) the methods are composite and flat HIRO, and flat
HIRO pretrained by the point-mass skills' steps.

Each method trains in its own run folder, ``runs/hiro-<scene>-<method>-<config hash>``; a
method whose folder is complete is read, not retrained, and an incomplete one is resumed, so
the comparison spans several sittings (``--time-limit``: stop after the epoch that ends past
it, and run the same command again to go on). The results are rewritten after every method:
``results/hiro_<scene>.json``, ``.md`` and ``_curves.png`` (success and normalized final
distance against env steps, mean and spread over seeds).

    python -m experiments.hiro_comparison --env antpush [--time-limit 540] [section.field=value ...]
"""

from __future__ import annotations

import argparse
import dataclasses
import hashlib
import json
import math
import pathlib
import sys
import time

import numpy as np

from composer import config as C
from composer import runner
from envs_mjx import registry
from experiments.configs import EXPERIMENTS, SKILLS

RESULTS = pathlib.Path(__file__).resolve().parent.parent / "results"
RUNS = pathlib.Path("runs")
SHOWN = ("eval_success", "eval_normalized_distance")
HIRO_SCENES = ("ant_maze", "ant_push", "ant_fall", "pointmass_maze")


@dataclasses.dataclass(frozen=True)
class Method:
    label: str
    slug: str
    overrides: tuple[str, ...]
    # extra env steps per seed beyond the budget, reported as a second row (the pretrained one)
    pretrained_label: str | None = None


def methods(scene: str) -> list[Method]:
    if scene == "pointmass_maze":
        return [Method("composite HIRO", "composite", ()),
                Method("HIRO (flat low level)", "flat", ("policy=flat",),
                       pretrained_label="HIRO (flat), pretrained")]
    return [Method("composite HIRO, 150-torque ant", "composite", ()),
            Method("HIRO, 150-torque ant", "flat", ("policy=flat",)),
            Method("HIRO, low-torque ant", "flat-low-torque", ("policy=flat", f"env={scene}_low_torque"),
                   pretrained_label="HIRO, low-torque ant, pretrained")]


def skill_training_steps(scene: str) -> int:
    """Env steps (per seed) that the composite's skills took to train: every skill of the
    scene's family, each ``epochs * steps_per_epoch`` of its family's skills config."""
    family = registry.skill_family(scene)
    train = SKILLS[family].train
    return len(registry.skill_names(family)) * train.epochs * train.steps_per_epoch


def _config_hash(config: C.Config) -> str:
    described = C.to_dict(dataclasses.replace(config, run_name=None,
                                              train=dataclasses.replace(config.train, epochs=0)))
    return hashlib.sha256(json.dumps(described, sort_keys=True).encode()).hexdigest()[:8]


def _history(run_dir: pathlib.Path) -> list[dict]:
    path = run_dir / "log.jsonl"
    return [json.loads(line) for line in path.read_text().splitlines() if line.strip()] if path.exists() else []


def train_method(config: C.Config, run_dir: pathlib.Path, epochs: int, time_limit_s: float | None, log=print) -> bool:
    """Trains (or resumes) ``run_dir`` up to ``epochs``; True when it got there."""
    done = len(_history(run_dir))
    if done >= epochs:
        return True
    if (run_dir / "config.json").exists():
        log(f"{run_dir}: resuming at epoch {done} of {epochs}")
        summary = runner.run(None, resume=str(run_dir), overrides=(f"train.epochs={epochs}",), progress=False,
                             time_limit_s=time_limit_s)
    else:
        log(f"{run_dir}: starting, {epochs} epochs")
        config = dataclasses.replace(config, runs_dir=str(run_dir.parent), run_name=run_dir.name,
                                     train=dataclasses.replace(config.train, epochs=epochs))
        summary = runner.run(config, progress=False, time_limit_s=time_limit_s)
    return not summary["stopped_by_time_limit"]


def rows_of(method: Method, history: list[dict], budget_epochs: int, extra_epochs: int) -> list[dict]:
    rows = []
    for label, epoch in ((method.label, budget_epochs),
                         (method.pretrained_label, budget_epochs + extra_epochs)):
        if label is None:
            continue
        if len(history) >= epoch:
            record = history[epoch - 1]
            rows.append({"method": label, "env_steps_per_seed": record["env_steps"],
                         "training_s": float(sum(h["seconds"] for h in history[:epoch])),
                         "final": {k: v for k, v in runner.seed_figures(record).items() if k in SHOWN},
                         "complete": True})
        else:
            rows.append({"method": label, "complete": False, "epochs_done": len(history), "epochs": epoch})
    return rows


def curves(runs: list[tuple[Method, list[dict], int]], extra_steps: int, path: pathlib.Path, title: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, len(SHOWN), figsize=(6 * len(SHOWN), 4), squeeze=False)
    color = 0
    for method, history, budget_epochs in runs:
        if not history:
            continue
        series = [(method.label, history[:budget_epochs], 0)]
        if method.pretrained_label and len(history) > budget_epochs:
            series.append((method.pretrained_label, history, extra_steps))
        for label, part, shift in series:
            steps = np.array([h["env_steps"] for h in part]) - shift
            for ax, key in zip(axes[0], SHOWN):
                values = np.array([h[key] for h in part])  # (epochs, seeds)
                mean, std = values.mean(axis=1), values.std(axis=1)
                ax.plot(steps, mean, color=f"C{color}", label=f"{label} ({values.shape[1]} seeds)")
                ax.fill_between(steps, mean - std, mean + std, color=f"C{color}", alpha=0.2)
            color += 1
    for ax, key in zip(axes[0], SHOWN):
        ax.set_xlabel("env steps per seed (pretrained: less its extra steps)")
        ax.set_ylabel(key)
        ax.grid(alpha=0.3)
        if ax.get_legend_handles_labels()[0]:
            ax.legend(fontsize=8)
    fig.suptitle(f"{title}: mean ± std over seeds")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def table(result: dict) -> str:
    lines = [f"# {result['env']}: composite HIRO against standard HIRO", "",
             f"Card: {result['device']}; jax {result['versions']['jax']}, mujoco {result['versions']['mujoco']}; "
             f"{result['seeds']} seed(s) per method in one vmapped program, {result['eval_episodes_per_seed']} "
             f"evaluation episodes per seed at the test goal; budget {result['budget_env_steps']:,} env steps per "
             f"seed after the warm-up; pretrained rows {result['pretrain_env_steps']:,} more "
             f"({result['pretrain_source']}). "
             f"Commit {result['commit']}. Training s: the epochs' own seconds (the first epoch's include its "
             f"compile; evaluation not included).", "",
             "| method | success | normalized final distance | env steps per seed | training s |",
             "|---|---|---|---|---|"]
    for r in result["rows"]:
        if not r["complete"]:
            lines.append(f"| {r['method']} | not yet run ({r['epochs_done']} of {r['epochs']} epochs) | | | |")
            continue
        cell = lambda k: f"{r['final'][k]['mean']:.3f} ± {r['final'][k]['std']:.3f}" if k in r["final"] else "—"  # noqa: E731
        lines.append(f"| {r['method']} | {cell('eval_success')} | {cell('eval_normalized_distance')} | "
                     f"{r['env_steps_per_seed']:,} | {r['training_s']:.0f} |")
    return "\n".join(lines) + "\n"


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--env", default="ant_push")
    parser.add_argument("--out", default=str(RESULTS))
    parser.add_argument("--runs", default=str(RUNS), help="where the methods' run folders live")
    parser.add_argument("--time-limit", type=float, default=None, metavar="SECONDS",
                        help="stop after the epoch that ends past this many seconds; run again to go on")
    parser.add_argument("--methods", default=None,
                        help="comma-separated slugs of the methods to run (default: all of the scene's)")
    parser.add_argument("--pretrain-steps", type=int, default=None,
                        help="extra env steps per seed of the pretrained row (default: the skills' training steps)")
    parser.add_argument("overrides", nargs="*", help="section.field=value, for every method")
    args = parser.parse_args(argv)
    scene = registry.canonical(args.env)
    if scene not in HIRO_SCENES:
        parser.exit(2, f"error: {args.env!r} is not one of HIRO's scenes; known: {', '.join(HIRO_SCENES)} "
                       f"(and antmaze, antpush, antfall)\n")
    chosen = methods(scene)
    if args.methods is not None:
        slugs = [m.slug for m in chosen]
        unknown = [s for s in args.methods.split(",") if s not in slugs]
        if unknown:
            parser.exit(2, f"error: unknown method(s) {', '.join(unknown)} for {scene}; known: {', '.join(slugs)}\n")
        chosen = [m for m in chosen if m.slug in args.methods.split(",")]
    if args.pretrain_steps is not None and args.pretrain_steps < 0:
        parser.exit(2, f"error: --pretrain-steps must be at least 0, got {args.pretrain_steps}\n")
    try:
        base = C.apply_overrides(EXPERIMENTS[scene], args.overrides)
        configs = [C.validate(C.apply_overrides(base, list(m.overrides))) for m in chosen]
    except C.ConfigError as err:
        parser.exit(2, f"error: {err}\n")
    budget_epochs = base.train.epochs
    steps_per_epoch = base.train.steps_per_epoch
    pretrain_steps = skill_training_steps(scene) if args.pretrain_steps is None else args.pretrain_steps
    extra_epochs = math.ceil(pretrain_steps / steps_per_epoch)
    started = time.time()
    import subprocess

    commit = subprocess.run(["git", "rev-parse", "--short", "HEAD"], capture_output=True, text=True).stdout.strip()
    out = pathlib.Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    finished, trained_any = True, False
    runs = []
    for method, config in zip(chosen, configs):
        run_dir = pathlib.Path(args.runs) / f"hiro-{scene}-{method.slug}-{_config_hash(config)}"
        epochs = budget_epochs + (extra_epochs if method.pretrained_label else 0)
        left = None if args.time_limit is None else max(args.time_limit - (time.time() - started), 0.0)
        # as the runner's limit: a sitting trains at least one epoch, then stops past the limit
        if finished and (left is None or left > 0 or not trained_any):
            trained_any |= len(_history(run_dir)) < epochs
            finished = train_method(config, run_dir, epochs, left)
        else:
            finished = False
        runs.append((method, _history(run_dir), budget_epochs))
        rows = [row for m, history, b in runs for row in rows_of(m, history, b, extra_epochs)]
        result = {"env": scene, "device": runner.device_name(), "versions": runner._versions(), "commit": commit or "?",
                  "seeds": base.train.seeds, "eval_episodes_per_seed": base.train.eval_episodes,
                  "budget_env_steps": budget_epochs * steps_per_epoch,
                  "pretrain_env_steps": extra_epochs * steps_per_epoch,
                  "pretrain_source": "the skills' training steps" if args.pretrain_steps is None else "--pretrain-steps",
                  "overrides": args.overrides,
                  "config": C.to_dict(base), "rows": rows}
        (out / f"hiro_{scene}.json").write_text(json.dumps(result, indent=2) + "\n")
        (out / f"hiro_{scene}.md").write_text(table(result))
        curves(runs, extra_epochs * steps_per_epoch, out / f"hiro_{scene}_curves.png", scene)
    print(table(result))
    if not finished:
        print("stopped by the time limit: run the same command again to go on")
    return 0


if __name__ == "__main__":
    sys.exit(main())
