"""The composite policy over the shipped point-mass skills: every architecture and variant."""

from __future__ import annotations

import functools

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from composer import distributions as D
from composer import skills as skill_files
from composer.config import ARCHITECTURES, VARIANTS, WEIGHTED_ARCHITECTURES
from composer.networks import GaussianHead
from composer.policies import flat_policy, sample_each

B = 8


def observations(key=0, batch=B):
    """Random skill states [x, y, vx, vy] with goals on the diagonals."""
    ks, kg = jax.random.split(jax.random.key(key))
    s = jax.random.normal(ks, (batch, 4)) * jnp.array([1.5, 1.5, 0.5, 0.5])
    goals = jnp.array([[3.5, 3.5], [-3.5, 3.5], [-3.5, -3.5], [3.5, -3.5]])
    g = goals[jax.random.randint(kg, (batch,), 0, 4)]
    return jnp.concatenate([s, g], axis=-1)


@functools.lru_cache(maxsize=None)
def _probe(composite_factory, architecture, variant, names=None):
    """Init, samples and modes of one (architecture, variant), computed once per session.

    Eager on purpose: op-by-op dispatch reuses tiny compiled kernels across the eight
    combinations and is several times cheaper on CPU than one jit per combination (jit and
    vmap have their own test below).
    """
    policy, skills = composite_factory(architecture, variant, *(() if names is None else (names,)))

    def probe(key, obs):
        k_init, k1, k2 = jax.random.split(key, 3)
        params = policy.init(k_init, obs)
        other_goal = obs.at[:, 4:].set(-obs[:, 4:])
        means, log_stds = skills.distributions(obs[:, :4])
        return {
            "params": params,
            "sample1": policy.sample(params, obs, k1),
            "sample1_again": policy.sample(params, obs, k1),
            "sample2": policy.sample(params, obs, k2),
            "mode1": policy.mode(params, obs),
            "mode2": policy.mode(params, obs),
            "mode_other_goal": policy.mode(params, other_goal),
            "skill_means": means,
            "skill_log_stds": log_stds,
        }

    return jax.device_get(probe(jax.random.key(0), observations()))


@pytest.fixture
def probe(composite_factory):
    return lambda *args: _probe(composite_factory, *args)


COMBOS = [(a, v) for a in ARCHITECTURES for v in VARIANTS]


@pytest.mark.parametrize("architecture,variant", COMBOS)
def test_sample_and_mode_shapes(probe, architecture, variant):
    out = probe(architecture, variant)
    for name in ("sample1", "sample2"):
        action, log_prob, info = out[name]
        assert action.shape == (B, 2) and action.dtype == np.float32
        assert log_prob.shape == (B,)
        assert np.all(np.abs(action) <= 1.0)
        assert np.all(np.isfinite(log_prob))
    action, info = out["mode1"]
    assert action.shape == (B, 2) and np.all(np.abs(action) <= 1.0)
    weighted = architecture in WEIGHTED_ARCHITECTURES
    for info in (out["sample1"][2], out["mode1"][1]):
        assert ("weights" in info) == weighted
        if weighted:
            w = info["weights"]
            assert w.shape == (B, 4)
            assert np.all(w >= 0)
            np.testing.assert_allclose(w.sum(-1), 1.0, rtol=1e-5)


@pytest.mark.parametrize("architecture,variant", COMBOS)
def test_mode_deterministic_and_sample_random(probe, architecture, variant):
    out = probe(architecture, variant)
    jax.tree.map(np.testing.assert_array_equal, out["mode1"], out["mode2"])
    jax.tree.map(np.testing.assert_array_equal, out["sample1"], out["sample1_again"])  # same key, same draw
    assert not np.allclose(out["sample1"][0], out["sample2"][0]), "different keys must draw different actions"


@pytest.mark.parametrize("architecture", WEIGHTED_ARCHITECTURES)
def test_paper_variant_gumbel_noise_only_while_acting(probe, architecture):
    out = probe(architecture, "paper")
    w1, w2 = out["sample1"][2]["weights"], out["sample2"][2]["weights"]
    assert not np.allclose(w1, w2, atol=1e-4), "gumbel noise must make the sampled weights differ per key"
    np.testing.assert_array_equal(out["mode1"][1]["weights"], out["mode2"][1]["weights"])


@pytest.mark.parametrize("architecture,variant", [(a, v) for a in WEIGHTED_ARCHITECTURES for v in VARIANTS])
def test_weights_respond_to_the_goal(probe, architecture, variant):
    out = probe(architecture, variant)
    w, w_other = out["mode1"][1]["weights"], out["mode_other_goal"][1]["weights"]
    assert np.abs(w - w_other).max() > 1e-5, "changing the goal part of the observation must change the weights"


