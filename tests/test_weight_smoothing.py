"""The composite with smoothed skill weights (hiro.weight_time_constant, not the paper's
method): the exponential average by hand under jit and vmap, the policy's executed action
from the averaged weights, and HIRO carrying the executed weights from step to step, into
the replay and into the low level's observations at s and s'."""

from __future__ import annotations

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from composer import config as C
from composer import hiro
from composer.policies import flat_policy, smoothed_composite, smoothed_weights
from composer.training import make_train
from envs_mjx import registry
from tests.test_hiro import CONFIG

SMOOTHED = C.apply_overrides(CONFIG, ["policy=composite", "hiro.weight_time_constant=1.0"])


def test_smoothed_weights_by_hand_under_jit_and_vmap():
    previous = jnp.array([[0.5, 0.5, 0.0], [0.0, 0.0, 0.0]])
    proposed = jnp.array([[0.0, 0.0, 1.0], [0.2, 0.3, 0.5]])
    out = np.asarray(jax.jit(smoothed_weights, static_argnums=2)(previous, proposed, 0.25))
    np.testing.assert_allclose(out[0], [0.375, 0.375, 0.25])  # 0.75 of the old, 0.25 of the new
    np.testing.assert_allclose(out[1], [0.2, 0.3, 0.5])  # no weights yet: the proposed ones
    rows = jax.vmap(lambda p, q: smoothed_weights(p, q, 0.25))(previous, proposed)
    np.testing.assert_allclose(rows, out, rtol=1e-6)
    np.testing.assert_allclose(np.sum(out, axis=-1), 1.0, rtol=1e-6)
    np.testing.assert_allclose(smoothed_weights(previous, proposed, 1.0), proposed)  # 1: no smoothing


def test_the_policy_executes_the_averaged_weights(composite_factory):
    composite, skills = composite_factory("attention", "paper")
    k, alpha = len(skills), 0.3
    policy = smoothed_composite(composite, k, alpha)
    inner = jax.random.normal(jax.random.key(0), (5, 6))  # the point mass's 4 skill dims and a goal
    previous = jax.nn.softmax(jax.random.normal(jax.random.key(1), (5, k)), axis=-1).at[0].set(0.0)
    params = policy.init(jax.random.key(2), jnp.concatenate([inner, previous], axis=-1))
    action, info = jax.jit(policy.mode)(params, jnp.concatenate([inner, previous], axis=-1))
    _, own = composite.mode(params, inner)  # the composite's proposed weights w*
    means, _ = skills.distributions(inner[:, :4])
    w = np.where(np.arange(5)[:, None] == 0, own["weights"], (1 - alpha) * previous + alpha * own["weights"])
    np.testing.assert_allclose(info["proposed_weights"], own["weights"], rtol=1e-5)
    np.testing.assert_allclose(info["weights"], w, rtol=1e-5, atol=1e-6)
    np.testing.assert_allclose(action, np.tanh(np.einsum("bk,bka->ba", w, np.asarray(means))), rtol=1e-4, atol=1e-5)
    # the first row had no weights yet: the composite's own action
    np.testing.assert_allclose(action[0], composite.mode(params, inner)[0][0], rtol=1e-5, atol=1e-6)
    # the actor's gradient reaches the network through w*, scaled by the smoothing
    obs = jnp.concatenate([inner, previous], axis=-1)
    grads = jax.grad(lambda p: jnp.sum(policy.mode(p, obs)[0][1:]))(params)
    assert any(float(jnp.abs(g).max()) > 0 for g in jax.tree.leaves(grads))
    with pytest.raises(NotImplementedError, match="deterministic actor only"):
        policy.sample(params, obs, jax.random.key(3))
    with pytest.raises(ValueError, match="needs the composite"):
        smoothed_composite(flat_policy(2), k, alpha)
    with pytest.raises(ValueError, match="smoothing must be in"):
        smoothed_composite(composite, k, 0.0)


def test_config_accepts_smoothing_only_for_hiros_weighted_composite():
    assert C.validate(SMOOTHED).hiro.weight_time_constant == 1.0
    for overrides, problem in ((["policy=flat"], "needs learner=hiro, policy=composite"),
                               (["composite.architecture=no_attention"], "a weighting composite.architecture"),
                               (["composite.variant=released"], "composite.variant=paper"),
                               (["hiro.weight_time_constant=-1"], "must be > 0 seconds")):
        with pytest.raises(C.ConfigError, match=problem):
            C.validate(C.apply_overrides(SMOOTHED, overrides))
    assert "hiro.weight_time_constant" in C.FIXED_ON_RESUME


