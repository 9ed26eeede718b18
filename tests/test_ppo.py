"""PPO (composer.ppo) and the on-policy pieces it shares with TRPO (composer.onpolicy): the
losses against hand computations and independent formulas, under jit and vmap; one update
checked from the outside; ``jax.vmap(train)`` over seeds, determinism and learning, on the
pure-JAX stand-in scene of tests/test_trpo.py (it compiles in seconds where MJX takes minutes
on two CPU cores); and the settings it refuses.
"""

from __future__ import annotations

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from composer import onpolicy
from composer.distributions import diag_gaussian_kl, diag_gaussian_log_prob
from composer.ppo import PPOConfig, losses, make_train
from tests.test_trpo import Reach, finite, host_leaves, seeds

TINY = PPOConfig(num_envs=4, rollout_length=20, num_minibatches=2, update_epochs=2, iterations=4, hidden=(8, 8),
                 value_hidden=(8, 8), eval_episodes=4)
# Reach learns within a few thousand steps: 8 envs x 20 steps = 160 env steps per iteration
LEARN = PPOConfig(num_envs=8, rollout_length=20, iterations=60, hidden=(32, 32), value_hidden=(32, 32),
                  eval_episodes=8)


# ---- the losses --------------------------------------------------------------------------------


def test_clipped_surrogate_matches_hand_computation():
    # ratios 0.5, 1.0, 1.5, 1.5, 0.5 with eps 0.2:
    #   A=+2, r=0.5: min(1.0, 0.8*2=1.6) = 1.0  (the unclipped term is the smaller)
    #   A=-1, r=1.0: -1
    #   A=+1, r=1.5: min(1.5, 1.2) = 1.2       (clipped: no gain from moving further)
    #   A=-2, r=1.5: min(-3, -2.4) = -3        (unclipped: a worse action made likelier is penalised in full)
    #   A=-1, r=0.5: min(-0.5, -0.8) = -0.8    (clipped)
    ratio = jnp.array([0.5, 1.0, 1.5, 1.5, 0.5])
    advantages = jnp.array([2.0, -1.0, 1.0, -2.0, -1.0])
    old = jnp.array([0.3, -1.0, 2.0, 0.0, 1.0])
    value = losses.clipped_surrogate(old + jnp.log(ratio), old, advantages, 0.2)
    np.testing.assert_allclose(value, np.mean([1.0, -1.0, 1.2, -3.0, -0.8]), rtol=1e-6)
    np.testing.assert_allclose(losses.clip_fraction(old + jnp.log(ratio), old, 0.2), 4 / 5)


def test_clipped_surrogate_gives_no_gradient_past_the_clip_in_the_advantages_favour():
    old = jnp.zeros(4)
    advantages = jnp.array([1.0, 1.0, -1.0, -1.0])
    log_ratio = jnp.log(jnp.array([1.5, 1.1, 0.5, 0.9]))  # past, within, past, within the clip of 0.2
    grad = jax.grad(lambda lp: losses.clipped_surrogate(lp, old, advantages, 0.2))(log_ratio)
    # d/d log_prob of r A / n is r A / n where unclipped; zero where clipped
    np.testing.assert_allclose(grad, [0.0, 1.1 / 4, 0.0, -0.9 / 4], rtol=1e-6)
    # at ratio 1 (the first minibatch step) L^CLIP is the plain surrogate, with its gradient
    grad1 = jax.grad(lambda lp: losses.clipped_surrogate(lp, old, advantages, 0.2))(old)
    np.testing.assert_allclose(grad1, advantages / 4, rtol=1e-6)


def test_approx_kl_estimates_the_gaussian_kl_from_old_policy_samples():
    mean_p, log_std_p = jnp.array([0.2, -0.4]), jnp.array([0.0, -0.3])
    mean_q, log_std_q = jnp.array([0.35, -0.3]), jnp.array([-0.1, -0.2])
    u = mean_p + jnp.exp(log_std_p) * jax.random.normal(jax.random.key(0), (200_000, 2))
    old = diag_gaussian_log_prob(u, mean_p, log_std_p)
    new = diag_gaussian_log_prob(u, mean_q, log_std_q)
    exact = float(diag_gaussian_kl(mean_p, log_std_p, mean_q, log_std_q))
    np.testing.assert_allclose(losses.approx_kl(new, old), exact, rtol=0.03)
    assert float(losses.approx_kl(old, old)) == 0.0
    # every term is non-negative, so even a few samples never give a negative estimate
    assert float(losses.approx_kl(new[:3], old[:3])) >= 0.0


