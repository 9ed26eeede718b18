"""PPO's training loop as pure functions (purejaxrl style): ``make_train(env, config)``.

One ``iteration(state) = update(*collect(state))`` is the algorithm:

1. ``collect``: ``rollout_length`` vectorised steps of ``num_envs`` auto-resetting envs with
   the current stochastic policy, then GAE advantages (normalised over the batch) and value
   targets, bootstrapping from V(next_obs) after a time-limit truncation but not after a
   true terminal (``composer.onpolicy.make_collect``, TRPO's rollout too);
2. ``update``: ``update_epochs`` passes over the batch, each shuffled into
   ``num_minibatches`` minibatches, one Adam step per minibatch on
   -L^CLIP + value_cost * L^VF - entropy_cost * H, the policy's and the value function's
   parameters in one optimiser (the PPO paper's combined objective, eq. 9), the old
   log-densities those of the policy that collected the batch;
3. the observation normaliser absorbs the rollout's observations, last, so everything in
   an iteration sees observations normalised the same way.

``evaluate`` runs ``composer.training.make_evaluation`` on the deterministic action
clip(mean), so PPO reports the figures every other method does. Every piece is jittable and
vmappable over seeds: ``jax.jit(jax.vmap(trainer.train))(keys)`` trains several seeds in one
program, where brax's PPO (``experiments/brax_ppo.py``) trains one seed per program.

Where this differs from brax's PPO at the settings Table 1's brax rows use: the policy is a
Gaussian with a state-independent log-std whose sample is clipped to [-1, 1] for the env
(brax: a tanh-squashed Gaussian whose scale the network outputs, softplus), advantages are
computed once per batch with the value function that collected it and normalised over the
batch (brax: recomputed per minibatch, normalised per minibatch), and gradients may be
clipped by their global norm (``max_grad_norm``; off by default, as brax's).
"""

from __future__ import annotations

import dataclasses
from typing import Any, NamedTuple, Optional

import jax
import jax.numpy as jnp
import optax

from composer import onpolicy
from composer.distributions import diag_gaussian_entropy, diag_gaussian_log_prob
from composer.onpolicy import GaussianPolicy, RunningStats, ValueFunction, init_stats, update_stats
from composer.ppo import losses


@dataclasses.dataclass(frozen=True)
class PPOConfig:
    # A batch of num_envs * rollout_length = 1,024 env steps per iteration, the paper's Table 4
    # batch (1000) for its PPO; 32 envs x 32 steps and 4 minibatches x 4 epochs are the
    # settings brax's PPO was tuned to on Pusher (experiments/brax_ppo.PPOConfig, with its
    # records): its batch_size 8 x num_minibatches 4 x unroll 32 is this batch.
    num_envs: int = 32
    rollout_length: int = 32
    num_minibatches: int = 4  # of batch / 4 = 256 samples each
    update_epochs: int = 4  # passes over the batch per iteration (brax's num_updates_per_batch)
    iterations: int = 1000  # ~1M env steps at the default batch
    learning_rate: float = 1e-3  # Adam; brax's tuned value (3e-4 did worse there)
    max_grad_norm: Optional[float] = None  # clip of the global gradient norm; None: no clip
    clip_epsilon: float = 0.3  # brax's default (the PPO paper's best was 0.2)
    value_cost: float = 0.5  # c1 of the PPO paper's eq. 9 (brax's 0.5 too)
    entropy_cost: float = 1e-3  # c2; brax's tuned value
    discount: float = 0.99  # the paper's gamma
    gae_lambda: float = 0.95  # the PPO paper's MuJoCo value
    reward_scale: float = 1.0  # multiplies the rewards advantages and targets see (brax's tuned 1)
    # policy MLP; brax's PPO rows ran 4 x 64 (PPOConfig.hidden) with its default value MLP, 5 x 256
    hidden: tuple[int, ...] = (64, 64, 64, 64)
    value_hidden: tuple[int, ...] = (256, 256, 256, 256, 256)
    activation: str = "tanh"  # between hidden layers: tanh learnt where ReLU did not (brax_ppo.PPOConfig)
    # the initial standard deviation exp(init_log_std) = 1, the action range's half-width
    init_log_std: float = 0.0
    normalize_observations: bool = True  # by running statistics, clipped to +-observation_clip std
    observation_clip: float = 10.0
    # deterministic evaluation episodes after each iteration of ``train``: a cheap curve (a run
    # compared with the other methods passes train.eval_episodes)
    eval_episodes: int = 16
    episode_length: Optional[int] = None  # None: the scene's own


