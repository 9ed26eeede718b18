"""Densities of the tanh-squashed Gaussians against Monte Carlo estimates, and batching."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from composer import distributions as D

N_MC = 400_000
EDGES = np.linspace(-1.0, 1.0, 41)
CENTRES = 0.5 * (EDGES[1:] + EDGES[:-1])
WIDTH = EDGES[1] - EDGES[0]


def histogram_density(samples) -> np.ndarray:
    counts, _ = np.histogram(np.asarray(samples).ravel(), bins=EDGES)
    return counts / (counts.sum() * WIDTH)


def assert_density_matches(samples, log_prob_at_centres, rel=0.05, mass_floor=0.25):
    """Histogram of ``samples`` vs exp(log_prob) at the bin centres, where the density is not small."""
    estimate = histogram_density(samples)
    exact = np.exp(np.asarray(log_prob_at_centres))
    # Every sample lies in (-1, 1), so the exact density over the bins integrates to about 1.
    assert abs(exact.sum() * WIDTH - 1.0) < 0.02
    where = exact > mass_floor * exact.max()
    assert where.sum() >= 10, "too few bins with mass to compare"
    err = np.abs(estimate[where] - exact[where]) / exact[where]
    assert err.max() < rel, f"histogram and density differ by up to {err.max():.3f} (bins {CENTRES[where]})"


def test_sample_log_prob_equals_log_prob_of_action():
    key = jax.random.key(0)
    km, ks, kx = jax.random.split(key, 3)
    mean = jax.random.uniform(km, (64, 3), minval=-0.5, maxval=0.5)
    log_std = jax.random.uniform(ks, (64, 3), minval=-1.5, maxval=-1.0)
    action, log_prob = D.tanh_gaussian_sample(kx, mean, log_std)
    assert action.shape == (64, 3) and log_prob.shape == (64,)
    assert jnp.all(jnp.abs(action) < 1.0)
    np.testing.assert_allclose(log_prob, D.tanh_gaussian_log_prob(action, mean, log_std), rtol=1e-4, atol=1e-4)


def test_tanh_gaussian_density_monte_carlo():
    mean, log_std = jnp.array([0.3]), jnp.log(jnp.array([0.6]))
    keys = jax.random.split(jax.random.key(1), N_MC)
    action, _ = jax.vmap(D.tanh_gaussian_sample, in_axes=(0, None, None))(keys, mean, log_std)
    log_prob = D.tanh_gaussian_log_prob(jnp.asarray(CENTRES)[:, None], mean, log_std)
    assert_density_matches(action, log_prob)


def test_weighted_gaussian_sum_moments():
    weights = jnp.array([0.2, 0.5, 0.3])
    means = jnp.array([[1.0, -0.5], [-0.4, 0.2], [0.3, 0.8]])
    log_stds = jnp.log(jnp.array([[0.5, 1.0], [0.3, 0.2], [1.5, 0.7]]))
    mean, log_std = D.weighted_gaussian_sum(weights, means, log_stds)
    assert mean.shape == (2,) and log_std.shape == (2,)
    u = means + jnp.exp(log_stds) * jax.random.normal(jax.random.key(2), (N_MC, 3, 2))
    s = np.asarray(jnp.sum(weights[:, None] * u, axis=-2))
    std = np.exp(np.asarray(log_std))
    np.testing.assert_allclose(s.mean(axis=0), mean, atol=5 * std.max() / np.sqrt(N_MC))
    np.testing.assert_allclose(s.std(axis=0), std, rtol=0.01)
    # and the closed form itself
    np.testing.assert_allclose(mean, weights @ means, rtol=1e-6)
    np.testing.assert_allclose(std, np.sqrt((weights[:, None] ** 2 * np.exp(2 * log_stds)).sum(0)), rtol=1e-6)


def test_composite_executed_action_density():
    """a = tanh(sum_i w_i u_i), u_i ~ N(mu_i, sigma_i): the density the paper variant uses."""
    weights = jnp.array([0.6, 0.3, 0.1])
    means = jnp.array([[0.8], [-1.2], [0.1]])
    log_stds = jnp.log(jnp.array([[0.5], [0.8], [0.3]]))
    u = means + jnp.exp(log_stds) * jax.random.normal(jax.random.key(3), (N_MC, 3, 1))
    action = jnp.tanh(jnp.sum(weights[:, None] * u, axis=-2))
    mean, log_std = D.weighted_gaussian_sum(weights, means, log_stds)
    log_prob = D.tanh_gaussian_log_prob(jnp.asarray(CENTRES)[:, None], mean, log_std)
    assert_density_matches(action, log_prob)


def test_tanh_mixture_density():
    weights = jnp.array([0.5, 0.3, 0.2])
    means = jnp.array([[-0.8], [0.5], [1.2]])
    log_stds = jnp.log(jnp.array([[0.3], [0.4], [0.25]]))
    kc, kn = jax.random.split(jax.random.key(4))
    component = jax.random.choice(kc, 3, (N_MC,), p=weights)
    u = means[component] + jnp.exp(log_stds[component]) * jax.random.normal(kn, (N_MC, 1))
    action = jnp.tanh(u)
    centres = jnp.asarray(CENTRES)[:, None]
    log_prob = D.tanh_mixture_log_prob(centres, weights, means, log_stds)
    assert log_prob.shape == (len(CENTRES),)
    assert_density_matches(action, log_prob, mass_floor=0.15)
    # a one-component mixture is the plain tanh-Gaussian
    one = D.tanh_mixture_log_prob(centres, jnp.array([1.0]), means[:1], log_stds[:1])
    np.testing.assert_allclose(one, D.tanh_gaussian_log_prob(centres, means[0], log_stds[0]), rtol=1e-5, atol=1e-5)


def test_gumbel_softmax_is_a_distribution():
    logits = jnp.array([[0.5, -1.0, 2.0, 0.0], [3.0, 3.0, -2.0, 1.0]])
    for key in (None, jax.random.key(5)):
        w = D.gumbel_softmax(key, logits, 0.5)
        assert w.shape == logits.shape
        assert jnp.all(w >= 0)
        np.testing.assert_allclose(jnp.sum(w, axis=-1), 1.0, rtol=1e-6)


def test_gumbel_softmax_deterministic_without_key_random_with_one():
    logits = jnp.array([0.5, -1.0, 2.0, 0.0])
    np.testing.assert_allclose(D.gumbel_softmax(None, logits, 0.5), jax.nn.softmax(logits / 0.5), rtol=1e-6)
    np.testing.assert_array_equal(D.gumbel_softmax(None, logits, 0.5), D.gumbel_softmax(None, logits, 0.5))
    a = D.gumbel_softmax(jax.random.key(6), logits, 0.5)
    b = D.gumbel_softmax(jax.random.key(7), logits, 0.5)
    assert not np.allclose(a, b)
    np.testing.assert_array_equal(a, D.gumbel_softmax(jax.random.key(6), logits, 0.5))
    # lower temperature concentrates the weights
    assert D.gumbel_softmax(None, logits, 0.1).max() > D.gumbel_softmax(None, logits, 1.0).max()


def test_clip_log_std():
    x = jnp.array([-100.0, -20.0, 0.0, 2.0, 50.0])
    np.testing.assert_array_equal(D.clip_log_std(x), [-20.0, -20.0, 0.0, 2.0, 2.0])


# ---- every function under jit and vmap ------------------------------------------------

B, N, A = 3, 4, 2


def _args():
    k = jax.random.split(jax.random.key(8), 6)
    return {
        "mean": jax.random.normal(k[0], (B, A)) * 0.5,
        "log_std": jax.random.uniform(k[1], (B, A), minval=-1.0, maxval=0.0),
        "action": jax.random.uniform(k[2], (B, A), minval=-0.9, maxval=0.9),
        "weights": jax.nn.softmax(jax.random.normal(k[3], (B, N))),
        "means": jax.random.normal(k[4], (B, N, A)),
        "log_stds": jax.random.uniform(k[5], (B, N, A), minval=-1.0, maxval=0.0),
        "logits": jax.random.normal(k[5], (B, N)),
        "keys": jax.random.split(jax.random.key(9), B),
    }


CASES = {
    "tanh_gaussian_sample": lambda a: (D.tanh_gaussian_sample, (a["keys"], a["mean"], a["log_std"])),
    "tanh_gaussian_log_prob": lambda a: (D.tanh_gaussian_log_prob, (a["action"], a["mean"], a["log_std"])),
    "tanh_mixture_log_prob": lambda a: (D.tanh_mixture_log_prob, (a["action"], a["weights"], a["means"], a["log_stds"])),
    "gumbel_softmax_key": lambda a: (lambda k, l: D.gumbel_softmax(k, l, 0.5), (a["keys"], a["logits"])),
    "gumbel_softmax_nokey": lambda a: (lambda l: D.gumbel_softmax(None, l, 0.5), (a["logits"],)),
    "weighted_gaussian_sum": lambda a: (D.weighted_gaussian_sum, (a["weights"], a["means"], a["log_stds"])),
    "gaussian_log_prob": lambda a: (D.gaussian_log_prob, (a["action"], a["mean"], a["log_std"])),
    "tanh_log_det_jacobian": lambda a: (D.tanh_log_det_jacobian, (a["mean"],)),
    "clip_log_std": lambda a: (D.clip_log_std, (a["log_std"] * 100,)),
}


@pytest.mark.parametrize("name", sorted(CASES))
def test_jit_and_vmap_match_unbatched(name):
    fn, batched = CASES[name](_args())
    # the unbatched results, one item at a time
    per_item = [fn(*[x[i] for x in batched]) for i in range(B)]
    expected = jax.tree.map(lambda *xs: jnp.stack(xs), *per_item)
    for got in (jax.vmap(fn)(*batched), jax.jit(jax.vmap(fn))(*batched)):
        jax.tree.map(lambda g, e: np.testing.assert_allclose(g, e, rtol=1e-5, atol=1e-6), got, expected)
    single = [x[0] for x in batched]
    jax.tree.map(lambda g, e: np.testing.assert_allclose(g, e, rtol=1e-5, atol=1e-6),
                 jax.jit(fn)(*single), fn(*single))
