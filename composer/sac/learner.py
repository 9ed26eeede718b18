"""One SAC gradient step, ``update(state, batch, key)``, and acting, as a ``Learner``.

The step updates critics (and V), then the policy, then the temperature, then moves the
targets by Polyak averaging, so a reader can follow SAC top to bottom here. Randomness
comes as one key per transition (and per env when acting). With ``axis_name`` the batch
is this device's share of one batch split over devices: gradients and metrics are
averaged over the axis, so every device applies the same update to the same parameters.
"""

from __future__ import annotations

from typing import Any, NamedTuple

import jax
import jax.numpy as jnp
import optax

from composer.config import SACConfig
from composer.networks import polyak
from composer.policies import Policy, sample_each
from composer.sac import losses
from composer.sac.networks import make_networks
from composer.types import Learner, Memory, Transition


class SACState(NamedTuple):
    policy_params: Any
    q_params: Any
    target_q_params: Any
    v_params: Any  # () without a value network
    target_v_params: Any
    log_alpha: jax.Array
    policy_opt: Any
    q_opt: Any
    v_opt: Any
    alpha_opt: Any
    steps: jax.Array


def target_entropy(config: SACConfig, action_size: int) -> float:
    """The entropy the learned temperature aims for: ``config.target_entropy``, or minus the action size."""
    return -float(action_size) if config.target_entropy is None else float(config.target_entropy)


def make_learner(policy: Policy, obs_size: int, action_size: int, config: SACConfig,
                 axis_name: str | None = None) -> Learner:
    nets = make_networks(policy, config.hidden, config.value_network)
    optimizer = optax.adam(config.learning_rate)
    entropy_target = target_entropy(config, action_size)

    def init(key):
        kp, kq, kv = jax.random.split(key, 3)
        obs = jnp.zeros((1, obs_size))
        action = jnp.zeros((1, action_size))
        policy_params = policy.init(kp, obs)
        q_params = nets.critic.init(kq, obs, action)
        v_params = nets.value.init(kv, obs) if nets.value is not None else ()
        log_alpha = jnp.asarray(jnp.log(config.init_alpha), jnp.float32)
        return SACState(
            policy_params=policy_params,
            q_params=q_params,
            target_q_params=q_params,
            v_params=v_params,
            target_v_params=v_params,
            log_alpha=log_alpha,
            policy_opt=optimizer.init(policy_params),
            q_opt=optimizer.init(q_params),
            v_opt=optimizer.init(v_params),
            alpha_opt=optimizer.init(log_alpha),
            steps=jnp.zeros((), jnp.int32),
        )

    def act(state: SACState, obs, keys, features=None):
        return sample_each(policy, state.policy_params, obs, keys, features)[0]

    def act_deterministic(state: SACState, obs):
        return policy.mode(state.policy_params, obs)

    def mean(tree):
        return tree if axis_name is None else jax.lax.pmean(tree, axis_name)

    @jax.named_scope("optimizer")
    def step(params, opt_state, grads):
        updates, opt_state = optimizer.update(mean(grads), opt_state, params)
        return optax.apply_updates(params, updates), opt_state

    def update(state: SACState, batch: Transition, keys, count=None):  # count: unused, SAC has no delay
        k_critic, k_value, k_actor = jnp.moveaxis(jax.vmap(lambda k: jax.random.split(k, 3))(keys), 1, 0)
        alpha = jnp.exp(state.log_alpha)
        metrics = {}

        # (the named scopes label the kernels in a profile: experiments/profile_update.py)
        with jax.named_scope("critic"):
            (q_loss, q_info), q_grads = jax.value_and_grad(losses.critic_loss, has_aux=True)(
                state.q_params, state.target_q_params, state.policy_params, alpha, batch, k_critic, nets,
                config.discount, config.reward_scale, state.target_v_params,
            )
        q_params, q_opt = step(state.q_params, state.q_opt, q_grads)
        metrics.update(q_loss=q_loss, **q_info)

        v_params, v_opt, target_v = state.v_params, state.v_opt, state.target_v_params
        if nets.value is not None:
            (v_loss, v_info), v_grads = jax.value_and_grad(losses.value_loss, has_aux=True)(
                state.v_params, q_params, state.policy_params, alpha, batch, k_value, nets
            )
            v_params, v_opt = step(v_params, v_opt, v_grads)
            target_v = polyak(target_v, v_params, config.tau)
            metrics.update(v_loss=v_loss, **v_info)

        with jax.named_scope("actor"):
            (pi_loss, pi_info), pi_grads = jax.value_and_grad(losses.actor_loss, has_aux=True)(
                state.policy_params, q_params, alpha, batch, k_actor, nets
            )
        policy_params, policy_opt = step(state.policy_params, state.policy_opt, pi_grads)
        metrics.update(policy_loss=pi_loss, **pi_info)

        log_alpha, alpha_opt = state.log_alpha, state.alpha_opt
        if config.learn_alpha:
            with jax.named_scope("alpha"):
                a_loss, a_grad = jax.value_and_grad(losses.alpha_loss)(log_alpha, pi_info["log_prob"],
                                                                       entropy_target)
                log_alpha, alpha_opt = step(log_alpha, alpha_opt, a_grad)
            metrics.update(alpha_loss=a_loss)
        metrics.update(alpha=jnp.exp(log_alpha))

        # Without a value network the critics bootstrap from their own targets.
        with jax.named_scope("targets"):
            target_q = polyak(state.target_q_params, q_params, config.tau) if nets.value is None else q_params
        new_state = state._replace(
            policy_params=policy_params, q_params=q_params, target_q_params=target_q, v_params=v_params,
            target_v_params=target_v, log_alpha=log_alpha, policy_opt=policy_opt, q_opt=q_opt, v_opt=v_opt,
            alpha_opt=alpha_opt, steps=state.steps + 1,
        )
        return new_state, mean(metrics)

    memory = None
    if config.weight_noise_hold > 1:
        memory = held_weight_noise(policy, config.weight_noise_hold)
    return Learner(init=init, act=act, act_deterministic=act_deterministic, update=update, features=policy.features,
                   memory=memory)


