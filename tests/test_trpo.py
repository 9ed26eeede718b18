"""TRPO (composer.trpo): its pure pieces against hand computations and independent
formulas, one iteration on the point mass checked from the outside, vmap over seeds and
determinism, and learning the point-mass task.

The point mass runs through the trainer's pieces (init, collect, update, evaluate: jitted
and vmapped over two seeds), compiled once and shared by the one-iteration test and the
learning test; ``jax.vmap(train)`` runs on a pure-JAX stand-in scene, which compiles in
a fraction of the time MJX takes on two CPU cores. Everything else is small array code.
"""

from __future__ import annotations

import dataclasses
import math
import time

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from brax.envs.base import Env, State
from jax.flatten_util import ravel_pytree

from composer.distributions import diag_gaussian_entropy, diag_gaussian_kl, diag_gaussian_log_prob
from composer.onpolicy import GaussianPolicy, gae, init_stats, normalize_advantages, update_stats
from composer.trpo import TRPOConfig, losses, make_train

# The point mass (episodes of 50 steps, goal 5 away, success within 1 ends the episode):
# 16 envs x 50 steps = 800 env steps per iteration, 40 iterations = 32k steps, small
# networks; the paper's trust region (max_kl 0.01) and the other defaults.
LEARN = TRPOConfig(num_envs=16, rollout_length=50, iterations=40, hidden=(32, 32), value_epochs=10,
                   value_minibatches=4, eval_episodes=16)
STEPS = LEARN.num_envs * LEARN.rollout_length
KL_TOLERANCE = 1e-4  # relative, for float32 recomputations of a KL the line search bounded


def seeds(*ids):
    return jnp.stack([jax.random.key(i) for i in ids])


def finite(tree):
    return all(np.all(np.isfinite(np.asarray(x))) for x in jax.tree.leaves(tree))


# ---- GAE ---------------------------------------------------------------------------------------


def test_gae_matches_hand_computation():
    # Env 0: a terminal at t=1 (no bootstrap from next_values[1] = 9, recursion cut), a time-limit
    # truncation at t=3 (bootstraps from V(next_obs) = 7, recursion cut), the rollout's end at
    # t=4 (bootstraps from 3). Env 1: no episode ends. discount 0.9, lambda 0.8 (product 0.72).
    rewards = np.array([[1, 1], [2, 1], [3, 1], [4, 1], [5, 1]], np.float32)
    values = np.array([[0.5, 0], [1.0, 0], [1.5, 0], [2.0, 0], [2.5, 0]], np.float32)
    next_values = np.array([[1.0, 0], [9.0, 0], [2.0, 0], [7.0, 0], [3.0, 0]], np.float32)
    terminals = np.array([[0, 0], [1, 0], [0, 0], [0, 0], [0, 0]], np.float32)
    dones = np.array([[0, 0], [1, 0], [0, 0], [1, 0], [0, 0]], np.float32)
    adv, ret = gae(rewards, values, next_values, terminals, dones, 0.9, 0.8)
    # env 0: deltas 1 + .9*1 - .5 = 1.4 | 2 - 1 = 1 | 3 + .9*2 - 1.5 = 3.3 | 4 + .9*7 - 2 = 8.3 | 5 + .9*3 - 2.5 = 5.2
    # A: 1.4 + .72*1 = 2.12 | 1 | 3.3 + .72*8.3 = 9.276 | 8.3 | 5.2
    # env 1: every delta is 1; A_4 = 1, A_3 = 1.72, A_2 = 2.2384, A_1 = 2.611648, A_0 = 2.88038656
    expected = np.array([[2.12, 2.88038656], [1.0, 2.611648], [9.276, 2.2384], [8.3, 1.72], [5.2, 1.0]])
    np.testing.assert_allclose(adv, expected, rtol=1e-5)
    np.testing.assert_allclose(ret, expected + values, rtol=1e-5)
    # lambda = 0: one-step TD errors; lambda = 1 without episode ends: the discounted return
    # plus the discounted bootstrap, minus V
    adv0, _ = gae(rewards, values, next_values, terminals, dones, 0.9, 0.0)
    np.testing.assert_allclose(adv0[:, 0], [1.4, 1.0, 3.3, 8.3, 5.2], rtol=1e-5)
    _, ret1 = gae(rewards[:, 1:], values[:, 1:], next_values[:, 1:], terminals[:, 1:], dones[:, 1:], 0.9,
                         1.0)
    np.testing.assert_allclose(ret1[0, 0], sum(0.9**k for k in range(5)), rtol=1e-5)


