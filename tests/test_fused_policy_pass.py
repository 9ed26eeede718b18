"""sac.fused_policy_pass: one policy pass over [s; s'] gives the update the two passes give
(to float rounding), for the composite from cached skill outputs and for the flat
policy, and is refused with a value network."""

from __future__ import annotations

import dataclasses

import jax
import numpy as np
import pytest

from composer import config as C
from composer import replay, runner


def _config(policy: str, cache: str, fused: bool) -> C.Config:
    return C.Config(
        env="pointmass", policy=policy,
        sac=C.SACConfig(batch_size=16, hidden=(16, 16), fused_policy_pass=fused, init_alpha=0.3),
        composite=C.CompositeConfig(lstm_units=8, decoder_layers=(8,), attention_units=8),
        train=C.TrainConfig(num_envs=4, epochs=1, steps_per_epoch=40, updates_per_step=2, buffer_size=400,
                            warmup_steps=40, eval_episodes=4, seeds=1, cache_skill_outputs=cache),
    )


def _update_both_ways(policy: str, cache: str):
    """One update each way from the same state: one epoch trained the usual way, so the
    critics and policy are not at their init."""
    _, _, plain_learner, trainer = runner.build(_config(policy, cache, False))
    _, _, fused_learner, _ = runner.build(_config(policy, cache, True))
    ts, _ = jax.jit(trainer.epoch)(jax.jit(trainer.init)(jax.random.key(3)))
    batch = replay.sample(ts.buffer, jax.random.key(5), 16)
    keys = jax.random.split(jax.random.key(6), 16)
    return ts.learner, [jax.jit(learner.update)(ts.learner, batch, keys) for learner in (plain_learner, fused_learner)]


@pytest.mark.parametrize("policy,cache", [("composite", "on"), ("flat", "off")])
def test_the_fused_pass_makes_the_update_the_two_passes_make(policy, cache):
    before, ((plain_state, plain), (fused_state, fused)) = _update_both_ways(policy, cache)
    assert set(plain) == set(fused)
    for name in plain:
        np.testing.assert_allclose(fused[name], plain[name], rtol=1e-5, atol=1e-6, err_msg=name)
    for part in ("policy_params", "q_params", "target_q_params", "log_alpha"):
        jax.tree.map(lambda a, b: np.testing.assert_allclose(a, b, rtol=1e-5, atol=1e-6, err_msg=part),
                     getattr(fused_state, part), getattr(plain_state, part))
    # and the update did move the policy (so equality above is not of two no-ops)
    moved = jax.tree.map(lambda a, b: float(np.max(np.abs(np.asarray(a) - np.asarray(b)))),
                         fused_state.policy_params, before.policy_params)
    assert max(jax.tree.leaves(moved)) > 1e-6


def test_the_fused_pass_is_refused_with_a_value_network():
    config = _config("flat", "off", True)
    config = dataclasses.replace(config, sac=dataclasses.replace(config.sac, value_network=True))
    with pytest.raises(C.ConfigError, match="fused_policy_pass"):
        C.validate(config)
