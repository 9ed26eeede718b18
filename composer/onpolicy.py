"""What the on-policy learners (``composer.trpo``, ``composer.ppo``) share, beside the replay
loop of ``composer.training``: their networks, the observation normaliser, the rollout of
auto-resetting envs and the GAE batch it becomes.

- ``GaussianPolicy`` (an MLP mean and one state-independent log-std per action dimension,
  the policies of the TRPO and PPO papers' continuous-control experiments) and
  ``ValueFunction`` (a state-value MLP), tanh or ReLU between hidden layers;
- ``RunningStats`` with ``init_stats`` / ``update_stats``: a running mean and variance of
  observations (Chan et al.'s parallel merge), and ``normalize``;
- ``gae`` and ``normalize_advantages``: generalized advantage estimates (Schulman et al. 2016);
- ``make_collect``: ``rollout_length`` vectorised steps of ``num_envs`` auto-resetting envs
  with the current stochastic policy (the env sees the sample clipped to [-1, 1]; densities
  are of the unclipped sample), flattened into the batch a policy update learns from;
- ``assemble``: a learner's ``init``, ``collect`` and ``update`` made a ``Trainer``, with the
  evaluation every learner shares (``composer.training.make_evaluation``) and ``train``.

Everything is a pure function of arrays and parameters, so it jits and vmaps over seeds.
Weights start from flax's lecun-normal (not orthogonal: a batched QR under vmap over seeds
has deadlocked XLA:CPU here, see ``composer.networks.BiLSTMEncoder``); the policy's last
layer is scaled down 100x so that the initial mean is ~0 in every state and the initial
policy is close to N(0, exp(init_log_std)^2) everywhere (Andrychowicz et al. 2021, "What
matters in on-policy RL"), who also found tanh the better activation for on-policy methods.
"""

from __future__ import annotations

from typing import Any, Callable, NamedTuple, Sequence

import flax.linen as nn
import jax
import jax.numpy as jnp

from composer.training import make_evaluation
from composer.types import Learner
from envs_mjx.wrappers import EpisodeAutoReset

ACTIVATIONS = {"relu": nn.relu, "tanh": jnp.tanh}


# ---- networks ------------------------------------------------------------------------------------


class MLP(nn.Module):
    """Dense layers with ``activation`` (a key of ACTIVATIONS) between them, none after the last."""

    layers: Sequence[int]
    last_scale: float = 1.0  # variance scale of the last layer's initial weights
    activation: str = "tanh"

    @nn.compact
    def __call__(self, x):
        for width in self.layers[:-1]:
            x = ACTIVATIONS[self.activation](nn.Dense(width)(x))
        last = nn.initializers.variance_scaling(self.last_scale, "fan_in", "truncated_normal")
        return nn.Dense(self.layers[-1], kernel_init=last)(x)


class GaussianPolicy(nn.Module):
    """``obs -> (mean, log_std)``, both (..., action_size); log_std is one learned parameter
    vector broadcast over the batch."""

    action_size: int
    hidden: Sequence[int] = (64, 64)
    init_log_std: float = 0.0
    activation: str = "tanh"

    @nn.compact
    def __call__(self, obs):
        mean = MLP(tuple(self.hidden) + (self.action_size,), last_scale=1e-4, activation=self.activation,
                   name="mean")(obs)
        log_std = self.param("log_std", nn.initializers.constant(self.init_log_std), (self.action_size,))
        return mean, jnp.broadcast_to(log_std, mean.shape)


class ValueFunction(nn.Module):
    """``obs -> V(obs)``, shape (...)."""

    hidden: Sequence[int] = (64, 64)
    activation: str = "tanh"

    @nn.compact
    def __call__(self, obs):
        return MLP(tuple(self.hidden) + (1,), activation=self.activation, name="value")(obs)[..., 0]


# ---- the observation normaliser ------------------------------------------------------------------


class RunningStats(NamedTuple):
    """Running mean and (population) variance of observations, merged batch by batch."""

    mean: jax.Array
    var: jax.Array
    count: jax.Array


def init_stats(size: int) -> RunningStats:
    # count 0: the first batch's own statistics replace these (identity) ones
    return RunningStats(jnp.zeros(size), jnp.ones(size), jnp.zeros(()))


def update_stats(stats: RunningStats, batch: jax.Array) -> RunningStats:
    """Merges a (K, D) batch into the statistics (Chan et al.'s parallel update)."""
    n = jnp.asarray(batch.shape[0], jnp.float32)
    mean_b = jnp.mean(batch, axis=0)
    var_b = jnp.var(batch, axis=0)
    total = stats.count + n
    delta = mean_b - stats.mean
    mean = stats.mean + delta * n / total
    m2 = stats.var * stats.count + var_b * n + delta**2 * stats.count * n / total
    return RunningStats(mean, m2 / total, total)


