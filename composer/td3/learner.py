"""One TD3 gradient step, ``update(state, batch, keys)``, and acting, as a ``Learner``.

Every step updates the twin critics; every ``policy_delay``-th step also updates the actor
and moves the targets (actor and critics) by Polyak averaging, so a reader can follow TD3
top to bottom here. Given the training loop's ``count`` of the update (the same in every
trial), the other steps skip the actor's half altogether; without it they compute it and
keep the old values (under vmap over trials a branch on the state's own count runs both).
Collecting adds Gaussian noise to the deterministic action and clips to [-1, 1]. With
``axis_name`` gradients and metrics are averaged over the devices, as SAC's. ``update``
also takes per-transition ``weights`` (HIRO's high level masks replayed segments it cannot
use).
"""

from __future__ import annotations

from typing import Any, NamedTuple

import jax
import jax.numpy as jnp
import optax

from composer.config import TD3Config
from composer.networks import polyak
from composer.policies import Policy
from composer.td3 import losses
from composer.td3.networks import make_networks
from composer.types import Learner, Transition


class TD3State(NamedTuple):
    policy_params: Any
    target_policy_params: Any
    q_params: Any
    target_q_params: Any
    policy_opt: Any
    q_opt: Any
    steps: jax.Array  # critic updates so far


def noisy_action(policy: Policy, params, obs, keys, noise: float, features=None):
    """Collecting: μ(s) plus N(0, noise²) per row (one key per row), clipped to the action
    range; with the policy's info (the composite's executed weights, which HIRO carries)."""
    cached = None if features is None or not jax.tree.leaves(features) else features
    action, info = policy.mode(params, obs, cached)
    eps = jax.vmap(lambda k: jax.random.normal(k, action.shape[-1:]))(keys)
    return jnp.clip(action + noise * eps, -1.0, 1.0), info


def make_learner(policy: Policy, obs_size: int, action_size: int, config: TD3Config,
                 axis_name: str | None = None) -> Learner:
    nets = make_networks(policy, config.hidden)
    actor_opt = optax.adam(config.actor_learning_rate)
    critic_opt = optax.adam(config.critic_learning_rate)

    def init(key):
        kp, kq = jax.random.split(key)
        obs, action = jnp.zeros((1, obs_size)), jnp.zeros((1, action_size))
        policy_params = policy.init(kp, obs)
        q_params = nets.critic.init(kq, obs, action)
        return TD3State(policy_params=policy_params, target_policy_params=policy_params, q_params=q_params,
                        target_q_params=q_params, policy_opt=actor_opt.init(policy_params),
                        q_opt=critic_opt.init(q_params), steps=jnp.zeros((), jnp.int32))

    def explore(state: TD3State, obs, keys, features=None):
        return noisy_action(policy, state.policy_params, obs, keys, config.exploration_noise, features)[0]

    def act_deterministic(state: TD3State, obs):
        return policy.mode(state.policy_params, obs)

    def mean(tree):
        return tree if axis_name is None else jax.lax.pmean(tree, axis_name)

    @jax.named_scope("optimizer")
    def step(optimizer, params, opt_state, grads):
        updates, opt_state = optimizer.update(mean(grads), opt_state, params)
        return optax.apply_updates(params, updates), opt_state

    def update(state: TD3State, batch: Transition, keys, weights=None, count=None):
        """``count``: the loop's index of this update within its epoch (``Learner.update``);
        the actor's half runs on every ``policy_delay``-th, counted from the epoch's start.
        Where an epoch's updates are a multiple of ``policy_delay`` (as in every shipped
        config) those are the steps the state's own count picks, so both ways train alike."""
        with jax.named_scope("critic"):
            (q_loss, q_info), q_grads = jax.value_and_grad(losses.critic_loss, has_aux=True)(
                state.q_params, state.target_q_params, state.target_policy_params, batch, keys, nets,
                config.discount, config.reward_scale, config.target_noise, config.target_noise_clip, config.loss,
                weights)
        q_params, q_opt = step(critic_opt, state.q_params, state.q_opt, q_grads)

        def delayed_half(_):
            """The actor's step and the targets' Polyak moves: (policy, its optimizer, target
            policy, target critics) and the actor's loss."""
            with jax.named_scope("actor"):
                pi_loss, pi_grads = jax.value_and_grad(
                    lambda p: losses.actor_loss(p, q_params, batch, nets, weights)[0])(state.policy_params)
            new_policy, new_policy_opt = step(actor_opt, state.policy_params, state.policy_opt, pi_grads)
            with jax.named_scope("targets"):
                new_target_policy = polyak(state.target_policy_params, new_policy, config.tau)
                new_target_q = polyak(state.target_q_params, q_params, config.tau)
            return (new_policy, new_policy_opt, new_target_policy, new_target_q), pi_loss

        kept = (state.policy_params, state.policy_opt, state.target_policy_params, state.target_q_params)
        if count is None:
            # Computed every step (under vmap a branch on the per-trial state would run both
            # anyway), kept only on every policy_delay-th.
            delayed = (state.steps + 1) % config.policy_delay == 0
            new, pi_loss = delayed_half(None)
            new = jax.tree.map(lambda n, o: jnp.where(delayed, n, o), new, kept)
        else:
            # The loop's count is the same in every trial, so this is a real branch: the
            # other steps run no actor pass (with the composite, most of an update's cost).
            # The actor's loss is reported times policy_delay where it runs and 0 elsewhere,
            # so that the epoch's mean over all updates is its mean over those that ran.
            new, pi_loss = jax.lax.cond((count + 1) % config.policy_delay == 0, delayed_half,
                                        lambda _: (kept, jnp.zeros((), q_loss.dtype)), None)
            pi_loss = pi_loss * config.policy_delay
        new_policy, new_policy_opt, new_target_policy, new_target_q = new
        new_state = TD3State(
            policy_params=new_policy,
            target_policy_params=new_target_policy,
            q_params=q_params,
            target_q_params=new_target_q,
            policy_opt=new_policy_opt,
            q_opt=q_opt,
            steps=state.steps + 1,
        )
        metrics = {"q_loss": q_loss, "policy_loss": pi_loss, **q_info}
        return new_state, mean(metrics)

    return Learner(init=init, act=explore, act_deterministic=act_deterministic, update=update,
                   features=policy.features)