def test_normalize_advantages():
    adv = normalize_advantages(jnp.array([1.0, 2.0, 3.0, 10.0]))
    np.testing.assert_allclose([float(jnp.mean(adv)), float(jnp.std(adv))], [0.0, 1.0], atol=1e-6)
    assert np.all(np.diff(np.asarray(adv)) > 0)  # an affine map with positive slope


# ---- Gaussians and the surrogate ----------------------------------------------------------------


def test_gaussian_kl_entropy_and_log_prob_against_numerical_integration():
    mean_p, log_std_p = jnp.array([0.0, 0.3]), jnp.log(jnp.array([1.0, 0.5]))
    mean_q, log_std_q = jnp.array([1.0, -0.2]), jnp.log(jnp.array([2.0, 0.7]))
    # dim 0 by hand: log 2 + (1 + 1) / 8 - 1/2
    kl0 = diag_gaussian_kl(mean_p[:1], log_std_p[:1], mean_q[:1], log_std_q[:1])
    np.testing.assert_allclose(kl0, math.log(2.0) + 0.25 - 0.5, rtol=1e-6)
    grid = np.linspace(-12, 12, 200001)
    dx = grid[1] - grid[0]

    def density(x, m, s):
        return np.exp(-0.5 * ((x - m) / s) ** 2) / (s * math.sqrt(2 * math.pi))

    kl_num, ent_num = 0.0, 0.0
    for i in range(2):
        p = density(grid, float(mean_p[i]), float(np.exp(log_std_p[i])))
        q = density(grid, float(mean_q[i]), float(np.exp(log_std_q[i])))
        kl_num += np.sum(p * (np.log(p + 1e-300) - np.log(q + 1e-300))) * dx
        ent_num += -np.sum(p * np.log(p + 1e-300)) * dx
    np.testing.assert_allclose(diag_gaussian_kl(mean_p, log_std_p, mean_q, log_std_q), kl_num, rtol=1e-4)
    np.testing.assert_allclose(diag_gaussian_kl(mean_p, log_std_p, mean_p, log_std_p), 0.0, atol=1e-7)
    np.testing.assert_allclose(diag_gaussian_entropy(log_std_p), ent_num, rtol=1e-4)
    u = jnp.array([0.4, -0.1])
    by_hand = sum(math.log(density(float(u[i]), float(mean_p[i]), float(np.exp(log_std_p[i])))) for i in range(2))
    np.testing.assert_allclose(diag_gaussian_log_prob(u, mean_p, log_std_p), by_hand, rtol=1e-6)


def test_surrogate_is_the_importance_weighted_advantage():
    log_prob = jnp.log(jnp.array([2.0, 0.5, 1.0]))
    adv = jnp.array([1.0, -2.0, 3.0])
    # (2 * 1 + 0.5 * -2 + 1 * 3) / 3
    np.testing.assert_allclose(losses.surrogate(log_prob, jnp.zeros(3), adv), 4.0 / 3.0, rtol=1e-6)
    # at the old policy: the mean advantage, and d/d log_prob = A / n (the policy gradient's weights)
    value, grad = jax.value_and_grad(losses.surrogate)(jnp.zeros(3), jnp.zeros(3), adv)
    np.testing.assert_allclose(value, 2.0 / 3.0, rtol=1e-6)
    np.testing.assert_allclose(grad, adv / 3.0, rtol=1e-6)


# ---- conjugate gradient, the Fisher-vector product, the natural step --------------------------------