class PPOState(NamedTuple):
    params: Any  # {"policy": ..., "value": ...}: one optimiser over both
    opt_state: Any
    obs_stats: RunningStats
    env_state: Any  # num_envs auto-resetting envs, leading axis envs
    key: jax.Array
    env_steps: jax.Array  # summed over the envs
    iteration: jax.Array


PPOTrainer = onpolicy.Trainer  # (its state a PPOState)


def check(config: PPOConfig) -> None:
    """Refuses a setting out of its range, in one line naming it (before anything is built)."""
    onpolicy.check_common(config, "ppo", ("num_envs", "rollout_length", "num_minibatches", "update_epochs",
                                          "iterations", "learning_rate", "eval_episodes", "observation_clip",
                                          "reward_scale"))
    if not 0.0 < config.clip_epsilon < 1.0:
        raise ValueError(f"ppo.clip_epsilon must lie in (0, 1), got {config.clip_epsilon!r}")
    for name in ("value_cost", "entropy_cost"):
        if getattr(config, name) < 0:
            raise ValueError(f"ppo.{name} must be >= 0, got {getattr(config, name)!r}")
    if config.max_grad_norm is not None and not config.max_grad_norm > 0:
        raise ValueError(f"ppo.max_grad_norm must be None or positive, got {config.max_grad_norm!r}")
    for name in ("hidden", "value_hidden"):
        if not getattr(config, name) or min(getattr(config, name)) < 1:
            raise ValueError(f"ppo.{name} must be one or more positive layer widths, got {getattr(config, name)!r}")
    batch = config.num_envs * config.rollout_length
    if batch % config.num_minibatches:
        raise ValueError(f"ppo.num_minibatches ({config.num_minibatches}) must divide num_envs * rollout_length "
                         f"({batch})")


