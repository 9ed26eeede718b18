"""PPO's pieces as small pure functions (Schulman et al. 2017, "Proximal Policy Optimization
Algorithms"), each of per-sample log-densities and advantages, so each jits and vmaps alone.

- ``clipped_surrogate``: L^CLIP, the mean of min(r A, clip(r, 1 - eps, 1 + eps) A) with
  r = pi_theta(a|s) / pi_old(a|s) (the paper's eq. 7); maximised
- ``clip_fraction``: the share of samples whose ratio lies outside [1 - eps, 1 + eps]
- ``approx_kl``: an estimate of KL(pi_old || pi_theta) from the samples' ratios
- ``value_loss``: half the mean squared error of V against its targets
"""

from __future__ import annotations

import jax.numpy as jnp


def clipped_surrogate(log_prob, old_log_prob, advantages, epsilon: float):
    """L^CLIP(theta): the pessimistic (lower) of the unclipped and the clipped importance-
    weighted advantage, averaged over the samples. Where the ratio has moved past the clip
    in the advantage's favour the clipped term is the minimum and constant, so its gradient
    is zero: the update gains nothing by moving the policy further."""
    ratio = jnp.exp(log_prob - old_log_prob)
    clipped = jnp.clip(ratio, 1.0 - epsilon, 1.0 + epsilon)
    return jnp.mean(jnp.minimum(ratio * advantages, clipped * advantages))


def clip_fraction(log_prob, old_log_prob, epsilon: float):
    return jnp.mean((jnp.abs(jnp.exp(log_prob - old_log_prob) - 1.0) > epsilon).astype(jnp.float32))


def approx_kl(log_prob, old_log_prob):
    """mean of (r - 1) - log r over samples drawn from pi_old: an unbiased estimate of
    KL(pi_old || pi_theta) that is never negative (each term is, since log r <= r - 1)."""
    log_ratio = log_prob - old_log_prob
    return jnp.mean(jnp.expm1(log_ratio) - log_ratio)


def value_loss(values, targets):
    return 0.5 * jnp.mean((values - targets) ** 2)