def test_conjugate_gradient_solves_a_random_spd_system():
    rng = np.random.default_rng(0)
    m = rng.normal(size=(5, 5))
    a = (m @ m.T + 0.5 * np.eye(5)).astype(np.float32)
    b = rng.normal(size=5).astype(np.float32)
    exact = np.linalg.solve(a.astype(np.float64), b.astype(np.float64))
    result = losses.conjugate_gradient(lambda v: jnp.asarray(a) @ v, jnp.asarray(b), iterations=10)
    np.testing.assert_allclose(result.x, exact, atol=1e-4 * max(1.0, np.abs(exact).max()))
    np.testing.assert_allclose(result.ax, a @ np.asarray(result.x), atol=1e-4)  # A x, tracked without a product
    assert int(result.iterations) <= 10
    zero = losses.conjugate_gradient(lambda v: jnp.asarray(a) @ v, jnp.zeros(5), iterations=10)
    assert np.all(np.asarray(zero.x) == 0.0) and int(zero.iterations) == 0  # no 0/0 on a zero right-hand side


@jax.jit
def fisher_problem(v):
    """A small Gaussian policy at perturbed parameters theta0 on 6 observations, its mean KL
    (old distribution fixed at theta0), and what the test compares, in one program."""
    policy = GaussianPolicy(action_size=2, hidden=(4,), init_log_std=-0.3)
    obs = jax.random.normal(jax.random.key(1), (6, 3))
    flat, unravel = ravel_pytree(policy.init(jax.random.key(2), obs[:1]))
    theta0 = flat + 0.3 * jax.random.normal(jax.random.key(3), flat.shape)  # a mean that depends on obs
    old_mean, old_log_std = policy.apply(unravel(theta0), obs)

    def mean_kl(theta):
        mean, log_std = policy.apply(unravel(theta), obs)
        return jnp.mean(diag_gaussian_kl(old_mean, old_log_std, mean, log_std))

    v = v[: flat.size]
    hessian = jax.hessian(mean_kl)(theta0)
    # the Fisher information of the Gaussian policy, from the Jacobians of its mean and
    # log-std: mean over states of J_mu^T diag(1/sigma^2) J_mu + 2 J_logstd^T J_logstd
    j_mean, j_log_std = jax.jacobian(lambda th: policy.apply(unravel(th), obs))(theta0)  # (6, 2, P) each
    inv_var = jnp.exp(-2.0 * old_log_std)
    fisher = (jnp.einsum("sap,sa,saq->pq", j_mean, inv_var, j_mean)
              + 2.0 * jnp.einsum("sap,saq->pq", j_log_std, j_log_std)) / obs.shape[0]
    return {
        "v": v, "hessian_v": hessian @ v, "fisher_v": fisher @ v, "kl_gradient": jax.grad(mean_kl)(theta0),
        "product": losses.fisher_vector_product(mean_kl, theta0, damping=0.0)(v),
        "damped": losses.fisher_vector_product(mean_kl, theta0, damping=0.1)(v),
        "parameters": jnp.asarray(flat.size),
    }


def test_fisher_vector_product_is_the_hessian_of_the_mean_kl_times_a_vector():
    out = jax.device_get(fisher_problem(jax.random.normal(jax.random.key(4), (64,))))
    assert out["parameters"] == 3 * 4 + 4 + 4 * 2 + 2 + 2  # two dense layers and the log-std
    np.testing.assert_allclose(out["kl_gradient"], 0.0, atol=1e-6)  # theta0 minimises the KL
    np.testing.assert_allclose(out["product"], out["hessian_v"], rtol=1e-4, atol=1e-6)
    np.testing.assert_allclose(out["damped"], out["hessian_v"] + 0.1 * out["v"], rtol=1e-4, atol=1e-6)
    np.testing.assert_allclose(out["product"], out["fisher_v"], rtol=1e-4, atol=1e-6)
    assert np.abs(out["product"]).max() > 1e-2  # not a trivially zero product


