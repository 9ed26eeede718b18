"""TRPO (``composer.trpo``) as a method of the paper's comparisons: every seed of a config
trained side by side in one vmapped program, evaluated after each epoch's worth of env
steps by the evaluation every other method uses (``composer.training.make_evaluation``).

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
from composer import runlog, runner, time_limit
from composer.checkpoint import Checkpointer
from composer.trpo import TRPOConfig, make_train


def trpo_config(config: C.Config, trpo: TRPOConfig) -> TRPOConfig:
    """``trpo`` with the comparison's evaluation (episodes, episode limit)."""
    return dataclasses.replace(trpo, eval_episodes=config.train.eval_episodes,
                               episode_length=config.train.episode_length)


def train_trpo(config: C.Config, trpo: TRPOConfig, run_dir: pathlib.Path, epochs: int,
               time_limit_s: float | None, log=print) -> bool:
    """Trains ``config.train.seeds`` seeds of TRPO on ``config.env`` for ``epochs`` epochs of
    ``ceil(steps_per_epoch / steps per iteration)`` iterations each; True when done (a
    ``comparison.Method.train``). A sitting trains at least one epoch, then stops before an
    epoch that would end past ``time_limit_s`` (``composer.time_limit``)."""
    trpo = trpo_config(config, trpo)
    env, eval_env = runner.make_scenes(config)
    trainer = make_train(env, trpo, eval_env)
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
    described = {"config": C.to_dict(config), "trpo": dataclasses.asdict(trpo), "iterations_per_epoch": iterations}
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
        log(f"{run_dir}: TRPO resuming at epoch {done} of {epochs}")
        if done >= epochs:
            checkpoints.close()
            return True
    else:
        (run_dir / "config.json").write_text(json.dumps(described, indent=2) + "\n")
        state = init(keys)
        log(f"{run_dir}: TRPO, {config.train.seeds} seeds, {epochs} epochs of {iterations} iterations "
            f"({trainer.steps_per_iteration:,} env steps each)")
    epoch_seconds = time_limit.logged_seconds(records)  # earlier sittings'; this one's as they end
    started = time.time()
    for epoch in range(done, epochs):
        t0 = time.time()
        state, metrics = epoch_fn(state)
        figures = evaluate(state, jax.vmap(lambda k: jax.random.fold_in(k, epoch))(keys))
        seconds = time.time() - t0
        last = jax.device_get({k: v[:, -1] for k, v in metrics.items() if not k.startswith("eval_")})
        record = {"epoch": epoch + 1, "env_steps": int(np.asarray(state.env_steps)[0]), "seconds": seconds,
                  **{k: np.asarray(v).tolist() for k, v in jax.device_get(figures).items()},
                  **{f"trpo_{k}": np.asarray(v).tolist() for k, v in last.items() if k in ("kl", "accepted", "entropy",
                                                                                         "value_loss")}}
        checkpoints.save(epoch + 1, state, {"epoch": epoch + 1, "record": record})
        runlog.append(run_dir / "log.jsonl", record)
        epoch_seconds.append(time.time() - t0)
        if epoch + 1 < epochs and not time_limit.next_fits(time_limit_s, time.time() - started, epoch_seconds):
            checkpoints.close()
            return False
    checkpoints.close()
    return True