def test_losses_jit_and_vmap_agree_with_the_plain_calls():
    key_a, key_b, key_c = jax.random.split(jax.random.key(1), 3)
    lp, old = jax.random.normal(key_a, (3, 16)) * 0.3, jax.random.normal(key_b, (3, 16)) * 0.3
    adv = jax.random.normal(key_c, (3, 16))
    batched = jax.jit(jax.vmap(lambda a, b, c: (losses.clipped_surrogate(a, b, c, 0.2), losses.approx_kl(a, b),
                                                losses.clip_fraction(a, b, 0.2), losses.value_loss(a, c))))
    out = batched(lp, old, adv)
    for i in range(3):
        expected = (losses.clipped_surrogate(lp[i], old[i], adv[i], 0.2), losses.approx_kl(lp[i], old[i]),
                    losses.clip_fraction(lp[i], old[i], 0.2), losses.value_loss(lp[i], adv[i]))
        for got, want in zip(out, expected):
            np.testing.assert_allclose(got[i], want, rtol=1e-5, atol=1e-7)
    np.testing.assert_allclose(losses.value_loss(jnp.array([1.0, 3.0]), jnp.array([0.0, 1.0])), 0.5 * (1 + 4) / 2)


# ---- the shared rollout ------------------------------------------------------------------------


def test_collect_scales_the_rewards_its_targets_see_but_not_the_figures_it_reports():
    env = Reach()
    policy, value = onpolicy.GaussianPolicy(2, (8,)), onpolicy.ValueFunction((8,))
    dummy = jnp.zeros((1, 4))
    policy_params = policy.init(jax.random.key(0), dummy)
    zero_value = jax.tree.map(jnp.zeros_like, value.init(jax.random.key(1), dummy))  # V = 0 everywhere
    common = dict(num_envs=3, rollout_length=30, episode_length=20, discount=0.9, gae_lambda=0.8,
                  normalize_observations=False, observation_clip=10.0)
    plain = onpolicy.make_collect(env, policy, value, **common)
    doubled = onpolicy.make_collect(env, policy, value, reward_scale=2.0, **common)
    envs = plain.reset(jax.random.split(jax.random.key(2), 3))
    stats = onpolicy.init_stats(4)
    _, a = plain.collect(policy_params, zero_value, stats, envs, jax.random.key(3))
    _, b = doubled.collect(policy_params, zero_value, stats, envs, jax.random.key(3))
    # with V = 0 the GAE targets are linear in the rewards; normalised advantages do not change
    np.testing.assert_allclose(b["targets"], 2.0 * a["targets"], rtol=1e-6)
    np.testing.assert_allclose(b["advantages"], a["advantages"], rtol=1e-5, atol=1e-6)
    for name in ("reward", "train_return", "episodes"):
        np.testing.assert_array_equal(a[name], b[name])
    assert a["obs"].shape == (90, 4) and a["u"].shape == (90, 2) and float(a["episodes"]) >= 3  # 30 steps > 20


# ---- one update, from the outside --------------------------------------------------------------