def test_natural_step_fills_the_quadratic_trust_region():
    a = jnp.array([[2.0, 0.5], [0.5, 1.0]])
    g = jnp.array([1.0, -2.0])
    s = jnp.linalg.solve(a, g)
    step = losses.natural_step(g, s, a @ s, max_kl=0.01)
    np.testing.assert_allclose(0.5 * step.full_step @ a @ step.full_step, 0.01, rtol=1e-5)
    np.testing.assert_allclose(step.quadratic_kl, 0.01, rtol=1e-5)
    np.testing.assert_allclose(step.expected_improvement, jnp.sqrt(2 * 0.01 * g @ s), rtol=1e-5)
    np.testing.assert_allclose(step.full_step / jnp.linalg.norm(step.full_step), s / jnp.linalg.norm(s), rtol=1e-5)
    zero = losses.natural_step(jnp.zeros(2), jnp.zeros(2), jnp.zeros(2), max_kl=0.01)
    assert np.all(np.asarray(zero.full_step) == 0.0)  # no NaN from a zero gradient


# ---- the line search ----------------------------------------------------------------------------


def test_line_search_shrinks_a_step_that_breaks_the_kl_bound():
    # surrogate theta_0 (every step along +x improves), KL 0.5 |theta|^2: the full step has KL
    # 0.08, half of it 0.02, a quarter 0.005 <= 0.01
    evaluate = lambda th: (th[0], 0.5 * jnp.sum(th**2))  # noqa: E731
    out = losses.line_search(evaluate, jnp.zeros(2), jnp.array([0.4, 0.0]), max_kl=0.01, steps=10, shrink=0.5)
    assert bool(out.accepted)
    np.testing.assert_allclose(out.params, [0.1, 0.0], rtol=1e-6)
    np.testing.assert_allclose([out.fraction, out.kl, out.improvement], [0.25, 0.005, 0.1], rtol=1e-5)
    assert int(out.tries) == 3


def test_line_search_backtracks_until_the_surrogate_improves():
    # f(x) = x - 10 x^2 falls at x = 1, 1/2, 1/4, 1/8 and first rises at x = 1/16
    evaluate = lambda th: (th[0] - 10.0 * th[0] ** 2, jnp.zeros(()))  # noqa: E731
    out = losses.line_search(evaluate, jnp.zeros(1), jnp.ones(1), max_kl=0.01, steps=10, shrink=0.5)
    assert bool(out.accepted) and int(out.tries) == 5
    np.testing.assert_allclose(out.params, [1 / 16], rtol=1e-6)
    np.testing.assert_allclose(out.improvement, 1 / 16 - 10 / 256, rtol=1e-5)


def test_line_search_keeps_the_old_parameters_when_no_step_improves():
    old = jnp.array([0.3, -0.7])
    worse = lambda th: (-th[0], jnp.zeros(()))  # noqa: E731  every step along +x lowers the surrogate
    out = losses.line_search(worse, old, jnp.array([1.0, 0.0]), max_kl=0.01, steps=10, shrink=0.5)
    assert not bool(out.accepted) and int(out.tries) == 10
    assert np.array_equal(np.asarray(out.params), np.asarray(old))
    assert float(out.improvement) == 0.0 and float(out.kl) == 0.0 and float(out.fraction) == 0.0
    # an improving step whose KL is not finite is refused too
    nan_kl = lambda th: (th[0], jnp.nan * th[0])  # noqa: E731
    out = losses.line_search(nan_kl, old, jnp.array([1.0, 0.0]), max_kl=0.01, steps=4, shrink=0.5)
    assert not bool(out.accepted) and np.array_equal(np.asarray(out.params), np.asarray(old))


# ---- the observation normaliser -----------------------------------------------------------------