def make_train(env, config: PPOConfig, eval_env=None) -> PPOTrainer:
    """The pieces of one PPO trial on ``env`` (a brax-style scene, actions in [-1, 1]);
    ``eval_env`` (by default ``env``) is the scene that ``evaluate`` runs."""
    check(config)
    episode_length = config.episode_length or getattr(env, "episode_length", 1000)
    obs_size, action_size = env.observation_size, env.action_size
    policy = GaussianPolicy(action_size, tuple(config.hidden), config.init_log_std, config.activation)
    value = ValueFunction(tuple(config.value_hidden), config.activation)
    collector = onpolicy.make_collect(
        env, policy, value, num_envs=config.num_envs, rollout_length=config.rollout_length,
        episode_length=episode_length, discount=config.discount, gae_lambda=config.gae_lambda,
        normalize_observations=config.normalize_observations, observation_clip=config.observation_clip,
        reward_scale=config.reward_scale)
    batch, normalize = collector.batch, collector.normalize
    minibatch = batch // config.num_minibatches
    adam = optax.adam(config.learning_rate)
    optimizer = adam if config.max_grad_norm is None else optax.chain(optax.clip_by_global_norm(config.max_grad_norm),
                                                                      adam)
    eval_env = env if eval_env is None else eval_env

    def init(key) -> PPOState:
        k_policy, k_value, k_env, key = jax.random.split(key, 4)
        dummy = jnp.zeros((1, obs_size))
        params = {"policy": policy.init(k_policy, dummy), "value": value.init(k_value, dummy)}
        return PPOState(params=params, opt_state=optimizer.init(params), obs_stats=init_stats(obs_size),
                        env_state=collector.reset(jax.random.split(k_env, config.num_envs)), key=key,
                        env_steps=jnp.zeros((), jnp.int32), iteration=jnp.zeros((), jnp.int32))

    def act_deterministic(state: PPOState, obs):
        mean, _ = policy.apply(state.params["policy"], normalize(state.obs_stats, obs))
        return jnp.clip(mean, -1.0, 1.0), {}

    def loss(params, sample):
        mean, log_std = policy.apply(params["policy"], sample["obs"])
        log_prob = diag_gaussian_log_prob(sample["u"], mean, log_std)
        surrogate = losses.clipped_surrogate(log_prob, sample["old_log_prob"], sample["advantages"],
                                             config.clip_epsilon)
        value_loss = losses.value_loss(value.apply(params["value"], sample["obs"]), sample["targets"])
        entropy = jnp.mean(diag_gaussian_entropy(log_std))
        total = -surrogate + config.value_cost * value_loss - config.entropy_cost * entropy
        return total, {"surrogate": surrogate, "value_loss": value_loss, "entropy": entropy,
                       "approx_kl": losses.approx_kl(log_prob, sample["old_log_prob"]),
                       "clip_fraction": losses.clip_fraction(log_prob, sample["old_log_prob"], config.clip_epsilon)}

    def minibatch_step(carry, sample):
        params, opt_state = carry
        (_, figures), grads = jax.value_and_grad(loss, has_aux=True)(params, sample)
        updates, opt_state = optimizer.update(grads, opt_state, params)
        figures["gradient_norm"] = optax.tree.norm(grads)
        return (optax.apply_updates(params, updates), opt_state), figures

    def collect(state: PPOState):
        """The rollout and its batch (``composer.onpolicy.make_collect``)."""
        key, k_rollout = jax.random.split(state.key)
        env_state, data = collector.collect(state.params["policy"], state.params["value"], state.obs_stats,
                                            state.env_state, k_rollout)
        return state._replace(env_state=env_state, key=key, env_steps=state.env_steps + batch), data

    def update(state: PPOState, data):
        """The epochs of minibatch steps on ``collect``'s batch, then the normaliser."""
        key, k_shuffle = jax.random.split(state.key)
        mean, log_std = policy.apply(state.params["policy"], data["obs"])
        samples = {"obs": data["obs"], "u": data["u"], "advantages": data["advantages"], "targets": data["targets"],
                   "old_log_prob": diag_gaussian_log_prob(data["u"], mean, log_std)}

        def epoch(carry, k):
            order = jax.random.permutation(k, batch).reshape(config.num_minibatches, minibatch)
            return jax.lax.scan(minibatch_step, carry, jax.tree.map(lambda x: x[order], samples))

        (params, opt_state), figures = jax.lax.scan(epoch, (state.params, state.opt_state),
                                                    jax.random.split(k_shuffle, config.update_epochs))
        stats = update_stats(state.obs_stats, data["raw_obs"]) if config.normalize_observations else state.obs_stats
        _, new_log_std = policy.apply(params["policy"], data["obs"][:1])
        metrics = {k: jnp.mean(v[-1]) for k, v in figures.items()}  # over the last epoch's minibatches
        metrics.update(
            env_steps=state.env_steps, iteration=state.iteration + 1,
            policy_std=jnp.mean(jnp.exp(new_log_std)), value_mean=jnp.mean(data["values"]),
            reward=data["reward"], episodes=data["episodes"], train_return=data["train_return"],
        )
        new_state = state._replace(params=params, opt_state=opt_state, obs_stats=stats, key=key,
                                   iteration=state.iteration + 1)
        return new_state, metrics

    return onpolicy.assemble(init=init, collect=collect, update=update, act_deterministic=act_deterministic,
                             policy=policy, value=value, collector=collector, eval_env=eval_env,
                             iterations=config.iterations, eval_episodes=config.eval_episodes)