def normalize(stats: RunningStats, obs, clip: float):
    """``obs`` in standard deviations from the running mean, clipped to +-``clip``."""
    z = (obs - stats.mean) / jnp.sqrt(stats.var + 1e-8)
    return jnp.clip(z, -clip, clip)


# ---- advantages ----------------------------------------------------------------------------------


def gae(rewards, values, next_values, terminals, dones, discount: float, lam: float):
    """Generalized advantage estimates and value targets over a time-major rollout.

    All arrays have shape (T, ...): ``rewards[t]`` the reward of step t, ``values[t]`` =
    V(s_t), ``next_values[t]`` = V(s'_t) of the observation that step t *reached* (before
    any auto-reset), ``terminals[t]`` = 1 where step t ended its episode in a true terminal
    state, ``dones[t]`` = 1 where step t ended its episode for any reason (terminal or time
    limit). So

        delta_t = r_t + discount * (1 - terminal_t) * V(s'_t) - V(s_t)
        A_t     = delta_t + discount * lam * (1 - done_t) * A_{t+1},   A_T = 0

    A time-limit truncation (done, not terminal) still bootstraps from V(s'_t), since the
    state it reached has a future the limit only cut off; a terminal does not. Either way
    the recursion stops at the episode's end: A_{t+1} belongs to the next episode. The last
    step of the rollout bootstraps through delta_{T-1} from V(s'_{T-1}).

    Returns ``(advantages, returns)`` with ``returns = advantages + values`` (the
    TD(lambda) targets the value function regresses to).
    """
    not_terminal = 1.0 - terminals
    not_done = 1.0 - dones
    deltas = rewards + discount * not_terminal * next_values - values

    def back(next_advantage, step):
        delta, go_on = step
        advantage = delta + discount * lam * go_on * next_advantage
        return advantage, advantage

    _, advantages = jax.lax.scan(back, jnp.zeros_like(deltas[0]), (deltas, not_done), reverse=True)
    return advantages, advantages + values


def normalize_advantages(advantages, eps: float = 1e-8):
    """Zero mean and unit standard deviation over the whole batch (common practice: it makes
    the surrogate's scale, and so the policy step's, independent of the reward's)."""
    return (advantages - jnp.mean(advantages)) / (jnp.std(advantages) + eps)


# ---- the rollout and its batch -------------------------------------------------------------------


class Collector(NamedTuple):
    reset: Callable  # (keys (num_envs,)) -> env states
    # (policy_params, value_params, obs_stats, env_state, key) -> (env_state, batch dict)
    collect: Callable
    normalize: Callable  # (obs_stats, obs) -> what the networks see
    batch: int  # env steps per collect, summed over the envs
    episode_length: int


def make_collect(env, policy: GaussianPolicy, value: ValueFunction, *, num_envs: int, rollout_length: int,
                 episode_length: int, discount: float, gae_lambda: float, normalize_observations: bool,
                 observation_clip: float, reward_scale: float = 1.0) -> Collector:
    """The rollout of ``num_envs`` auto-resetting copies of ``env`` and the batch it becomes.

    ``collect`` runs ``rollout_length`` vectorised steps with the stochastic policy, then
    computes GAE advantages (normalised over the batch) and value targets with the value
    parameters it was given, bootstrapping from V(next_obs) after a time-limit truncation
    but not after a true terminal. ``reward_scale`` multiplies the rewards the advantages
    and targets see (the figures reported, ``reward`` and ``train_return``, stay unscaled).
    The batch, flattened over time and envs (time-major): normalised ``obs``, ``raw_obs``
    (for the normaliser), unclipped samples ``u``, ``advantages``, ``targets``, ``values``
    (V(obs) before any update); and the rollout's ``reward`` (mean per step), ``episodes``
    (that ended) and ``train_return`` (their mean return, 0 if none).
    """
    wrapped = EpisodeAutoReset(env, episode_length)
    reset_all, step_all = jax.vmap(wrapped.reset), jax.vmap(wrapped.step)
    batch = num_envs * rollout_length

    def normalized(stats: RunningStats, obs):
        return normalize(stats, obs, observation_clip) if normalize_observations else obs

    def run_envs(policy_params, stats, env_state, key):
        def step(env_state, k):
            mean, log_std = policy.apply(policy_params, normalized(stats, env_state.obs))
            u = mean + jnp.exp(log_std) * jax.random.normal(k, mean.shape)
            nxt = step_all(env_state, jnp.clip(u, -1.0, 1.0))  # the env sees the clipped action
            record = {
                "obs": env_state.obs, "u": u, "reward": nxt.reward, "done": nxt.done,
                "truncation": nxt.info["truncation"], "next_obs": nxt.info["next_obs"],
                "episode_return": nxt.info["episode_return"],
            }
            return nxt, record

        return jax.lax.scan(step, env_state, jax.random.split(key, rollout_length))

    def collect(policy_params, value_params, stats, env_state, key):
        env_state, traj = run_envs(policy_params, stats, env_state, key)  # (T, N, ...)
        obs = normalized(stats, traj["obs"])
        values = value.apply(value_params, obs)
        next_values = value.apply(value_params, normalized(stats, traj["next_obs"]))
        terminals = traj["done"] * (1.0 - traj["truncation"])  # ended, and not by the time limit
        advantages, targets = gae(traj["reward"] * reward_scale, values, next_values, terminals, traj["done"],
                                  discount, gae_lambda)
        flat = lambda x: x.reshape((batch,) + x.shape[2:])  # noqa: E731
        episodes = jnp.sum(traj["done"])
        out = {
            "obs": flat(obs), "raw_obs": flat(traj["obs"]), "u": flat(traj["u"]),
            "advantages": normalize_advantages(flat(advantages)), "targets": flat(targets),
            "values": flat(values),
            "reward": jnp.mean(traj["reward"]), "episodes": episodes,
            "train_return": jnp.sum(traj["done"] * traj["episode_return"]) / jnp.maximum(episodes, 1.0),
        }
        return env_state, out

    return Collector(reset=reset_all, collect=collect, normalize=normalized, batch=batch,
                     episode_length=episode_length)