def test_running_statistics_merge_batches_exactly():
    rng = np.random.default_rng(1)
    a = rng.normal(2.0, 3.0, size=(10, 3)).astype(np.float32)
    b = rng.normal(-1.0, 0.5, size=(7, 3)).astype(np.float32)
    first = update_stats(init_stats(3), jnp.asarray(a))  # the identity start is replaced, not averaged in
    np.testing.assert_allclose(first.mean, a.mean(0), rtol=1e-5)
    np.testing.assert_allclose(first.var, a.var(0), rtol=1e-5)
    both = update_stats(first, jnp.asarray(b))
    whole = np.concatenate([a, b])
    np.testing.assert_allclose(both.mean, whole.mean(0), rtol=1e-5, atol=1e-6)
    np.testing.assert_allclose(both.var, whole.var(0), rtol=1e-5)
    assert float(both.count) == 17


# ---- on the point mass --------------------------------------------------------------------------


@pytest.fixture(scope="module")
def trainer(pointmass):
    assert pointmass.episode_length == 50
    return make_train(pointmass, LEARN)


@pytest.fixture(scope="module")
def learning(trainer):
    """LEARN's run on seeds 0 and 1, as ``train`` does it (the same keys) but iteration by
    iteration through the jitted, seed-vmapped pieces, so that the first iteration can be
    checked from outside: the initial state, the initial policy's evaluation (the key
    ``train`` leaves for it), the first batch, the state after it and its metrics; then the
    per-iteration metrics with their evaluations, stacked (seeds, iterations)."""
    init, evaluate = jax.jit(jax.vmap(trainer.init)), jax.jit(jax.vmap(trainer.evaluate))
    collect, update = jax.jit(jax.vmap(trainer.collect)), jax.jit(jax.vmap(trainer.update))
    keys = seeds(0, 1)
    eval_key = lambda i: jax.vmap(jax.random.fold_in, (0, None))(keys, i)  # noqa: E731
    start = time.perf_counter()
    s0 = init(keys)
    ev0 = evaluate(s0, eval_key(0))
    mid, data = collect(s0)
    state, metrics = update(mid, data)
    metrics.update(evaluate(state, eval_key(1)))
    first = jax.device_get((s0, ev0, data, state, metrics))
    compiled = time.perf_counter() - start
    history = [metrics]
    start = time.perf_counter()
    for i in range(2, LEARN.iterations + 1):
        state, metrics = update(*collect(state))
        metrics.update(evaluate(state, eval_key(i)))
        history.append(metrics)
    history = jax.device_get(jax.tree.map(lambda *xs: jnp.stack(xs, axis=1), *history))
    seconds = time.perf_counter() - start
    print(f"\npoint mass: compile and first iteration {compiled:.1f} s, "
          f"{LEARN.iterations - 1} more iterations {seconds:.1f} s (2 seeds)")
    return first, history, jax.device_get(state), compiled + seconds


