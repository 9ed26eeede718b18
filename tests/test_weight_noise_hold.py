"""Collecting with the composite's gumbel weight noise held over several steps
(``sac.weight_noise_hold``): the held draw, its refresh every ``hold`` steps and at an
episode's start, the plumbing of ``sample(..., weight_noise=)``, the config's refusals, and
a short training run through the shared loop."""

from __future__ import annotations

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from composer import config as C
from composer import runner
from composer.sac.learner import held_weight_noise, make_learner
from composer.types import reset_memory
from tests.conftest import TINY_COMPOSITE
from tests.test_policies import observations


def test_given_noise_is_the_noise_sample_would_draw(composite_factory):
    policy, skills = composite_factory("attention", "paper")
    obs = observations(1, batch=1)
    params = policy.init(jax.random.key(0), obs)
    key = jax.random.key(3)
    drawn = policy.weight_noise(jax.random.split(key, 3)[1], (1,))  # sample's weight key
    assert drawn.shape == (1, len(skills))
    action, log_prob, info = policy.sample(params, obs, key)
    held_action, held_log_prob, held_info = policy.sample(params, obs, key, None, drawn)
    np.testing.assert_allclose(held_action, action, rtol=1e-6)
    np.testing.assert_allclose(held_log_prob, log_prob, rtol=1e-6)
    # other noise gives other weights
    _, _, other = policy.sample(params, obs, key, None, drawn + jnp.arange(len(skills)) * 2.0)
    assert not np.allclose(other["weights"], info["weights"])


@pytest.mark.parametrize("architecture,variant", [("no_attention", "paper"), ("attention", "released")])
def test_policies_without_weight_noise_say_so(composite_factory, architecture, variant):
    policy, _ = composite_factory(architecture, variant)
    assert policy.weight_noise is None
    with pytest.raises(ValueError, match="weight noise"):
        held_weight_noise(policy, 3)


def test_one_draw_is_held_for_hold_steps_and_redrawn_at_an_episode_start(composite_factory):
    policy, _ = composite_factory("attention", "paper")
    hold, envs = 3, 2
    learner = make_learner(policy, 6, 2, C.SACConfig(hidden=(8,), weight_noise_hold=hold))
    assert learner.memory is not None
    state = learner.init(jax.random.key(0))
    obs = observations(2, batch=envs)
    memory = learner.memory.init(envs)
    act = jax.jit(learner.memory.act)
    noises, actions = [], []
    for t in range(7):
        action, memory, extras = act(state, obs, memory, jax.random.split(jax.random.key(10 + t), envs))
        assert extras == ()
        noises.append(np.asarray(memory["noise"]))
        actions.append(np.asarray(action))
    # steps 0-2 share a draw, 3-5 the next, 6 a third; envs draw their own
    for block in ((0, 1, 2), (3, 4, 5)):
        for t in block[1:]:
            np.testing.assert_array_equal(noises[t], noises[block[0]])
    assert not np.allclose(noises[3], noises[0]) and not np.allclose(noises[6], noises[3])
    assert not np.allclose(noises[0][0], noises[0][1])
    # the Gaussian's noise is fresh every step: the same weights still act differently
    assert not np.allclose(actions[1], actions[0])
    # an action is sample's with the held noise
    key = jax.random.split(jax.random.split(jax.random.key(11), envs)[0])[1]
    want = policy.sample(state.policy_params, obs[:1], key, None, jnp.asarray(noises[1][:1]))[0]
    np.testing.assert_allclose(actions[1][:1], want, rtol=1e-5, atol=1e-6)
    # env 1's episode ends: its next step draws afresh, env 0 keeps its draw
    memory = reset_memory(learner, memory, jnp.array([0.0, 1.0]))
    _, memory, _ = act(state, obs, memory, jax.random.split(jax.random.key(99), envs))
    np.testing.assert_array_equal(memory["noise"][0], noises[6][0])
    assert not np.allclose(memory["noise"][1], noises[6][1])
    np.testing.assert_array_equal(memory["age"], [2, 1])


def test_the_default_holds_nothing(composite_factory):
    policy, _ = composite_factory("attention", "paper")
    assert make_learner(policy, 6, 2, C.SACConfig(hidden=(8,))).memory is None


BASE = C.Config(env="pointmass", policy="composite", composite=TINY_COMPOSITE,
                sac=C.SACConfig(batch_size=16, hidden=(16, 16), weight_noise_hold=4),
                train=C.TrainConfig(num_envs=4, epochs=2, steps_per_epoch=16, updates_per_step=1, buffer_size=256,
                                    warmup_steps=16, eval_episodes=4, seeds=2, episode_length=10))


@pytest.mark.parametrize("overrides,message", [
    (["sac.weight_noise_hold=0"], "must be >= 1"),
    (["policy=flat"], "needs learner=sac, policy=composite"),
    (["composite.variant=released"], "composite.variant=paper"),
    (["composite.architecture=no_attention_no_brnn"], "weighting architecture"),
    (["train.devices=2"], "one device"),
])
def test_bad_holds_are_refused_in_one_line(overrides, message):
    with pytest.raises(C.ConfigError, match=message) as err:
        C.validate(C.apply_overrides(BASE, overrides))
    assert "\n" not in str(err.value)


@pytest.mark.slow  # make test-all only; make test keeps the hold's unit tests
def test_training_with_a_held_draw_runs_and_is_deterministic():
    _, _, _, trainer = runner.build(BASE)
    train = jax.jit(jax.vmap(trainer.train))
    keys = jax.random.split(jax.random.key(0), BASE.train.seeds)
    state, metrics = train(keys)
    again = train(keys)[1]
    assert np.all(np.isfinite(np.asarray(metrics["q_loss"])))
    assert int(state.env_steps[0]) == 16 + 2 * 16  # the warm-up and two epochs
    assert state.memory["age"].shape == (2, 4) and int(jnp.max(state.memory["age"])) <= 4
    np.testing.assert_array_equal(np.asarray(metrics["eval_return"]), np.asarray(again["eval_return"]))
    # seeds differ
    assert not np.allclose(np.asarray(metrics["q_loss"])[0], np.asarray(metrics["q_loss"])[1])