def test_one_update_moves_the_policy_a_little_and_fits_the_value_function():
    trainer = make_train(Reach(), TINY)
    state = trainer.init(jax.random.key(0))
    collected, batch = jax.jit(trainer.collect)(state)
    new, metrics = jax.jit(trainer.update)(collected, batch)
    assert collected.env_steps == trainer.steps_per_iteration == 80 and new.iteration == 1
    assert finite(metrics) and finite(new.params)
    # the update changed both networks, and the optimiser counted 2 epochs x 2 minibatches
    for name in ("policy", "value"):
        assert any(not np.array_equal(x, y) for x, y in zip(jax.tree.leaves(state.params[name]),
                                                             jax.tree.leaves(new.params[name])))
    # the policy stayed near the one that collected the batch
    old_mean, old_log_std = trainer.policy.apply(state.params["policy"], batch["obs"])
    mean, log_std = trainer.policy.apply(new.params["policy"], batch["obs"])
    kl = float(jnp.mean(diag_gaussian_kl(old_mean, old_log_std, mean, log_std)))
    assert 0.0 < kl < 0.1
    # the value function's error on the batch's targets fell
    before = losses.value_loss(trainer.value.apply(state.params["value"], batch["obs"]), batch["targets"])
    after = losses.value_loss(trainer.value.apply(new.params["value"], batch["obs"]), batch["targets"])
    assert float(after) < float(before)
    # the normaliser absorbed the rollout last: the batch's observations, once
    assert float(new.obs_stats.count) == 80 and float(collected.obs_stats.count) == 0
    np.testing.assert_allclose(new.obs_stats.mean, np.mean(np.asarray(batch["raw_obs"]), axis=0), rtol=1e-5)


# ---- train under vmap ----------------------------------------------------------------------------


def test_train_vmaps_over_seeds_and_is_deterministic():
    trainer = make_train(Reach(), TINY)
    run = jax.jit(jax.vmap(trainer.train))
    a = jax.device_get(run(seeds(0, 1)))
    b = jax.device_get(run(seeds(1, 1)))
    state_a, metrics_a = a
    steps = TINY.num_envs * TINY.rollout_length
    for name in ("env_steps", "approx_kl", "clip_fraction", "surrogate", "value_loss", "entropy", "eval_return",
                 "eval_success", "eval_normalized_distance"):
        assert metrics_a[name].shape == (2, TINY.iterations), name
    assert finite(metrics_a) and finite(state_a.params)
    np.testing.assert_array_equal(metrics_a["env_steps"], np.tile(steps * np.arange(1, TINY.iterations + 1), (2, 1)))
    np.testing.assert_array_equal(state_a.env_steps, [steps * TINY.iterations] * 2)
    assert not np.allclose(metrics_a["eval_return"][0], metrics_a["eval_return"][1])
    for x, y, z in zip(host_leaves(a, 1), host_leaves(b, 0), host_leaves(b, 1)):
        assert np.array_equal(x, y, equal_nan=True) and np.array_equal(y, z, equal_nan=True)


def test_ppo_learns_to_reach():
    trainer = make_train(Reach(), LEARN)
    keys = seeds(0, 1)
    initial = jax.device_get(jax.jit(jax.vmap(lambda k: trainer.evaluate(trainer.init(k), k)))(keys))
    state, metrics = jax.device_get(jax.jit(jax.vmap(trainer.train))(keys))
    final = {k: v[:, -1] for k, v in metrics.items()}
    # from a policy that mostly wanders (its mean ~0, so the point stays near its start) to one
    # that reaches the goal in every evaluation episode of both seeds
    assert np.all(final["eval_success"] == 1.0) and np.all(initial["eval_success"] < 0.9)
    assert np.all(final["eval_normalized_distance"] < 0.5 * initial["eval_normalized_distance"])
    assert np.all(final["policy_std"] < 1.0)  # it narrowed its exploration as it learnt


@pytest.mark.parametrize("field, value, message", [
    ("num_minibatches", 3, "must divide num_envs \\* rollout_length"),
    ("clip_epsilon", 1.0, "clip_epsilon must lie in"),
    ("entropy_cost", -0.1, "entropy_cost must be >= 0"),
    ("max_grad_norm", 0.0, "max_grad_norm must be None or positive"),
    ("value_hidden", (), "value_hidden must be one or more"),
    ("activation", "sigmoid", "activation must be one of"),
    ("gae_lambda", 1.5, "gae_lambda must lie in"),
    ("discount", -0.1, r"^ppo.discount must lie in \[0, 1\], got -0.1$"),
    ("episode_length", 0, "episode_length must be None or positive"),
    ("num_envs", 0, r"^ppo.num_envs must be positive, got 0$"),
])
def test_make_train_refuses_a_config_that_cannot_work(field, value, message):
    with pytest.raises(ValueError, match=message):
        make_train(Reach(), dataclasses.replace(TINY, **{field: value}))
