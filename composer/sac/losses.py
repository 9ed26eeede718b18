"""SAC's losses as pure functions of parameters and a batch.

Twin Q with target critics by default; with a value network (paper Appendix A.1) the
critics bootstrap from the target V and V regresses on min Q - alpha log pi. ``keys``
holds one PRNG key per transition of the batch (see ``policies.sample_each``). Where the
replay stored the policy's features (the composite's skill outputs) the batch carries them
and the policy reads them instead of running the frozen skills again.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp

from composer.policies import sample_each
from composer.sac.networks import SACNetworks
from composer.types import Transition


def critic_loss(q_params, target_q_params, policy_params, alpha, batch: Transition, keys, nets: SACNetworks,
                discount: float, reward_scale: float, target_v_params=None):
    if nets.value is not None:
        next_value = nets.value.apply(target_v_params, batch.next_obs)
        return _regress_on(q_params, batch, nets, next_value, discount, reward_scale)
    next_action, next_log_prob, _ = sample_each(nets.policy, policy_params, batch.next_obs, keys,
                                                batch.next_obs_features)
    return critic_loss_given_next(q_params, target_q_params, alpha, batch, next_action, next_log_prob, nets,
                                  discount, reward_scale)


def critic_loss_given_next(q_params, target_q_params, alpha, batch: Transition, next_action, next_log_prob,
                           nets: SACNetworks, discount: float, reward_scale: float):
    """The twin-Q loss with the policy's action and log-probability at s' already drawn."""
    next_q = nets.critic.apply(target_q_params, batch.next_obs, next_action)
    next_value = jnp.min(next_q, axis=0) - alpha * next_log_prob
    return _regress_on(q_params, batch, nets, next_value, discount, reward_scale)


def _regress_on(q_params, batch: Transition, nets: SACNetworks, next_value, discount: float, reward_scale: float):
    """The twin Q's squared error against r + gamma V(s'), however V(s') was had."""
    target = reward_scale * batch.reward + discount * batch.discount * next_value
    q = nets.critic.apply(q_params, batch.obs, batch.action)
    loss = 0.5 * jnp.mean(jnp.sum((q - jax.lax.stop_gradient(target)) ** 2, axis=0))
    return loss, {"q_mean": jnp.mean(q)}


def value_loss(v_params, q_params, policy_params, alpha, batch: Transition, keys, nets: SACNetworks):
    action, log_prob, _ = sample_each(nets.policy, policy_params, batch.obs, keys, batch.obs_features)
    q = jnp.min(nets.critic.apply(q_params, batch.obs, action), axis=0)
    target = jax.lax.stop_gradient(q - alpha * log_prob)
    v = nets.value.apply(v_params, batch.obs)
    return 0.5 * jnp.mean((v - target) ** 2), {"v_mean": jnp.mean(v)}


def actor_loss(policy_params, q_params, alpha, batch: Transition, keys, nets: SACNetworks):
    action, log_prob, _ = sample_each(nets.policy, policy_params, batch.obs, keys, batch.obs_features)
    return actor_loss_given_sample(action, log_prob, q_params, alpha, batch.obs, nets)


def actor_loss_given_sample(action, log_prob, q_params, alpha, obs, nets: SACNetworks):
    """The policy's loss as a function of its sample at s."""
    q = jnp.min(nets.critic.apply(q_params, obs, action), axis=0)
    loss = jnp.mean(alpha * log_prob - q)
    return loss, {"log_prob": jnp.mean(log_prob)}


def alpha_loss(log_alpha, log_prob, target_entropy: float):
    return -jnp.mean(log_alpha * jax.lax.stop_gradient(log_prob + target_entropy))
