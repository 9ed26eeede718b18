"""Trains a scene's skills on their free-space tasks, checks their behaviour, ships them.

The skills of one family differ only in their tasks' parameters (a direction, a line,
reward weights), so they train in one vmapped program: ``train.seeds`` trials of each
skill side by side. For each skill the trial with the best behaviour in the run's last
evaluation is kept, then evaluated afresh (new episodes, a key the run never used) and
saved with its manifest. What each skill is for is measured by ``CHECKS``, the project's
thresholds:

* ant: mean velocity along its direction at least 1 m/s, net drift across it (sideways
  displacement over the episode per second) less than a third of that, and up for at least
  90% of its 20 s episodes on average (a fall ends one; a hop does not, see
  ``EVALUATION_PARAMS``);
* point mass: the same with 0.9 (its top speed is 1);
* half-cheetah run: mean forward speed at least 5 m/s; jump: the highest point its
  lowest point reaches above the floor, at least 0.25 m (a hurdle's top is 0.23 m); both
  not on its back for nine tenths of the steps;
* pusher: the puck ends within 0.1 of its line.

``results/skills.json`` (and a table beside it) keeps every skill's figures, checks, card
and training wall-clock.
"""

from __future__ import annotations

import dataclasses
import json
import math
import operator
import pathlib
import time

import jax
import numpy as np

from composer import config as C
from composer import runner
from composer import skills as skill_files
from composer.policies import flat_policy
from composer.sac import make_learner
from composer.training import over_trials
from envs_mjx import registry

FINAL_EPISODES = 256
# The checks count falls, not hops or tilts. The 150-torque ant's training ends an episode at
# a leap above 1 m (Gym's rule, which keeps SAC from learning to leap) and may end it at a
# tilt (min_upright), but no scene a composite works in ends there, so the evaluation lets
# the ant hop and lean and counts only falls.
EVALUATION_PARAMS = {"ant": {"max_height": math.inf, "min_upright": 0.0}}
OPS = {">=": operator.ge, "<": operator.lt, "<=": operator.le}


@dataclasses.dataclass(frozen=True)
class Check:
    """``figure op threshold``, or ``figure op threshold × relative_to`` for a relative one."""

    figure: str
    op: str
    threshold: float
    relative_to: str | None = None  # the threshold is this figure times ``threshold``
    meaning: str = ""

    def evaluate(self, figures: dict) -> dict:
        value = float(figures[self.figure])
        limit = self.threshold * (float(figures[self.relative_to]) if self.relative_to else 1.0)
        return {"figure": self.figure, "meaning": self.meaning, "value": value, "op": self.op, "threshold": limit,
                "passed": bool(OPS[self.op](value, limit))}


def _moving(top: float, upright: bool = False) -> tuple[Check, ...]:
    checks = (Check("eval_mean_velocity_along", ">=", top, meaning="mean velocity along the direction (m/s)"),
              # Drift is the net sideways displacement over the episode per second: a gait's
              # side-to-side sway (eval_mean_velocity_across, also recorded) is not drift.
              Check("eval_drift_across", "<", 1 / 3, "eval_mean_velocity_along",
                    meaning="net drift across the direction (m/s), under a third of the velocity along"))
    if not upright:
        return checks
    # A skill that moves fast and falls over is no use to a composite: it must stay up
    # (torso above 0.2 m, not upside down; a fall ends the episode) for 90% of its 20 s.
    return checks + (Check("eval_episode_fraction", ">=", 0.9, meaning="fraction of the episode before a fall"),)


# Flipped on its back a cheetah can still move fast, but it can neither jump nor be composed.
_UPRIGHT = Check("eval_mean_upright", ">=", 0.9, meaning="fraction of steps not on its back")
_PUSH = (Check("eval_distance", "<=", 0.1, meaning="final distance of the puck to its line"),)
CHECKS: dict[str, dict[str, tuple[Check, ...]]] = {
    "ant": {d: _moving(1.0, upright=True) for d in ("up", "down", "left", "right")},
    "ant_low_torque": {d: _moving(1.0, upright=True) for d in ("up", "down", "left", "right")},
    "pointmass": {d: _moving(0.9) for d in ("up", "down", "left", "right")},
    "halfcheetah": {
        "run": (Check("eval_mean_velocity_x", ">=", 5.0, meaning="mean forward speed (m/s)"), _UPRIGHT),
        "jump": (Check("eval_peak_clearance", ">=", 0.25,
                       meaning="highest height of the cheetah's lowest point above the floor (m)"), _UPRIGHT),
    },
    "pusher": {"down": _PUSH, "left": _PUSH},
}


def check(family: str, name: str, figures: dict) -> list[dict]:
    return [c.evaluate(figures) for c in CHECKS.get(family, {}).get(name, ())]


