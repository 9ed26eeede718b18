"""The on-policy learners (TRPO, ``composer.trpo``; PPO, ``composer.ppo``) as methods of the
paper's comparisons: every seed of a config trained side by side in one vmapped program,
evaluated after each epoch's worth of env steps by the evaluation every other method uses
(``composer.training.make_evaluation``).

The run folder holds ``config.json``, ``log.jsonl`` (one record per epoch, each figure a
per-seed list, as ``composer.runner`` writes) and an orbax checkpoint of the whole state after
the latest epoch (``composer.checkpoint``; small: networks and a few envs per seed), written
before the epoch's record, so a sitting stopped by its time limit or killed goes on from
its last epoch.
"""

from __future__ import annotations

import dataclasses
import json
import math
import pathlib
import time

import jax
import numpy as np

from composer import config as C
from composer import ppo as ppo_learner
from composer import runlog, runner, time_limit
from composer import trpo as trpo_learner
from composer.checkpoint import Checkpointer

# per learner: its package, its name in logs, and the last iteration's figures each epoch's
# record keeps (as "<name>_<figure>", one per seed)
LEARNERS = {
    "trpo": (trpo_learner, "TRPO", ("kl", "accepted", "entropy", "value_loss")),
    "ppo": (ppo_learner, "PPO", ("approx_kl", "clip_fraction", "entropy", "value_loss")),
}


def with_evaluation(config: C.Config, settings):
    """A learner's ``settings`` with the comparison's evaluation (episodes, episode limit)."""
    return dataclasses.replace(settings, eval_episodes=config.train.eval_episodes,
                               episode_length=config.train.episode_length)


def train_trpo(config: C.Config, trpo, run_dir: pathlib.Path, epochs: int, time_limit_s: float | None,
               log=print) -> bool:
    return train_onpolicy("trpo", config, trpo, run_dir, epochs, time_limit_s, log)


def train_ppo(config: C.Config, ppo, run_dir: pathlib.Path, epochs: int, time_limit_s: float | None,
              log=print) -> bool:
    return train_onpolicy("ppo", config, ppo, run_dir, epochs, time_limit_s, log)


def train_onpolicy(learner: str, config: C.Config, settings, run_dir: pathlib.Path, epochs: int,
                   time_limit_s: float | None, log=print) -> bool:
    """Trains ``config.train.seeds`` seeds of ``learner`` (a key of LEARNERS) with ``settings``
    (its config) on ``config.env`` for ``epochs`` epochs of ``ceil(steps_per_epoch / steps per
    iteration)`` iterations each; True when done (a ``comparison.Method.train``). A sitting
    trains at least one epoch, then stops before an epoch that would end past
    ``time_limit_s`` (``composer.time_limit``)."""
    package, name, diagnostics = LEARNERS[learner]
    settings = with_evaluation(config, settings)
    env, eval_env = runner.make_scenes(config)
    trainer = package.make_train(env, settings, eval_env)
    iterations = max(1, math.ceil(config.train.steps_per_epoch / trainer.steps_per_iteration))
    keys = jax.random.split(jax.random.key(config.train.seed), config.train.seeds)
    init = jax.jit(jax.vmap(trainer.init))

    def one_epoch(state):
        return jax.lax.scan(lambda s, _: trainer.iteration(s), state, None, length=iterations)

    epoch_fn = jax.jit(jax.vmap(one_epoch))
    evaluate = jax.jit(jax.vmap(trainer.evaluate))

    run_dir.mkdir(parents=True, exist_ok=True)
    records, cut = runlog.read(run_dir / "log.jsonl")
    done = len(records)
    if done >= epochs:
        return True
    checkpoints = Checkpointer(run_dir / "checkpoints", max_to_keep=1)
    described = {"config": C.to_dict(config), learner: dataclasses.asdict(settings),
                 "iterations_per_epoch": iterations}
    if cut:  # a line cut short by a kill goes before anything is appended
        runlog.rewrite(run_dir / "log.jsonl", records)
    if done:
        template = jax.eval_shape(init, keys)
        state, meta, step = checkpoints.restore_newest(template, log=log)
        if step == done + 1:  # killed between the checkpoint and its record: the record is in the checkpoint
            runlog.append(run_dir / "log.jsonl", meta["record"])
            done = step
        elif step != done:
            raise RuntimeError(f"{run_dir}: its log has {done} epochs but its checkpoint is of epoch {step}")
        log(f"{run_dir}: {name} resuming at epoch {done} of {epochs}")
        if done >= epochs:
            checkpoints.close()
            return True
    else:
        (run_dir / "config.json").write_text(json.dumps(described, indent=2) + "\n")
        state = init(keys)
        log(f"{run_dir}: {name}, {config.train.seeds} seeds, {epochs} epochs of {iterations} iterations "
            f"({trainer.steps_per_iteration:,} env steps each)")
    epoch_seconds = time_limit.logged_seconds(records)  # earlier sittings'; this one's as they end
    started = time.time()
    for epoch in range(done, epochs):
        t0 = time.time()
        state, metrics = epoch_fn(state)
        figures = evaluate(state, jax.vmap(lambda k: jax.random.fold_in(k, epoch))(keys))
        # jax dispatches asynchronously: wait for the epoch and its evaluation, else the seconds
        # are the dispatch's (about 0 on the CPU) and the work is billed to the checkpoint's save
        jax.block_until_ready((state, figures))
        seconds = time.time() - t0
        last = jax.device_get({k: v[:, -1] for k, v in metrics.items() if k in diagnostics})
        record = {"epoch": epoch + 1, "env_steps": int(np.asarray(state.env_steps)[0]), "seconds": seconds,
                  **{k: np.asarray(v).tolist() for k, v in jax.device_get(figures).items()},
                  **{f"{learner}_{k}": np.asarray(v).tolist() for k, v in last.items()}}
        checkpoints.save(epoch + 1, state, {"epoch": epoch + 1, "record": record})
        runlog.append(run_dir / "log.jsonl", record)
        epoch_seconds.append(time.time() - t0)
        if epoch + 1 < epochs and not time_limit.next_fits(time_limit_s, time.time() - started, epoch_seconds):
            checkpoints.close()
            return False
    checkpoints.close()
    return True
