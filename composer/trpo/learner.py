"""TRPO's training loop as pure functions (purejaxrl style): ``make_train(env, config)``.

One ``iteration(state) = update(*collect(state))`` is the algorithm, ``collect`` steps 1
and 2, ``update`` steps 3 to 5:

1. collect ``rollout_length`` vectorised steps of ``num_envs`` auto-resetting envs with the
   current stochastic policy (``EpisodeAutoReset``: fresh starts, ``truncation`` and the
   pre-reset ``next_obs`` in ``info``);
2. GAE advantages and value targets, bootstrapping from V(next_obs) after a time-limit
   truncation but not after a true terminal, then advantages normalised over the batch;
3. one natural-gradient step of the policy: g = grad of the surrogate, s ~ F^-1 g by
   conjugate gradient on Fisher-vector products (the Hessian of the mean KL, damped), the
   full step sqrt(2 max_kl / s^T F s) s, and a backtracking line search that accepts only a
   step improving the surrogate with mean KL <= max_kl, else keeps the old policy;
4. regression of V to the targets with Adam over shuffled minibatches;
5. the observation normaliser absorbs the rollout's observations.

The normaliser is updated last, so everything within an iteration (acting, the old and new
policies' densities, the KL, the value targets) sees observations normalised the same way;
the next rollout then uses the new statistics. ``evaluate`` runs
``composer.training.make_evaluation`` on the deterministic action clip(mean), so TRPO
reports the same figures as the replay learners. Every piece is jittable and vmappable
over seeds: ``jax.jit(jax.vmap(trainer.train))(keys)``.
"""

from __future__ import annotations

import dataclasses
from typing import Any, NamedTuple, Optional

import jax
import jax.numpy as jnp
import optax
from jax.flatten_util import ravel_pytree

from composer import onpolicy
from composer.distributions import diag_gaussian_entropy, diag_gaussian_kl, diag_gaussian_log_prob
from composer.onpolicy import GaussianPolicy, RunningStats, ValueFunction, init_stats, update_stats
from composer.trpo import losses


@dataclasses.dataclass(frozen=True)
class TRPOConfig:
    # Batch per iteration = num_envs * rollout_length = 1024 env steps: the paper's Table 4
    # gives its TRPO a batch of 1000. Vectorised envs make more envs cheaper than longer
    # rollouts on an accelerator; GAE bootstraps from V where a rollout cuts an episode.
    num_envs: int = 32
    rollout_length: int = 32  # vectorised steps per env per iteration
    iterations: int = 1000  # ~1M env steps at the default batch, a usual MuJoCo budget
    discount: float = 0.99  # the paper's gamma for locomotion; the usual default
    # GAE's lambda (Schulman et al. 2016 found 0.92-0.98 best with TRPO on locomotion)
    gae_lambda: float = 0.97
    max_kl: float = 0.01  # the trust region's delta: the paper's value for its robot tasks
    cg_iterations: int = 10  # the paper's value: a few CG steps approximate F^-1 g well enough
    # Tikhonov damping of the Fisher matrix, relative to normalised advantages (common
    # practice, 0.1; the paper does not state one)
    cg_damping: float = 0.1
    line_search_steps: int = 10  # backtracking tries: the smallest is shrink^9 ~ 0.002 of the step
    line_search_shrink: float = 0.5  # halve the step each try
    value_learning_rate: float = 1e-3  # Adam; common practice for the value net of TRPO
    # 10 epochs x 8 minibatches = 80 Adam steps per iteration, about the 80 full-batch
    # value steps of common TRPO implementations, on minibatches of 512 at the default batch
    value_epochs: int = 10
    value_minibatches: int = 8
    hidden: tuple[int, ...] = (64, 64)  # policy and value MLPs: the usual TRPO/PPO size
    # between hidden layers. The paper's Table 4 says ReLU; tanh is the default because it
    # learnt faster: on tests/test_trpo.py's point mass (2 seeds x 32k env steps) TRPO with
    # ReLU ended at normalized distances 0.69 and 0.87, with tanh about 0.17 (CPU, this code).
    # At Table 1's sizes the gap is smaller (results/*_trpo_tuning.md, CPU): point mass 0.172
    # (ReLU) against 0.169 (tanh), Pusher 0.378 +- 0.140 against 0.275 +- 0.073.
    activation: str = "tanh"
    # the policy's initial standard deviation exp(init_log_std) = 1, the action range's
    # half-width: broad exploration at first, TRPO then narrows it within the trust region
    init_log_std: float = 0.0
    # Observations normalised by a running mean and variance kept in the state, updated from
    # each rollout (common practice for MuJoCo tasks; not in the paper), clipped to
    # +-observation_clip standard deviations against outliers.
    normalize_observations: bool = True
    observation_clip: float = 10.0
    # deterministic evaluation episodes after each iteration: a cheap per-iteration curve (a
    # run meant to be compared with the replay learners should pass train.eval_episodes)
    eval_episodes: int = 16
    episode_length: Optional[int] = None  # None: the scene's own