def test_hiro_carries_the_executed_weights_into_the_replay(composite_factory):
    env = registry.make("pointmass")
    composite, skills = composite_factory("attention", "paper")
    p = hiro.make_parts(env, composite, SMOOTHED)
    alpha = env.dt / 1.0
    k = len(skills)
    state = p.learner.init(jax.random.key(0))
    envs = 3
    env_state = jax.jit(jax.vmap(env.reset))(jax.random.split(jax.random.key(1), envs))
    memory = p.learner.memory.init(envs)
    assert memory.weights.shape == (envs, k) and not np.any(memory.weights)
    act = jax.jit(p.learner.memory.act)
    step = jax.jit(jax.vmap(env.step))
    before = memory.weights
    for t in range(6):
        obs = env_state.obs
        action, memory, extras = act(state, obs, memory, jax.random.split(jax.random.key(10 + t), envs), None)
        np.testing.assert_array_equal(extras["prior_weights"], before)
        np.testing.assert_array_equal(extras["weights"], memory.weights)
        # the executed weights: the step's proposal averaged into the last step's
        low_obs = p.low_obs(obs, extras["goal"], before)
        assert low_obs.shape == (envs, env.split.skill + 2 + k)
        _, info = p.low.act_deterministic(state.low, low_obs)
        proposed = np.asarray(info["proposed_weights"])
        expected = proposed if t == 0 else (1 - alpha) * np.asarray(before) + alpha * proposed
        np.testing.assert_allclose(memory.weights, expected, rtol=1e-5, atol=1e-6)
        np.testing.assert_allclose(np.sum(memory.weights, axis=-1), 1.0, rtol=1e-5)
        before = memory.weights
        env_state = step(env_state, action)


def test_a_smoothed_epoch_trains_and_its_low_batch_reads_the_stored_weights(composite_factory):
    env = registry.make("pointmass")
    composite, skills = composite_factory("attention", "paper")
    p = hiro.make_parts(env, composite, SMOOTHED)
    trainer = make_train(env, p.learner, SMOOTHED.train, SMOOTHED.td3.batch_size)
    ts = jax.jit(trainer.init)(jax.random.key(0))
    ts, metrics = jax.jit(trainer.epoch)(ts)
    assert all(np.all(np.isfinite(np.asarray(v))) for v in jax.tree.leaves(metrics))
    data = ts.buffer.data
    k = len(skills)
    assert data.extras["weights"].shape[-1] == k
    # row by row an env's prior weights are its previous row's executed ones within an episode
    prior, executed = (np.asarray(data.extras[n]) for n in ("prior_weights", "weights"))
    written = np.any(executed != 0, axis=-1)
    follows = written[1:] & written[:-1] & (np.sum(prior[1:], axis=-1) > 0)
    assert follows.sum() > 10
    np.testing.assert_allclose(prior[1:][follows], executed[:-1][follows], rtol=1e-6)
    batch = jax.tree.map(lambda x: x[:4, 0], data)
    low = p.low_transitions(batch)
    np.testing.assert_allclose(low.obs[:, -k:], prior[:4, 0])
    np.testing.assert_allclose(low.next_obs[:, -k:], executed[:4, 0])
    # the off-policy correction predicts with the stored weights
    high_batch = p.learner.periodic.sample(ts.buffer, jax.random.key(5), 16)
    relabelled, usable, _ = jax.jit(p.high_transitions)(ts.learner.low.policy_params, high_batch["segment"],
                                                         high_batch["written"], jax.random.key(6))
    assert np.all(np.isfinite(np.asarray(relabelled.action))) and float(np.sum(usable)) > 0
    # strided (hiro.correction_step_seconds), the stored weights are taken at the scored steps
    strided = hiro.make_parts(env, composite, dataclasses.replace(
        SMOOTHED, hiro=dataclasses.replace(SMOOTHED.hiro, correction_step_seconds=2 * env.dt)))
    relabelled_2, usable_2, _ = jax.jit(strided.high_transitions)(
        ts.learner.low.policy_params, high_batch["segment"], high_batch["written"], jax.random.key(6))
    assert np.all(np.isfinite(np.asarray(relabelled_2.action)))
    np.testing.assert_array_equal(usable_2, usable)
