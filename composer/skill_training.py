"""Trains a scene's skills on their free-space tasks and saves them as skill files."""

from __future__ import annotations

import dataclasses
import pathlib
import time

import jax
import numpy as np

from composer import config as C
from composer import runner
from composer import skills as skill_files
from envs_mjx import registry


def train_skills(scene: str, config: C.Config, names=None, out_dir=None, overwrite: bool = False, log=print) -> list:
    """Trains each named skill (default: all of the scene's) with flat SAC and saves it.

    Each skill trains ``config.train.seeds`` trials side by side and keeps the one with
    the best evaluation return. Files go to ``out_dir/<scene>/`` (default: the package's
    shipped folder).
    """
    names = list(names or registry.skill_names(scene))
    directory = skill_files.skill_directory(scene, out_dir)
    saved = []
    for name in names:
        task = registry.make_skill_task(scene, name)
        cfg = dataclasses.replace(config, env=scene, policy="flat",
                                  run_name=f"skill-{scene}-{name}-{time.strftime('%Y%m%d-%H%M%S')}")
        log(f"training skill {scene}/{name} on {task.name}")
        tic = time.time()
        summary = runner.run(cfg, scene=task, overwrite=overwrite, log=log)
        wall = time.time() - tic
        returns = np.asarray(summary["final"]["eval_return"]["per_seed"])
        best = int(np.argmax(returns))
        params = jax.tree.map(lambda x: np.asarray(x[best]), summary["final_state"].learner.policy_params)
        evaluation = {k: v["per_seed"][best] for k, v in summary["final"].items()}
        manifest = skill_files.make_manifest(
            name=name, scene=scene, task=task.name, observation_size=task.observation_size,
            action_size=task.action_size, hidden=cfg.sac.hidden,
            training={"algorithm": "sac", "env_steps": summary["env_steps_per_seed"], "seed": cfg.train.seed,
                      "trial": best, "wall_clock_s": wall, "device": summary["device"],
                      "run_dir": str(pathlib.Path(summary["run_dir"]).name)},
            evaluation=evaluation,
        )
        path = skill_files.save(skill_files.Skill(manifest, params), directory)
        log(f"saved {path}: " + ", ".join(f"{k}={v:.3f}" for k, v in evaluation.items() if isinstance(v, float)))
        saved.append(path)
    return saved
