"""sac.flat_optimizer: Adam over each parameter tree raveled into one vector makes the update
leaf-by-leaf Adam makes (to float rounding), for the composite and the flat policy, over
several updates (Adam's moments carried), without and with a value network."""

from __future__ import annotations

import jax
import numpy as np
import pytest

from composer import config as C
from composer import replay, runner


def _config(policy: str, flat_optimizer: bool, value_network: bool = False) -> C.Config:
    return C.Config(
        env="pointmass", policy=policy,
        sac=C.SACConfig(batch_size=16, hidden=(16, 16), flat_optimizer=flat_optimizer, init_alpha=0.3,
                        value_network=value_network),
        composite=C.CompositeConfig(lstm_units=8, decoder_layers=(8,), attention_units=8),
        train=C.TrainConfig(num_envs=4, epochs=1, steps_per_epoch=40, updates_per_step=2, buffer_size=400,
                            warmup_steps=40, eval_episodes=4, seeds=1),
    )


PARTS = ("policy_params", "q_params", "target_q_params", "v_params", "target_v_params", "log_alpha")


# the composite without a value network (its empty tree keeps plain Adam) and flat SAC with one
@pytest.mark.parametrize("policy,value_network", [("composite", False), ("flat", True)])
def test_flat_adam_makes_the_updates_leaf_by_leaf_adam_makes(policy, value_network):
    _, _, plain, trainer = runner.build(_config(policy, False, value_network))
    _, _, flat, _ = runner.build(_config(policy, True, value_network))
    ts, _ = jax.jit(trainer.epoch)(jax.jit(trainer.init)(jax.random.key(3)))  # past the init
    before = ts.learner
    # the flat learner's own state: the same parameters, its optimizer state from its init
    # (Adam's moments start at zero either way), then three updates each on the same batches
    flat_state = before._replace(**{name: flat_opt for name, flat_opt in zip(
        ("policy_opt", "q_opt", "v_opt", "alpha_opt"), _fresh_opts(flat))})
    plain_state = before._replace(**{name: opt for name, opt in zip(
        ("policy_opt", "q_opt", "v_opt", "alpha_opt"), _fresh_opts(plain))})
    plain_update, flat_update = jax.jit(plain.update), jax.jit(flat.update)
    for k in range(3):
        batch = replay.sample(ts.buffer, jax.random.key(10 + k), 16)
        keys = jax.random.split(jax.random.key(20 + k), 16)
        plain_state, plain_metrics = plain_update(plain_state, batch, keys)
        flat_state, flat_metrics = flat_update(flat_state, batch, keys)
    for name in plain_metrics:
        np.testing.assert_allclose(flat_metrics[name], plain_metrics[name], rtol=1e-5, atol=1e-6, err_msg=name)
    for part in PARTS:
        jax.tree.map(lambda a, b: np.testing.assert_allclose(a, b, rtol=1e-5, atol=1e-6, err_msg=part),
                     getattr(flat_state, part), getattr(plain_state, part))
    # the updates moved the policy, and the flat optimizer's state is one vector per tree
    moved = jax.tree.map(lambda a, b: float(np.max(np.abs(np.asarray(a) - np.asarray(b)))),
                         flat_state.policy_params, before.policy_params)
    assert max(jax.tree.leaves(moved)) > 1e-6
    mu = flat_state.policy_opt[0].mu
    assert mu.ndim == 1 and mu.size == sum(x.size for x in jax.tree.leaves(before.policy_params))


def _fresh_opts(learner):
    """Each optimizer's state as the learner's init makes it (Adam's state depends on the
    parameters' shapes only: zero moments, count 0)."""
    fresh = learner.init(jax.random.key(0))
    return fresh.policy_opt, fresh.q_opt, fresh.v_opt, fresh.alpha_opt

