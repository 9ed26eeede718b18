"""SAC on a one-step toy problem, its batching over seeds, and the Polyak target update."""

from __future__ import annotations

import functools

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from composer.config import SACConfig
from composer.policies import flat_policy
from composer.sac import SACState, make_learner
from conftest import TOY_ACT, TOY_BATCH, TOY_OBS, TOY_OBS_SCALE, TOY_TARGET, toy_batch, train_on_toy

OBS, ACT, BATCH, UPDATES = TOY_OBS, TOY_ACT, TOY_BATCH, 400
OBS_SCALE = TOY_OBS_SCALE
TARGET_ACTION = TOY_TARGET
CONFIGS = {
    "twin_q": SACConfig(hidden=(32, 32), batch_size=BATCH, learning_rate=3e-3, init_alpha=0.1),
    "value_network": SACConfig(hidden=(32, 32), batch_size=BATCH, learning_rate=3e-3, init_alpha=0.1,
                               value_network=True),
}


@functools.lru_cache(maxsize=None)
def learner(name):
    return make_learner(flat_policy(ACT, CONFIGS[name].hidden), OBS, ACT, CONFIGS[name])


@functools.lru_cache(maxsize=None)
def trained(name):
    """UPDATES jitted updates, vmapped over two seeds; the per-update metrics and the deterministic action."""
    return train_on_toy(learner(name), UPDATES)


@pytest.mark.parametrize("name", sorted(CONFIGS))
def test_sac_learns_the_one_step_problem(name):
    state, metrics, action = trained(name)
    assert np.all(state.steps == UPDATES)
    q_loss = metrics["q_loss"]  # (seeds, updates)
    assert np.all(np.isfinite(q_loss)) and np.all(np.isfinite(metrics["policy_loss"]))
    first, last = q_loss[:, :20].mean(axis=1), q_loss[:, -20:].mean(axis=1)
    assert np.all(last < 0.05 * first), f"critic loss did not fall: {first} -> {last}"
    assert action.shape == (2, 32, ACT)
    # the deterministic action sits near the optimum 0.5: on average over observations within
    # 0.1, everywhere within 0.25 (the last iterate of Adam still jitters a little)
    np.testing.assert_allclose(action.mean(axis=1), TARGET_ACTION, atol=0.1)
    np.testing.assert_allclose(action, TARGET_ACTION, atol=0.25)
    # the learned temperature moved (twin-Q default and the V variant both learn alpha)
    assert np.all(metrics["alpha"][:, -1] != 0.1)
    if name == "value_network":
        v_loss = metrics["v_loss"]
        assert np.all(np.isfinite(v_loss))
        assert np.all(v_loss[:, -20:].mean(axis=1) < 0.2 * v_loss[:, :20].mean(axis=1))
    else:
        assert "v_loss" not in metrics


@functools.lru_cache(maxsize=None)
def _single_update(name):
    return jax.jit(learner(name).update)


def _seed_states(name):
    state, _, _ = trained(name)  # trained states: targets differ from the online critics
    return jax.tree.map(jnp.asarray, state)


def test_update_under_vmap_matches_each_seed():
    name = "twin_q"
    states = _seed_states(name)
    keys = jax.vmap(lambda k: jax.random.split(k, BATCH))(jax.random.split(jax.random.key(1), 2))
    batches = jax.vmap(toy_batch)(jax.random.split(jax.random.key(2), 2))
    new, metrics = jax.jit(jax.vmap(learner(name).update))(states, batches, keys)
    assert metrics["q_loss"].shape == (2,)
    for seed in range(2):
        pick = lambda t: jax.tree.map(lambda x: x[seed], t)  # noqa: E731
        one, one_metrics = _single_update(name)(pick(states), pick(batches), keys[seed])
        jax.tree.map(lambda a, b: np.testing.assert_allclose(a, b, rtol=1e-5, atol=1e-6), pick(new), one)
        jax.tree.map(lambda a, b: np.testing.assert_allclose(a, b, rtol=1e-5, atol=1e-6), pick(metrics), one_metrics)
    # the two seeds really are different trials
    assert not np.allclose(new.policy_params["params"]["Dense_0"]["kernel"][0],
                           new.policy_params["params"]["Dense_0"]["kernel"][1])


@pytest.mark.parametrize("name", sorted(CONFIGS))
def test_targets_move_by_polyak_averaging(name):
    tau = CONFIGS[name].tau
    old: SACState = jax.tree.map(lambda x: x[0], _seed_states(name))
    new, _ = _single_update(name)(old, toy_batch(jax.random.key(3)), jax.random.split(jax.random.key(4), BATCH))
    assert int(new.steps) == int(old.steps) + 1
    if name == "twin_q":
        online, old_target, new_target = new.q_params, old.target_q_params, new.target_q_params
    else:
        # with a value network the critics bootstrap from V': the V target is averaged, Q has none
        online, old_target, new_target = new.v_params, old.target_v_params, new.target_v_params
        jax.tree.map(np.testing.assert_array_equal, new.target_q_params, new.q_params)
    gap = jax.tree.map(lambda o, t: o - t, online, old_target)
    assert max(float(jnp.abs(g).max()) for g in jax.tree.leaves(gap)) > 1e-3, "targets must lag the online net"
    jax.tree.map(
        lambda nt, ot, g: np.testing.assert_allclose(nt - ot, tau * g, rtol=1e-4, atol=1e-7),
        new_target, old_target, gap,
    )