def _margin(c: dict) -> float:
    """How far a check's value clears its threshold, relative to it (negative: short of it)."""
    margin = (c["value"] - c["threshold"]) / max(abs(c["threshold"]), 1e-6)
    return margin if c["op"] == ">=" else -margin


def _score(checks: list[dict]) -> tuple:
    """Trials rank by checks passed, then by their worst check's relative margin: the trial
    nearest to passing what it fails, or surest to pass on fresh episodes (ranking by the
    first check, speed, kept the ant trial that fell most)."""
    if not checks:
        return (0, 0.0)
    return (sum(c["passed"] for c in checks), min(_margin(c) for c in checks))


def _tasks(family: str, names: list[str]):
    """The skill tasks, and how they group into programs: one group when they differ only in
    task parameters (``together``), else one group each."""
    tasks = {n: registry.make_skill_task(family, n) for n in names}
    base = tasks[names[0]]
    together = bool(base.task_param_names) and all(
        type(t) is type(base) and t.task_param_names == base.task_param_names for t in tasks.values())
    return tasks, [names] if together else [[n] for n in names], together


def _evaluation(family: str, name: str, figures: dict, episodes: int, **extra) -> dict:
    """A manifest's evaluation: the fresh figures, each check's verdict, and whether all passed."""
    checks = check(family, name, figures)
    return {**figures, "episodes": episodes, "checks": checks, "passed": all(c["passed"] for c in checks), **extra}


def evaluation_params(family: str, task) -> dict:
    """A skill task's parameters for its evaluation: its own, with the evaluation's end rules."""
    return {**task.task_params, **{k: np.float32(v) for k, v in EVALUATION_PARAMS.get(family, {}).items()}}


def evaluate_skills(family: str, skills: list, episodes: int = FINAL_EPISODES, seed: int = 12345) -> list[dict]:
    """Fresh deterministic episodes of each skill on its own task, all in one program (a name
    may come more than once: several trained versions of one skill)."""
    names = [s.name for s in skills]
    tasks, _, together = _tasks(family, list(dict.fromkeys(names)))
    groups = [list(range(len(skills)))] if together else [[i] for i in range(len(skills))]
    results: list[dict] = [{} for _ in skills]
    for group in groups:
        env = tasks[names[group[0]]]
        hidden = tuple(skills[group[0]].manifest["network"]["hidden"])
        learner = make_learner(flat_policy(env.action_size, hidden), env.observation_size, env.action_size,
                               C.SACConfig(hidden=hidden))
        config = C.TrainConfig(eval_episodes=episodes, num_envs=1, steps_per_epoch=1, buffer_size=256)
        trials = over_trials(env, learner, config, batch_size=1)
        template = learner.init(jax.random.key(0))
        states = jax.tree.map(lambda *x: np.stack(x), *[template._replace(policy_params=skills[i].params)
                                                         for i in group])
        params = jax.tree.map(lambda *x: np.stack(x), *[evaluation_params(family, tasks[names[i]])
                                                         for i in group]) if together else {}
        keys = jax.random.split(jax.random.key(seed), len(group))
        figures = jax.device_get(jax.jit(trials.evaluate)(states, keys, params))
        for k, i in enumerate(group):
            results[i] = {name: float(np.asarray(v)[k]) for name, v in figures.items()}
    return results


