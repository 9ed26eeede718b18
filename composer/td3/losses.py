"""TD3's losses as pure functions of parameters and a batch (Fujimoto et al. 2018).

The critics regress on r + γ·d·min(Q'_1, Q'_2)(s', ã') where ã' is the target actor's
action plus clipped Gaussian noise (target-policy smoothing); the actor ascends Q_1(s, μ(s)).
``keys`` holds one PRNG key per transition, so a row's noise does not depend on its batch.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp

from composer.td3.networks import TD3Networks, deterministic_action
from composer.types import Transition


def smoothed_target_action(nets: TD3Networks, target_policy_params, next_obs, next_features, keys,
                           noise: float, noise_clip: float) -> jax.Array:
    """ã' = clip(μ'(s') + clip(ε, -c, c), -1, 1) with ε ~ N(0, noise²) per row."""
    action = deterministic_action(nets.policy, target_policy_params, next_obs, next_features)
    eps = jax.vmap(lambda k: jax.random.normal(k, action.shape[-1:]))(keys) * noise
    return jnp.clip(action + jnp.clip(eps, -noise_clip, noise_clip), -1.0, 1.0)


def td_loss(error: jax.Array, kind: str) -> jax.Array:
    """Per-element loss of a TD error: Huber with δ = 1 (HIRO's code) or half its square."""
    if kind == "huber":
        a = jnp.abs(error)
        return jnp.where(a <= 1.0, 0.5 * error**2, a - 0.5)
    return 0.5 * error**2


def weighted_mean(x: jax.Array, weights) -> jax.Array:
    """The mean over the batch, or the ``weights``-weighted mean (HIRO gives its unusable
    replayed segments weight 0)."""
    if weights is None:
        return jnp.mean(x)
    return jnp.sum(weights * x) / jnp.maximum(jnp.sum(weights), 1.0)


def critic_loss(q_params, target_q_params, target_policy_params, batch: Transition, keys, nets: TD3Networks,
                discount: float, reward_scale: float, noise: float, noise_clip: float, loss: str, weights=None):
    next_action = smoothed_target_action(nets, target_policy_params, batch.next_obs, batch.next_obs_features,
                                         keys, noise, noise_clip)
    next_q = jnp.min(nets.critic.apply(target_q_params, batch.next_obs, next_action), axis=0)
    target = jax.lax.stop_gradient(reward_scale * batch.reward + discount * batch.discount * next_q)
    q = nets.critic.apply(q_params, batch.obs, batch.action)  # (2, B)
    info = {"q_mean": weighted_mean(jnp.mean(q, axis=0), weights), "target_mean": weighted_mean(target, weights)}
    return weighted_mean(jnp.sum(td_loss(q - target, loss), axis=0), weights), info


def actor_loss(policy_params, q_params, batch: Transition, nets: TD3Networks, weights=None):
    action = deterministic_action(nets.policy, policy_params, batch.obs, batch.obs_features)
    q1 = nets.critic.apply(q_params, batch.obs, action)[0]
    return -weighted_mean(q1, weights), {}