def test_one_iteration_on_the_point_mass(trainer, learning):
    (s0, ev0, data, s1, m1), _, _, _ = learning
    assert finite(m1) and finite(ev0) and finite(data)
    for seed in range(2):
        pick = lambda t: jax.tree.map(lambda x: x[seed], t)  # noqa: E731
        before, after, batch, metrics = pick(s0), pick(s1), pick(data), pick(m1)
        # env steps and the normaliser: one rollout of num_envs x rollout_length
        assert int(after.env_steps) == int(metrics["env_steps"]) == STEPS and int(after.iteration) == 1
        assert batch["obs"].shape == (STEPS, trainer.eval_env.observation_size)
        assert batch["u"].shape == (STEPS, trainer.eval_env.action_size)
        assert float(after.obs_stats.count) == STEPS
        np.testing.assert_allclose(after.obs_stats.mean, batch["raw_obs"].mean(0), rtol=1e-4, atol=1e-5)
        np.testing.assert_allclose(after.obs_stats.var, batch["raw_obs"].var(0), rtol=1e-3, atol=1e-5)
        # the first rollout ran under the identity normaliser (no statistics yet)
        np.testing.assert_allclose(batch["obs"], np.clip(batch["raw_obs"], -10, 10), atol=1e-6)
        np.testing.assert_allclose([batch["advantages"].mean(), batch["advantages"].std()], [0, 1], atol=1e-4)
        assert float(metrics["episodes"]) >= LEARN.num_envs  # 50 steps of 50-step episodes: each env ended one
        assert np.abs(batch["u"]).max() > 1.0  # the Gaussian's samples leave [-1, 1] (clipped for the env only)

        # The step was accepted, and recomputed here from the two states' policies on the batch
        # its KL is within the trust region and the surrogate improved as reported.
        assert metrics["accepted"] == 1.0
        assert 0 < metrics["kl"] <= LEARN.max_kl
        mean0, log_std0 = trainer.policy.apply(before.policy_params, batch["obs"])
        mean1, log_std1 = trainer.policy.apply(after.policy_params, batch["obs"])
        kl = float(jnp.mean(diag_gaussian_kl(mean0, log_std0, mean1, log_std1)))
        assert kl <= LEARN.max_kl * (1 + KL_TOLERANCE)
        np.testing.assert_allclose(kl, metrics["kl"], rtol=1e-3)
        ratio = jnp.exp(diag_gaussian_log_prob(batch["u"], mean1, log_std1)
                        - diag_gaussian_log_prob(batch["u"], mean0, log_std0))
        improvement = float(jnp.mean(ratio * batch["advantages"]) - jnp.mean(batch["advantages"]))
        assert improvement > 0
        np.testing.assert_allclose(improvement, metrics["surrogate_improvement"], rtol=1e-2, atol=1e-6)
        # the value fit lowered the value loss on the batch (V starts near 0, the returns do not)
        assert metrics["value_loss"] < metrics["value_loss_before"]
        np.testing.assert_allclose(metrics["entropy"], float(jnp.sum(log_std1[0])) + math.log(2 * math.pi * math.e),
                                   rtol=1e-5)
    # the initial policy's mean is ~0 everywhere (scaled-down last layer): the mass stays near
    # the start, about the goal's distance away at the end of each episode
    assert np.all(ev0["eval_normalized_distance"] > 0.9) and np.all(ev0["eval_success"] == 0)


def test_trpo_learns_the_point_mass(learning):
    (_, ev0, _, _, _), metrics, state, seconds = learning
    assert finite(metrics)
    np.testing.assert_array_equal(metrics["env_steps"], np.tile(STEPS * np.arange(1, LEARN.iterations + 1), (2, 1)))
    accepted = metrics["accepted"] > 0
    assert np.all(metrics["kl"][accepted] <= LEARN.max_kl) and np.all(metrics["surrogate_improvement"][accepted] > 0)
    final = {k: metrics[k][:, -5:].mean(axis=1) for k in ("eval_return", "eval_normalized_distance", "eval_success")}
    print(f"\ninitial: return {ev0['eval_return']}, normalized distance {ev0['eval_normalized_distance']}, "
          f"success {ev0['eval_success']}\nlast 5 iterations: return {final['eval_return']}, normalized distance "
          f"{final['eval_normalized_distance']}, success {final['eval_success']}; "
          f"{int(metrics['env_steps'][0, -1])} env steps per seed, {seconds:.1f} s with compiling (2 seeds); "
          f"steps accepted {accepted.mean():.2f}, entropy {metrics['entropy'][:, 0]} -> {metrics['entropy'][:, -1]}")
    # From staying put (return ~ -25, the goal still ~5 away) to reaching the goal: the episode
    # ends within 1 of it (normalized distance ~ 0.2), return ~ -4.
    assert np.all(final["eval_normalized_distance"] < 0.4)
    assert np.all(final["eval_success"] >= 0.75)
    assert np.all(final["eval_return"] > ev0["eval_return"] + 10.0)


# ---- train under vmap, on a pure-JAX scene --------------------------------------------------------