@pytest.mark.parametrize("architecture", WEIGHTED_ARCHITECTURES)
def test_paper_log_prob_is_density_of_executed_action(probe, architecture):
    out = probe(architecture, "paper")
    action, log_prob, info = out["sample1"]
    mean, log_std = D.weighted_gaussian_sum(info["weights"], out["skill_means"], out["skill_log_stds"])
    assert np.abs(action).max() < 0.999  # away from the saturated edge where atanh loses precision
    np.testing.assert_allclose(log_prob, D.tanh_gaussian_log_prob(action, mean, log_std), rtol=1e-3, atol=1e-3)
    # mode executes tanh of the softmax-weighted mean
    m_action, m_info = out["mode1"]
    m_mean, _ = D.weighted_gaussian_sum(m_info["weights"], out["skill_means"], out["skill_log_stds"])
    np.testing.assert_allclose(m_action, np.tanh(m_mean), rtol=1e-5, atol=1e-6)


@pytest.mark.parametrize("architecture", WEIGHTED_ARCHITECTURES)
def test_released_variant_mixture(probe, architecture):
    out = probe(architecture, "released")
    action, log_prob, info = out["sample1"]
    expected = D.tanh_mixture_log_prob(action, info["weights"], out["skill_means"], out["skill_log_stds"])
    np.testing.assert_allclose(log_prob, expected, rtol=1e-4, atol=1e-4)
    m_action, m_info = out["mode1"]
    np.testing.assert_allclose(
        m_action, np.sum(m_info["weights"][..., None] * np.tanh(out["skill_means"]), axis=-2), rtol=1e-5, atol=1e-6
    )


def test_number_of_skills_comes_from_the_skill_set(probe):
    two = probe("attention", "paper", ("up", "right"))
    four = probe("attention", "paper")
    assert two["sample1"][2]["weights"].shape == (B, 2)
    assert four["sample1"][2]["weights"].shape == (B, 4)
    assert two["skill_means"].shape == (B, 2, 2)
    # same config, same parameter shapes: the composite does not depend on the skill count
    assert jax.tree.map(np.shape, two["params"]) == jax.tree.map(np.shape, four["params"])


def test_composite_policy_under_jit_and_vmap(composite_factory):
    """vmap over (observation, key) pairs equals the unbatched calls; gradients reach the attention."""
    policy, _ = composite_factory("attention", "paper")
    obs = observations(1, batch=3)
    keys = jax.random.split(jax.random.key(3), 3)

    @jax.jit
    def run(params):
        batched = jax.vmap(policy.sample, in_axes=(None, 0, 0))(params, obs, keys)
        single = [policy.sample(params, obs[i], keys[i]) for i in range(3)]
        mode_b = jax.vmap(policy.mode, in_axes=(None, 0))(params, obs)
        mode_s = [policy.mode(params, obs[i]) for i in range(3)]
        grads = jax.grad(lambda p: jnp.sum(policy.sample(p, obs, keys[0])[0]))(params)
        return batched, single, mode_b, mode_s, grads

    params = policy.init(jax.random.key(0), obs)
    batched, single, mode_b, mode_s, grads = run(params)
    assert batched[0].shape == (3, 2) and batched[1].shape == (3,) and batched[2]["weights"].shape == (3, 4)
    assert single[0][0].shape == (2,) and single[0][1].shape == ()
    close = functools.partial(np.testing.assert_allclose, rtol=1e-5, atol=1e-5)
    jax.tree.map(close, batched, jax.tree.map(lambda *x: jnp.stack(x), *single))
    jax.tree.map(close, mode_b, jax.tree.map(lambda *x: jnp.stack(x), *mode_s))
    g = grads["params"]
    assert float(jnp.abs(g["W"]["kernel"]).max()) > 0, "the action must be differentiable w.r.t. the attention"
    assert float(jnp.abs(g["encoder"]["recurrent_kernel"]).max()) > 0


def _fake_skill(name, obs_size, action_size, hidden=(8,), key=0):
    manifest = skill_files.make_manifest(name=name, scene="pointmass", task="fake", observation_size=obs_size,
                                         action_size=action_size, hidden=hidden, training={}, evaluation={})
    params = GaussianHead(action_size=action_size, hidden=hidden).init(jax.random.key(key), jnp.zeros((1, obs_size)))
    return skill_files.Skill(manifest, params)


def test_skill_set_mismatched_sizes_raise(skill_set):
    up = skill_set.skills[0]
    with pytest.raises(skill_files.SkillError, match="disagree"):
        skill_files.SkillSet([up, _fake_skill("wide", 5, 2)])
    with pytest.raises(skill_files.SkillError, match="disagree"):
        skill_files.SkillSet([up, _fake_skill("three_d", 4, 3)])
    with pytest.raises(skill_files.SkillError, match="at least one"):
        skill_files.SkillSet([])


