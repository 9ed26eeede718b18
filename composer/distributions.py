"""Tanh-squashed and diagonal Gaussians and the gumbel-softmax: small pure functions, batched
by broadcasting.

The ``tanh_*`` densities are of the squashed action ``a = tanh(u)``, ``u ~ N(mean, std)``
(SAC's policies and the skills); the ``diag_gaussian_*`` figures are of the unsquashed
Gaussian (the on-policy learners' policies). Both are summed over the last (action) axis;
``gaussian_log_prob`` is per dimension.
"""

from __future__ import annotations

import math

import jax
import jax.numpy as jnp

LOG_STD_MIN, LOG_STD_MAX = -20.0, 2.0
_HALF_LOG_2PI = 0.5 * math.log(2.0 * math.pi)
_HALF_LOG_2PI_E = 0.5 * math.log(2.0 * math.pi * math.e)
# atanh of actions at exactly +-1 is infinite; executed actions are clipped this far inside.
_ACTION_EDGE = 1.0 - 1e-6


def clip_log_std(log_std: jax.Array) -> jax.Array:
    return jnp.clip(log_std, LOG_STD_MIN, LOG_STD_MAX)


def gaussian_log_prob(u: jax.Array, mean: jax.Array, log_std: jax.Array) -> jax.Array:
    """Per-dimension log-density of ``u`` under N(mean, exp(log_std)^2)."""
    z = (u - mean) * jnp.exp(-log_std)
    return -0.5 * z**2 - log_std - _HALF_LOG_2PI


def diag_gaussian_log_prob(u: jax.Array, mean: jax.Array, log_std: jax.Array) -> jax.Array:
    """log N(u; mean, exp(log_std)^2), summed over the last (action) axis."""
    return jnp.sum(gaussian_log_prob(u, mean, log_std), axis=-1)


def diag_gaussian_kl(mean_p, log_std_p, mean_q, log_std_q) -> jax.Array:
    """KL(p || q) of diagonal Gaussians, summed over the last axis:
    sum_i log(s_q / s_p) + (s_p^2 + (m_p - m_q)^2) / (2 s_q^2) - 1/2."""
    var_p = jnp.exp(2.0 * log_std_p)
    var_q = jnp.exp(2.0 * log_std_q)
    per_dim = log_std_q - log_std_p + (var_p + (mean_p - mean_q) ** 2) / (2.0 * var_q) - 0.5
    return jnp.sum(per_dim, axis=-1)


def diag_gaussian_entropy(log_std) -> jax.Array:
    """Differential entropy of a diagonal Gaussian, summed over the last axis."""
    return jnp.sum(log_std + _HALF_LOG_2PI_E, axis=-1)


def tanh_log_det_jacobian(u: jax.Array) -> jax.Array:
    """log |d tanh(u) / du| per dimension, stable for large |u|: log(1 - tanh(u)^2)."""
    return 2.0 * (math.log(2.0) - u - jax.nn.softplus(-2.0 * u))


def tanh_gaussian_sample(key: jax.Array, mean: jax.Array, log_std: jax.Array):
    """Reparameterised sample ``a = tanh(mean + std * eps)`` and its log-density."""
    u = mean + jnp.exp(log_std) * jax.random.normal(key, mean.shape, mean.dtype)
    log_prob = jnp.sum(gaussian_log_prob(u, mean, log_std) - tanh_log_det_jacobian(u), axis=-1)
    return jnp.tanh(u), log_prob


def tanh_gaussian_log_prob(action: jax.Array, mean: jax.Array, log_std: jax.Array) -> jax.Array:
    """Log-density of an executed action (inverts the squash)."""
    u = jnp.arctanh(jnp.clip(action, -_ACTION_EDGE, _ACTION_EDGE))
    return jnp.sum(gaussian_log_prob(u, mean, log_std) - tanh_log_det_jacobian(u), axis=-1)


def tanh_mixture_log_prob(
    action: jax.Array, weights: jax.Array, means: jax.Array, log_stds: jax.Array
) -> jax.Array:
    """Log-density of ``action`` under the mixture sum_i w_i tanh-N(mean_i, std_i).

    ``weights`` has shape (..., N); ``means`` and ``log_stds`` (..., N, A). This is the
    authors' released formula, log sum_i w_i p_i(u) - sum log(1 - a^2); it is the exact
    density of a mixture, and only an approximation for their executed action
    sum_i w_i a_i.
    """
    u = jnp.arctanh(jnp.clip(action, -_ACTION_EDGE, _ACTION_EDGE))[..., None, :]
    per_skill = jnp.sum(gaussian_log_prob(u, means, log_stds), axis=-1)
    mixed = jax.nn.logsumexp(per_skill + jnp.log(jnp.maximum(weights, 1e-30)), axis=-1)
    return mixed - jnp.sum(tanh_log_det_jacobian(u[..., 0, :]), axis=-1)


def gumbel_softmax(key: jax.Array | None, logits: jax.Array, temperature: float) -> jax.Array:
    """softmax((logits + g) / T) with g ~ Gumbel(0, 1); no noise when ``key`` is None."""
    if key is not None:
        logits = logits + jax.random.gumbel(key, logits.shape, logits.dtype)
    return jax.nn.softmax(logits / temperature, axis=-1)


def weighted_gaussian_sum(weights: jax.Array, means: jax.Array, log_stds: jax.Array):
    """Mean and log-std of sum_i w_i u_i for independent u_i ~ N(mean_i, std_i).

    This is how the paper's pi = sum_i w_i N(mu_i, sigma_i) is read here: the weighted
    sum of the skills' Gaussian variables, itself Gaussian with mean sum w_i mu_i and
    variance sum w_i^2 sigma_i^2, so the executed action has an exact density given w.
    """
    w = weights[..., None]
    mean = jnp.sum(w * means, axis=-2)
    var = jnp.sum((w**2) * jnp.exp(2.0 * log_stds), axis=-2)
    return mean, 0.5 * jnp.log(jnp.maximum(var, 1e-30))