class TRPOState(NamedTuple):
    policy_params: Any
    value_params: Any
    value_opt: Any
    obs_stats: RunningStats
    env_state: Any  # num_envs auto-resetting envs, leading axis envs
    key: jax.Array
    env_steps: jax.Array  # summed over the envs
    iteration: jax.Array


TRPOTrainer = onpolicy.Trainer  # (its state a TRPOState)


def check(config: TRPOConfig) -> None:
    """Refuses a setting out of its range, in one line naming it (before anything is built)."""
    onpolicy.check_common(config, "trpo", ("num_envs", "rollout_length", "iterations", "cg_iterations",
                                           "line_search_steps", "value_epochs", "value_minibatches", "eval_episodes",
                                           "max_kl", "value_learning_rate", "observation_clip"))
    if not 0.0 < config.line_search_shrink < 1.0:
        raise ValueError(f"trpo.line_search_shrink must lie in (0, 1), got {config.line_search_shrink!r}")
    if config.cg_damping < 0:
        raise ValueError(f"trpo.cg_damping must be >= 0, got {config.cg_damping!r}")


def make_train(env, config: TRPOConfig, eval_env=None) -> TRPOTrainer:
    """The pieces of one TRPO trial on ``env`` (a brax-style scene, actions in [-1, 1]);
    ``eval_env`` (by default ``env``) is the scene that ``evaluate`` runs."""
    check(config)
    episode_length = config.episode_length or getattr(env, "episode_length", 1000)
    obs_size, action_size = env.observation_size, env.action_size
    policy = GaussianPolicy(action_size, tuple(config.hidden), config.init_log_std, config.activation)
    value = ValueFunction(tuple(config.hidden), config.activation)
    collector = onpolicy.make_collect(
        env, policy, value, num_envs=config.num_envs, rollout_length=config.rollout_length,
        episode_length=episode_length, discount=config.discount, gae_lambda=config.gae_lambda,
        normalize_observations=config.normalize_observations, observation_clip=config.observation_clip)
    n, batch, normalize = config.num_envs, collector.batch, collector.normalize
    # each value epoch shuffles the batch into value_minibatches equal parts (a remainder of
    # fewer than value_minibatches samples is left out of that epoch)
    minibatch = batch // config.value_minibatches
    if minibatch < 1:
        raise ValueError(f"num_envs * rollout_length = {batch} is smaller than value_minibatches "
                         f"= {config.value_minibatches}")
    value_optimizer = optax.adam(config.value_learning_rate)
    eval_env = env if eval_env is None else eval_env

    def init(key) -> TRPOState:
        k_policy, k_value, k_env, key = jax.random.split(key, 4)
        dummy = jnp.zeros((1, obs_size))
        policy_params = policy.init(k_policy, dummy)
        value_params = value.init(k_value, dummy)
        return TRPOState(
            policy_params=policy_params, value_params=value_params, value_opt=value_optimizer.init(value_params),
            obs_stats=init_stats(obs_size), env_state=collector.reset(jax.random.split(k_env, n)), key=key,
            env_steps=jnp.zeros((), jnp.int32), iteration=jnp.zeros((), jnp.int32),
        )

    def act_deterministic(state: TRPOState, obs):
        mean, _ = policy.apply(state.policy_params, normalize(state.obs_stats, obs))
        return jnp.clip(mean, -1.0, 1.0), {}

    # ---- 3. the policy step -------------------------------------------------------------
    def policy_step(params, obs, u, advantages):
        flat, unravel = ravel_pytree(params)
        old_mean, old_log_std = jax.lax.stop_gradient(policy.apply(params, obs))
        old_log_prob = diag_gaussian_log_prob(u, old_mean, old_log_std)

        def surrogate(theta):
            mean, log_std = policy.apply(unravel(theta), obs)
            return losses.surrogate(diag_gaussian_log_prob(u, mean, log_std), old_log_prob, advantages)

        def mean_kl(theta):
            mean, log_std = policy.apply(unravel(theta), obs)
            return jnp.mean(diag_gaussian_kl(old_mean, old_log_std, mean, log_std))

        base, gradient = jax.value_and_grad(surrogate)(flat)
        fvp = losses.fisher_vector_product(mean_kl, flat, config.cg_damping)
        cg = losses.conjugate_gradient(fvp, gradient, config.cg_iterations)
        step = losses.natural_step(gradient, cg.x, cg.ax, config.max_kl)
        search = losses.line_search(lambda theta: (surrogate(theta), mean_kl(theta)), flat, step.full_step,
                                    config.max_kl, config.line_search_steps, config.line_search_shrink, base)
        metrics = {
            "kl": search.kl, "accepted": search.accepted.astype(jnp.float32),
            "surrogate_improvement": search.improvement, "expected_improvement": step.expected_improvement,
            "step_fraction": search.fraction, "line_search_tries": search.tries,
            "gradient_norm": jnp.linalg.norm(gradient), "cg_residual": cg.residual,
        }
        return unravel(search.params), metrics

    # ---- 4. the value regression --------------------------------------------------------
    def value_loss(params, obs, targets):
        return 0.5 * jnp.mean((value.apply(params, obs) - targets) ** 2)

    def fit_value(params, opt_state, obs, targets, key):
        def epoch(carry, k):
            order = jax.random.permutation(k, batch)[: minibatch * config.value_minibatches]

            def one(carry, idx):
                params, opt_state = carry
                loss, grads = jax.value_and_grad(value_loss)(params, obs[idx], targets[idx])
                updates, opt_state = value_optimizer.update(grads, opt_state, params)
                return (optax.apply_updates(params, updates), opt_state), loss

            return jax.lax.scan(one, carry, order.reshape(config.value_minibatches, minibatch))

        (params, opt_state), minibatch_losses = jax.lax.scan(
            epoch, (params, opt_state), jax.random.split(key, config.value_epochs))
        return params, opt_state, minibatch_losses

    def collect(state: TRPOState):
        """Steps 1 and 2: the rollout, then the batch the update learns from (flattened over
        time and envs, time-major): normalised ``obs``, unclipped samples ``u``, normalised
        ``advantages``, value ``targets``, ``values`` (V(obs) before the update) and
        ``raw_obs`` (for the normaliser); and the rollout's ``reward`` (mean per step),
        ``episodes`` (that ended) and ``train_return`` (their mean return, 0 if none)."""
        key, k_rollout = jax.random.split(state.key)
        env_state, out = collector.collect(state.policy_params, state.value_params, state.obs_stats, state.env_state,
                                           k_rollout)
        return state._replace(env_state=env_state, key=key, env_steps=state.env_steps + batch), out

    def update(state: TRPOState, data):
        """Steps 3 to 5 on ``collect``'s batch: the policy step, the value fit, the normaliser."""
        key, k_value = jax.random.split(state.key)
        obs, targets = data["obs"], data["targets"]
        policy_params, metrics = policy_step(state.policy_params, obs, data["u"], data["advantages"])
        value_before = value_loss(state.value_params, obs, targets)
        value_params, value_opt, minibatch_losses = fit_value(state.value_params, state.value_opt, obs, targets,
                                                              k_value)
        stats = update_stats(state.obs_stats, data["raw_obs"]) if config.normalize_observations else state.obs_stats

        _, log_std = policy.apply(policy_params, obs[:1])
        metrics.update(
            env_steps=state.env_steps,
            iteration=state.iteration + 1,
            value_loss=jnp.mean(minibatch_losses[-1]),  # over the last epoch's minibatches
            value_loss_before=value_before,  # on the whole batch, before this iteration's fit
            entropy=diag_gaussian_entropy(log_std[0]),  # of the updated policy (the unclipped Gaussian)
            policy_std=jnp.mean(jnp.exp(log_std)),
            value_mean=jnp.mean(data["values"]),
            reward=data["reward"], episodes=data["episodes"], train_return=data["train_return"],
        )
        new_state = state._replace(policy_params=policy_params, value_params=value_params, value_opt=value_opt,
                                   obs_stats=stats, key=key, iteration=state.iteration + 1)
        return new_state, metrics

    return onpolicy.assemble(init=init, collect=collect, update=update, act_deterministic=act_deterministic,
                             policy=policy, value=value, collector=collector, eval_env=eval_env,
                             iterations=config.iterations, eval_episodes=config.eval_episodes)
