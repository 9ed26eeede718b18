"""The loop's PeriodicUpdate (HIRO's high level): run after every period-th gradient step of
the epoch, on its own batch, its metrics averaged over the updates that ran, and the same
under vmap over trials (the count is the loop's, so the skip is a real branch)."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np

from composer.config import TrainConfig
from composer.training import make_train, over_trials
from composer.types import Learner, PeriodicUpdate
from envs_mjx import registry

ENVS, VEC_STEPS, UPDATES = 2, 7, 2  # 14 gradient steps per epoch
TRAIN = TrainConfig(num_envs=ENVS, epochs=2, steps_per_epoch=ENVS * VEC_STEPS, updates_per_step=UPDATES,
                    buffer_size=64, warmup_steps=ENVS * 2, eval_episodes=2, seeds=1, episode_length=5)


def counting_learner(period: int) -> Learner:
    """State: (steps, periodic updates, the last periodic batch's size); the update adds 1,
    the periodic one 1 and says 2.0, so a mean diluted by skipped steps would show."""
    env = registry.make("pointmass")

    def act(state, obs, keys, features=None):
        return jnp.zeros((obs.shape[0], env.action_size))

    def act_deterministic(state, obs):
        return jnp.zeros((obs.shape[0], env.action_size)), {}

    def update(state, batch, keys, count=None):
        # count: the loop's index of the update within its epoch; summed, to be checked
        return {**state, "steps": state["steps"] + 1, "counts": state["counts"] + count}, {
            "step_metric": jnp.float32(1.0)}

    def periodic_sample(buffer, key, batch_size):
        return jnp.zeros((batch_size + 1,))  # its own batch, not the update's

    def periodic_update(state, batch, keys, count):
        # count: its own index within the epoch, summed as the update's
        return {**state, "periodic": state["periodic"] + 1, "batch": jnp.int32(batch.shape[0]),
                "periodic_counts": state["periodic_counts"] + count}, {"periodic_metric": jnp.float32(2.0)}

    return env, Learner(init=lambda key: {"steps": jnp.int32(0), "periodic": jnp.int32(0), "batch": jnp.int32(0),
                                             "counts": jnp.int32(0), "periodic_counts": jnp.int32(0)},
                        act=act, act_deterministic=act_deterministic, update=update,
                        periodic=PeriodicUpdate(period, periodic_sample, periodic_update))


def test_periodic_update_runs_every_period_steps_counted_from_each_epochs_start():
    env, learner = counting_learner(period=4)  # steps 0, 4, 8, 12 of 14: 4 per epoch
    trainer = make_train(env, learner, TRAIN, batch_size=8)
    ts = jax.jit(trainer.init)(jax.random.key(0))
    epoch = jax.jit(trainer.epoch)
    for n in (1, 2):
        ts, metrics = epoch(ts)
        assert int(ts.learner["steps"]) == 14 * n
        assert int(ts.learner["counts"]) == sum(range(14)) * n  # 0..13 in each epoch
        assert int(ts.learner["periodic"]) == 4 * n
        assert int(ts.learner["periodic_counts"]) == (0 + 1 + 2 + 3) * n  # its own 0..3 in each epoch
        assert int(metrics["periodic_updates"]) == 4
        assert int(ts.learner["batch"]) == 9  # the periodic sample's own batch
        np.testing.assert_allclose(metrics["periodic_metric"], 2.0)  # the mean of the 4 that ran
        np.testing.assert_allclose(metrics["step_metric"], 1.0)


def test_periodic_update_under_vmap_over_trials():
    env, learner = counting_learner(period=3)  # steps 0, 3, 6, 9, 12: 5 per epoch
    trials = over_trials(env, learner, TRAIN, batch_size=8)
    params = {}
    states = jax.jit(trials.init)(jax.random.split(jax.random.key(1), 3), params)
    states, metrics = jax.jit(trials.epoch)(states, params)
    np.testing.assert_array_equal(states.learner["steps"], [14, 14, 14])
    np.testing.assert_array_equal(states.learner["periodic"], [5, 5, 5])
    np.testing.assert_allclose(metrics["periodic_metric"], [2.0, 2.0, 2.0])
    # and the skip stays a branch under vmap (a batched predicate would turn it into a select
    # that runs the periodic update at every step)
    plain = over_trials(env, learner._replace(periodic=None), TRAIN, batch_size=8)
    conds = lambda t: str(jax.make_jaxpr(t.epoch)(states, params)).count(" cond[")  # noqa: E731
    assert conds(trials) == conds(plain) + 1