def test_skill_set_distributions_match_each_skill(skill_set):
    """Stacked (same network) and unstacked (different networks) skill sets give each skill's own output."""
    obs = observations(2)[:, :4]
    fakes = [_fake_skill("a", 4, 2, (8,), 1), _fake_skill("b", 4, 2, (16, 4), 2)]
    for sset in (skill_set, skill_files.SkillSet(fakes)):
        means, log_stds = sset.distributions(obs)
        assert means.shape == log_stds.shape == (B, len(sset), 2)
        for i, skill in enumerate(sset.skills):
            m, s = skill.distribution(obs)
            np.testing.assert_allclose(means[:, i], m, rtol=1e-5, atol=1e-6)
            np.testing.assert_allclose(log_stds[:, i], s, rtol=1e-5, atol=1e-6)
    assert skill_set.names == ["up", "down", "left", "right"]


def test_flat_policy():
    policy = flat_policy(2, hidden=(16,))
    obs = 0.2 * observations(3)
    params = policy.init(jax.random.key(0), obs)
    action, log_prob, info = jax.jit(policy.sample)(params, obs, jax.random.key(1))
    assert action.shape == (B, 2) and log_prob.shape == (B,) and info == {}
    mode, _ = policy.mode(params, obs)
    mean, log_std = GaussianHead(2, (16,)).apply(params, obs)
    np.testing.assert_allclose(mode, np.tanh(mean), rtol=1e-6)
    # atanh loses precision at the saturated edge: compare where the action is inside it
    inside = np.all(np.abs(action) < 0.99, axis=-1)
    assert inside.sum() >= B // 2
    np.testing.assert_allclose(log_prob[inside], D.tanh_gaussian_log_prob(action, mean, log_std)[inside],
                               rtol=1e-4, atol=1e-4)


@pytest.mark.parametrize("architecture", ["attention", "no_attention"])
def test_sample_each_row_has_its_own_noise(composite_factory, architecture):
    """A row's sample depends only on its observation and its key, not on the rows batched
    with it: the property that lets a batch split over devices draw what it draws whole."""
    policy, _ = composite_factory(architecture, "paper")
    obs = observations(3)
    keys = jax.random.split(jax.random.key(4), B)
    params = policy.init(jax.random.key(5), obs)
    # one jitted function for every call (a retrace per batch size, no eager vmap, which
    # dispatched the BiLSTM op by op for seconds on a CPU)
    sample = jax.jit(lambda o, k: sample_each(policy, params, o, k))
    whole = sample(obs, keys)
    half = sample(obs[: B // 2], keys[: B // 2])
    jax.tree.map(lambda a, b: np.testing.assert_allclose(a[: B // 2], b, rtol=1e-6, atol=1e-6), whole, half)
    assert whole[0].shape == (B, 2) and whole[1].shape == (B,)
    # and the rows do differ: each key draws its own noise
    same_obs = jnp.repeat(obs[:1], B, axis=0)
    actions = sample(same_obs, keys)[0]
    assert len({tuple(np.round(np.asarray(a), 6)) for a in actions}) == B
    # under vmap over seeds too
    two = jax.jit(jax.vmap(lambda k: sample_each(policy, params, obs, k)[0]))(jnp.stack([keys, keys]))
    np.testing.assert_allclose(two[0], two[1])


@pytest.mark.parametrize("architecture,variant", COMBOS)
def test_mode_with_a_context_computed_under_another_goal_equals_mode(composite_factory, architecture, variant):
    """HIRO's off-policy correction: the context is computed once per state, under whatever
    goal, and serves every candidate goal; it must not depend on the goal part of obs."""
    policy, _ = composite_factory(architecture, variant)
    obs = observations(6, batch=15).reshape(3, 5, -1)  # two batch axes, as (B, K, ...) in HIRO
    other_goal = obs.at[..., 4:].set(1.0 - 2.0 * obs[..., 4:])
    params = policy.init(jax.random.key(7), obs[0])

    @jax.jit
    def run(params):
        context = policy.context(params, other_goal)
        return (policy.mode(params, obs), policy.mode(params, obs, None, context),
                policy.mode(params, obs, policy.features(obs), context), policy.mode(params, other_goal, None, context))

    plain, with_context, with_both, other = run(params)
    assert plain[0].shape == (3, 5, 2)
    close = functools.partial(np.testing.assert_allclose, rtol=1e-5, atol=1e-5)
    jax.tree.map(close, with_context, plain)
    jax.tree.map(close, with_both, plain)
    assert not np.allclose(other[0], plain[0], atol=1e-5), "the goal must still reach the action"