def held_weight_noise(policy: Policy, hold: int) -> Memory:
    """Collecting with one draw of the composite's weight noise held for ``hold`` steps per env
    (``SACConfig.weight_noise_hold``): the memory is the draw and its age; an episode's start
    (the loop puts back ``init``'s row) and every ``hold``-th step after it draw afresh. The
    rest of the action's noise (the Gaussian's) is fresh every step, and evaluation has none."""
    if policy.weight_noise is None:
        raise ValueError("weight_noise_hold needs a policy with weight noise (the paper variant's composite)")
    count = jax.eval_shape(policy.weight_noise, jax.random.key(0), ()).shape[-1]

    def init(num_envs):
        return {"noise": jnp.zeros((num_envs, count)), "age": jnp.full((num_envs,), hold, jnp.int32)}

    def act(state: SACState, obs, memory, keys, features=None):
        k_noise, k_sample = jnp.moveaxis(jax.vmap(jax.random.split)(keys), 1, 0)
        fresh = memory["age"] >= hold
        drawn = jax.vmap(lambda k: policy.weight_noise(k, ()))(k_noise)
        noise = jnp.where(fresh[:, None], drawn, memory["noise"])
        action = sample_each(policy, state.policy_params, obs, k_sample, features, noise)[0]
        age = jnp.where(fresh, 1, memory["age"] + 1)
        return action, {"noise": noise, "age": age}, ()

    def act_deterministic(state: SACState, obs, memory):
        return (*policy.mode(state.policy_params, obs), memory)

    return Memory(init=init, act=act, act_deterministic=act_deterministic)