# ---- settings ------------------------------------------------------------------------------------


def check_common(config, section: str, positive: Sequence[str]) -> None:
    """The range checks every on-policy learner's config shares, each refusal one line naming
    ``section.field``: ``positive`` fields above 0, discount and GAE lambda in [0, 1], a known
    activation, and an episode length that is None or positive."""
    for name in positive:
        if not getattr(config, name) > 0:
            raise ValueError(f"{section}.{name} must be positive, got {getattr(config, name)!r}")
    for name in ("discount", "gae_lambda"):
        if not 0.0 <= getattr(config, name) <= 1.0:
            raise ValueError(f"{section}.{name} must lie in [0, 1], got {getattr(config, name)!r}")
    if config.activation not in ACTIVATIONS:
        raise ValueError(f"{section}.activation must be one of {', '.join(ACTIVATIONS)}, got {config.activation!r}")
    if config.episode_length is not None and config.episode_length < 1:
        raise ValueError(f"{section}.episode_length must be None or positive, got {config.episode_length!r}")


# ---- the trainer ---------------------------------------------------------------------------------


class Trainer(NamedTuple):
    init: Callable  # (key) -> the learner's state (with an ``iteration`` count)
    iteration: Callable  # (state) -> (state, metrics)
    evaluate: Callable  # (state, key) -> dict of eval_* figures
    train: Callable  # (key) -> (final state, metrics stacked over iterations)
    # iteration = update(*collect(state)), the two halves apart for tests and diagnostics:
    collect: Callable  # (state) -> (state with the envs advanced, batch dict)
    update: Callable  # (state, batch) -> (state, metrics)
    act_deterministic: Callable  # (state, obs) -> (clip(mean), {})
    rollout: Callable  # (state, reset_keys) -> (final, traj): make_evaluation's rollout_from
    policy: GaussianPolicy  # flax modules, applied to normalised observations
    value: ValueFunction
    steps_per_iteration: int  # env steps per iteration, summed over the envs
    episode_length: int
    eval_env: Any


def assemble(*, init: Callable, collect: Callable, update: Callable, act_deterministic: Callable,
             policy: GaussianPolicy, value: ValueFunction, collector: Collector, eval_env, iterations: int,
             eval_episodes: int) -> Trainer:
    """The trainer of a learner's pieces: ``iteration = update(*collect(state))``; ``evaluate``
    runs ``eval_episodes`` deterministic episodes of ``act_deterministic`` on ``eval_env``
    (``composer.training.make_evaluation``, as for every learner); ``train(key)`` is
    ``init(key)`` then ``iterations`` iterations, each followed by ``evaluate`` with the key
    ``fold_in(key, i)`` (i = 1, 2, ...: ``fold_in(key, 0)`` is left for an evaluation of the
    initial policy, ``evaluate(init(key), fold_in(key, 0))``)."""

    def iteration(state):
        return update(*collect(state))

    evaluation_learner = Learner(init=None, act=None, act_deterministic=act_deterministic, update=None)
    rollout_from, evaluate = make_evaluation(eval_env, evaluation_learner, collector.episode_length, eval_episodes)

    def train(key):
        def one(state, _):
            state, metrics = iteration(state)
            metrics.update(evaluate(state, jax.random.fold_in(key, state.iteration)))
            return state, metrics

        return jax.lax.scan(one, init(key), None, length=iterations)

    return Trainer(init=init, iteration=iteration, evaluate=evaluate, train=train, collect=collect, update=update,
                   act_deterministic=act_deterministic, rollout=rollout_from, policy=policy, value=value,
                   steps_per_iteration=collector.batch, episode_length=collector.episode_length, eval_env=eval_env)