def train_skills(scene: str, config: C.Config, names=None, out_dir=None, overwrite: bool = False, log=print,
                 time_limit_s: float | None = None, results: str | pathlib.Path | None = "results") -> list:
    """Trains each named skill (default: all of the scene's) with flat SAC and saves it.

    Files go to ``out_dir/<family>/`` (default: the package's shipped folder); the
    figures go to ``<results>/skills.json`` (None: nowhere).
    """
    family = registry.skill_family(scene)
    names = list(names or registry.skill_names(family))
    tasks, groups, together = _tasks(family, names)
    directory = skill_files.skill_directory(family, out_dir)
    saved, report = [], []
    for group in groups:
        stamp = time.strftime("%Y%m%d-%H%M%S")
        label = "_".join(group)
        cfg = dataclasses.replace(config, env=family, policy="flat", run_name=f"skills-{family}-{label}-{stamp}")
        log(f"training skills {family}: {', '.join(group)}; {cfg.train.seeds} trials each, in one program")
        tic = time.time()
        summary = runner.run(cfg, scene=tasks[group[0]], overwrite=overwrite, log=log, time_limit_s=time_limit_s,
                             tasks={n: tasks[n].task_params for n in group} if together else None)
        wall = time.time() - tic
        per_trial = {k: v["per_seed"] for k, v in summary["final"].items()}
        seeds = cfg.train.seeds
        chosen = []
        for i, name in enumerate(group):
            candidates = range(i * seeds, (i + 1) * seeds)
            scores = [_score(check(family, name, {k: v[j] for k, v in per_trial.items()})) for j in candidates]
            best = candidates[int(max(range(seeds), key=lambda j: scores[j]))]
            params = jax.tree.map(lambda x: np.asarray(x[best]), summary["final_state"].learner.policy_params)
            chosen.append((name, best, params))
        kept = [skill_files.Skill({"name": n, "network": {"hidden": list(cfg.sac.hidden)}}, p)
                for n, _, p in chosen]
        fresh = evaluate_skills(family, kept)
        for (name, best, params), figures in zip(chosen, fresh):
            task = tasks[name]
            evaluation = _evaluation(family, name, figures, FINAL_EPISODES)
            manifest = skill_files.make_manifest(
                name=name, scene=family, task=task.name, observation_size=task.observation_size,
                action_size=task.action_size, hidden=cfg.sac.hidden,
                training={"algorithm": "sac", "env_steps": summary["env_steps_per_seed"], "seed": cfg.train.seed,
                          "trial": summary["trials"][best], "trained_with": group, "wall_clock_s": wall,
                          "device": summary["device"], "run_dir": pathlib.Path(summary["run_dir"]).name,
                          "stopped_by_time_limit": summary["stopped_by_time_limit"],
                          "last_training_evaluation": {k: v[best] for k, v in per_trial.items()},
                          "config": json.loads(C.dumps(cfg))},
                evaluation=evaluation,
            )
            path = skill_files.save(skill_files.Skill(manifest, params), directory)
            verdict = ", ".join(f"{c['figure']}={c['value']:.3f} {c['op']} {c['threshold']:.3f}: "
                                f"{'ok' if c['passed'] else 'NOT met'}" for c in evaluation["checks"])
            log(f"saved {path}: {verdict}")
            saved.append(path)
            report.append(manifest)
    if results is not None:
        write_results(report, pathlib.Path(results))
    return saved


def record_shipped(family: str, results: str | pathlib.Path = "results", episodes: int = FINAL_EPISODES,
                   root=None) -> list:
    """Evaluates the skills of ``family`` (default: the shipped ones) afresh, without training, and
    records the figures in their manifests and in ``<results>/skills.json``."""
    skills = [skill_files.load(family, n, root) for n in registry.skill_names(family)]
    report = []
    for skill, figures in zip(skills, evaluate_skills(family, skills, episodes)):
        manifest = dict(skill.manifest)
        manifest["evaluation"] = _evaluation(family, skill.name, figures, episodes, evaluated_on=runner.device_name())
        skill_files.save(skill_files.Skill(manifest, skill.params), skill_files.skill_directory(family, root))
        report.append(manifest)
    write_results(report, pathlib.Path(results))
    return report


def write_results(manifests: list[dict], folder: pathlib.Path) -> None:
    """Merges these skills into ``skills.json`` (one entry per family/name) and rewrites the table."""
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / "skills.json"
    data = json.loads(path.read_text()) if path.exists() else {"skills": {}}
    for m in manifests:
        data["skills"][f"{m['scene']}/{m['name']}"] = {
            "task": m["task"], "device": m["training"].get("device"), "versions": m["versions"],
            "training": {k: m["training"].get(k) for k in ("algorithm", "env_steps", "seed", "trial", "trained_with",
                                                           "wall_clock_s", "device", "stopped_by_time_limit")},
            "evaluation": m["evaluation"],
        }
    skill_files.write_atomic(path, (json.dumps(data, indent=1) + "\n").encode())
    lines = ["# Skills: what each one does, measured afresh on deterministic episodes", "",
             "Checks and thresholds: `composer/skill_training.py` (CHECKS). Wall-clock: the whole vmapped program "
             "that trained the skill and its siblings, compile included.", "",
             "| skill | check | value | threshold | met | env steps | trained on | wall-clock |",
             "|---|---|---|---|---|---|---|---|"]
    for key, entry in sorted(data["skills"].items()):
        t = entry["training"]
        checks = entry["evaluation"].get("checks") or [{"meaning": "(no check)", "value": float("nan"), "op": "",
                                                       "threshold": float("nan"), "passed": False}]
        for c in checks:
            lines.append(f"| {key} | {c['meaning'] or c['figure']} | {c['value']:.3f} | {c['op']} {c['threshold']:.3f} "
                         f"| {'yes' if c['passed'] else 'NO'} | {t.get('env_steps') or 0:,} | {t.get('device')} | "
                         f"{t.get('wall_clock_s') or 0:.0f} s |")
    skill_files.write_atomic(folder / "skills.md", ("\n".join(lines) + "\n").encode())