class Reach(Env):
    """A pure-JAX stand-in for the point mass, so that ``jax.vmap(train)`` compiles in seconds:
    position and goal in the plane, the action moves the position by 0.2 a, reward -distance,
    plus 1 and a terminal within 0.3 of the goal; 20-step episodes (time-limit truncations)."""

    episode_length = 20
    observation_size = 4
    action_size = 2
    backend = "jax"

    def reset(self, rng):
        k_start, k_goal = jax.random.split(rng)
        pos, goal = 0.1 * jax.random.normal(k_start, (2,)), jax.random.uniform(k_goal, (2,), minval=-1, maxval=1)
        distance, zero = jnp.linalg.norm(pos - goal), jnp.zeros(())
        return State(None, jnp.concatenate([pos, goal]), zero, zero, {"distance": distance, "success": zero},
                     {"initial_distance": distance})

    def step(self, state, action):
        pos, goal = state.obs[:2] + 0.2 * jnp.clip(action, -1, 1), state.obs[2:]
        distance = jnp.linalg.norm(pos - goal)
        success = (distance < 0.3).astype(jnp.float32)
        return state.replace(obs=jnp.concatenate([pos, goal]), reward=success - distance, done=success,
                             metrics={"distance": distance, "success": success})


TINY = TRPOConfig(num_envs=4, rollout_length=25, iterations=6, hidden=(8, 8), value_epochs=2, value_minibatches=2,
                  eval_episodes=4)


def test_train_vmaps_over_seeds_and_is_deterministic():
    trainer = make_train(Reach(), TINY)
    run = jax.jit(jax.vmap(trainer.train))
    a = jax.device_get(run(seeds(0, 1)))
    b = jax.device_get(run(seeds(1, 1)))
    (state_a, metrics_a) = a
    steps = TINY.num_envs * TINY.rollout_length
    for name in ("env_steps", "kl", "accepted", "surrogate_improvement", "value_loss", "entropy", "eval_return",
                 "eval_success", "eval_normalized_distance"):
        assert metrics_a[name].shape == (2, TINY.iterations), name
    assert finite(metrics_a) and finite(state_a.policy_params)
    np.testing.assert_array_equal(metrics_a["env_steps"], np.tile(steps * np.arange(1, TINY.iterations + 1), (2, 1)))
    np.testing.assert_array_equal(state_a.env_steps, [steps * TINY.iterations] * 2)
    accepted = metrics_a["accepted"] > 0
    assert accepted.any()
    assert np.all(metrics_a["kl"][accepted] <= TINY.max_kl) and np.all(metrics_a["kl"][accepted] > 0)
    assert np.all(metrics_a["surrogate_improvement"][accepted] > 0)
    assert np.all(metrics_a["kl"][~accepted] == 0)
    # different seeds, different runs
    assert not np.allclose(metrics_a["eval_return"][0], metrics_a["eval_return"][1])
    assert any(not np.array_equal(x[0], x[1]) for x in jax.tree.leaves(state_a.policy_params))
    # the same seed twice (in another call, and in the other position of the vmapped batch)
    # gives bit-identical states and metrics
    for x, y, z in zip(host_leaves(a, 1), host_leaves(b, 0), host_leaves(b, 1)):
        assert np.array_equal(x, y, equal_nan=True) and np.array_equal(y, z, equal_nan=True)


def host_leaves(tree, i):
    """Row ``i`` of every leaf as a numpy array (PRNG keys as their raw data)."""
    def host(x):
        if jnp.issubdtype(x.dtype, jax.dtypes.prng_key):
            x = jax.random.key_data(x)
        return np.asarray(x[i])

    return [host(x) for x in jax.tree.leaves(tree)]


@pytest.mark.parametrize("field, value", [("line_search_shrink", 1.0), ("max_kl", 0.0), ("gae_lambda", 1.5),
                                          ("value_minibatches", 1000), ("activation", "sigmoid"),
                                          ("episode_length", 0), ("cg_iterations", 0)])
def test_make_train_refuses_a_config_that_cannot_work(field, value):
    with pytest.raises(ValueError, match=field if field != "value_minibatches" else "smaller than"):
        make_train(Reach(), dataclasses.replace(TINY, **{field: value}))
