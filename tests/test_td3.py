"""TD3's pieces against hand computations (target smoothing, the critic target, the Huber
loss, delayed actor and target updates, exploration noise) and learning a one-step problem
under jit and vmap over seeds."""

from __future__ import annotations

import functools

import jax
import jax.extend.core
import jax.numpy as jnp
import numpy as np
import pytest

from composer.config import TD3Config
from composer.policies import flat_policy
from composer.td3 import TD3State, losses, make_learner
from composer.td3.networks import deterministic_action, make_networks
from conftest import TOY_ACT, TOY_BATCH, TOY_OBS, TOY_TARGET, toy_batch, train_on_toy

OBS, ACT, BATCH, UPDATES = TOY_OBS, TOY_ACT, TOY_BATCH, 800
TARGET_ACTION = TOY_TARGET
CONFIG = TD3Config(hidden=(32, 32), batch_size=BATCH, actor_learning_rate=3e-3, critic_learning_rate=3e-3)


@functools.lru_cache(maxsize=None)
def learner(config=CONFIG):
    return make_learner(flat_policy(ACT, config.hidden), OBS, ACT, config)


@functools.lru_cache(maxsize=None)
def trained():
    return train_on_toy(learner(), UPDATES)


def test_td3_learns_the_one_step_problem_on_every_seed():
    state, metrics, action = trained()
    assert np.all(state.steps == UPDATES)
    q_loss = metrics["q_loss"]
    assert np.all(np.isfinite(q_loss))
    assert np.all(q_loss[:, -20:].mean(axis=1) < 0.05 * q_loss[:, :20].mean(axis=1))
    # near the optimum 0.5 (a deterministic actor sits at its critic's maximum, which the
    # 32-unit critic places within about 0.2 of the true one)...
    np.testing.assert_allclose(action.mean(axis=1), TARGET_ACTION, atol=0.2)
    assert np.all(-np.sum((action - TARGET_ACTION) ** 2, axis=-1) > -0.15)
    assert not np.allclose(action[0], action[1])  # two trials, not one twice
    # ...and at that maximum: the actor ascended Q_1 (its value there is the best on a grid of actions)
    nets = make_networks(flat_policy(ACT, CONFIG.hidden), CONFIG.hidden)
    grid = np.linspace(-1, 1, 81)
    actions = np.stack(np.meshgrid(grid, grid, indexing="ij"), -1).reshape(-1, ACT)
    for seed in range(2):
        one = jax.tree.map(lambda x: x[seed], state)
        q1 = np.asarray(nets.critic.apply(one.q_params, np.zeros((len(actions), OBS)), actions)[0])
        mu = np.asarray(deterministic_action(nets.policy, one.policy_params, np.zeros((1, OBS))))[0]
        at_mu = float(nets.critic.apply(one.q_params, np.zeros((1, OBS)), mu[None])[0, 0])
        assert q1.max() - at_mu < 0.02, (q1.max(), at_mu)


def test_huber_and_squared_td_losses():
    error = jnp.array([-3.0, -0.5, 0.0, 0.5, 2.0])
    np.testing.assert_allclose(losses.td_loss(error, "huber"), [2.5, 0.125, 0.0, 0.125, 1.5])
    np.testing.assert_allclose(losses.td_loss(error, "squared"), [4.5, 0.125, 0.0, 0.125, 2.0])


def _state(seed=0):
    return jax.tree.map(lambda x: x[seed], trained()[0])


def test_target_smoothing_noise_is_clipped_and_actions_stay_in_range():
    nets = make_networks(flat_policy(ACT, CONFIG.hidden), CONFIG.hidden)
    state = learner().init(jax.random.key(9))  # untrained: μ' near 0, where no bound clips the noise
    obs = 0.3 * jax.random.normal(jax.random.key(1), (4096, OBS))
    keys = jax.random.split(jax.random.key(2), 4096)
    mu = deterministic_action(nets.policy, state.target_policy_params, obs)
    noisy = losses.smoothed_target_action(nets, state.target_policy_params, obs, (), keys, noise=0.2, noise_clip=0.5)
    big = losses.smoothed_target_action(nets, state.target_policy_params, obs, (), keys, noise=10.0, noise_clip=0.3)
    assert np.all(np.abs(noisy) <= 1.0) and np.all(np.abs(big) <= 1.0)
    # away from the bounds the noise is what was added: std 0.2, never past the clip
    inside = np.abs(np.asarray(mu)) < 0.2
    assert inside.sum() > 1000
    np.testing.assert_allclose(np.std(np.asarray(noisy - mu)[inside]), 0.2, rtol=0.1)
    assert np.max(np.abs(np.asarray(big - mu)[inside])) <= 0.3 + 1e-6
    assert np.mean(np.isclose(np.abs(np.asarray(big - mu)[inside]), 0.3)) > 0.9  # std 10: nearly all clipped
    zero = losses.smoothed_target_action(nets, state.target_policy_params, obs, (), keys, noise=0.0, noise_clip=0.5)
    np.testing.assert_allclose(zero, mu, atol=1e-6)


def test_critic_target_by_hand():
    """With no smoothing noise: r·scale + γ·d·min(Q'_1, Q'_2)(s', μ'(s')), and the loss is the
    Huber of the twins' errors, summed over the twins, averaged over the batch."""
    nets = make_networks(flat_policy(ACT, CONFIG.hidden), CONFIG.hidden)
    state = _state()
    batch = toy_batch(jax.random.key(5))._replace(discount=jnp.where(jnp.arange(BATCH) % 3 == 0, 0.0, 1.0))
    keys = jax.random.split(jax.random.key(6), BATCH)
    loss, info = losses.critic_loss(state.q_params, state.target_q_params, state.target_policy_params, batch, keys,
                                    nets, 0.9, 2.0, 0.0, 0.5, "huber")
    next_action = np.asarray(flat_policy(ACT, CONFIG.hidden).mode(state.target_policy_params, batch.next_obs)[0])
    q1, q2 = np.asarray(nets.critic.apply(state.target_q_params, batch.next_obs, next_action))
    target = 2.0 * np.asarray(batch.reward) + 0.9 * np.asarray(batch.discount) * np.minimum(q1, q2)
    np.testing.assert_allclose(info["target_mean"], target.mean(), rtol=1e-5)
    q = np.asarray(nets.critic.apply(state.q_params, batch.obs, batch.action))
    err = np.abs(q - target)
    huber = np.where(err <= 1, 0.5 * err**2, err - 0.5)
    np.testing.assert_allclose(loss, huber.sum(axis=0).mean(), rtol=1e-5)
    # weights: a weighted mean, weight 0 drops a transition
    w = jnp.asarray(np.arange(BATCH) % 2, jnp.float32)
    wloss, _ = losses.critic_loss(state.q_params, state.target_q_params, state.target_policy_params, batch, keys,
                                  nets, 0.9, 2.0, 0.0, 0.5, "huber", w)
    np.testing.assert_allclose(wloss, huber.sum(axis=0)[1::2].mean(), rtol=1e-5)


@pytest.mark.parametrize("delay", [2, 3])
def test_actor_and_targets_move_every_delay_th_step_critics_every_step(delay):
    config = TD3Config(hidden=(16, 16), batch_size=BATCH, policy_delay=delay)
    td3 = learner(config)
    update = jax.jit(td3.update)
    state: TD3State = td3.init(jax.random.key(0))
    changed = lambda a, b: any(not np.array_equal(x, y) for x, y in zip(jax.tree.leaves(a), jax.tree.leaves(b)))  # noqa: E731
    for step in range(1, 2 * delay + 1):
        new, _ = update(state, toy_batch(jax.random.key(step)), jax.random.split(jax.random.key(100 + step), BATCH))
        assert changed(new.q_params, state.q_params)
        on = step % delay == 0
        assert changed(new.policy_params, state.policy_params) == on
        assert changed(new.target_policy_params, state.target_policy_params) == on
        assert changed(new.target_q_params, state.target_q_params) == on
        if on:  # targets moved a fraction tau towards the online nets
            jax.tree.map(lambda nt, ot, o: np.testing.assert_allclose(nt - ot, config.tau * (o - ot), rtol=1e-3,
                                                                      atol=1e-7),
                         new.target_q_params, state.target_q_params, new.q_params)
        state = new


@pytest.mark.parametrize("delay", [2, 3])
def test_the_loops_count_gives_the_steps_the_states_own_count_gives(delay):
    """From the run's start (the state's count at 0), update(..., count=i) for the i-th update
    leaves what update(...) leaves, step for step; its actor loss is reported times the delay
    where the actor ran and 0 where it did not (so an epoch's mean is the mean of those that ran)."""
    td3 = learner(TD3Config(hidden=(16, 16), batch_size=BATCH, policy_delay=delay))
    by_state, by_count = jax.jit(td3.update), jax.jit(lambda s, b, k, c: td3.update(s, b, k, count=c))
    state = td3.init(jax.random.key(0))
    for i in range(2 * delay):
        batch, keys = toy_batch(jax.random.key(i)), jax.random.split(jax.random.key(50 + i), BATCH)
        expected, m_state = by_state(state, batch, keys)
        got, m_count = by_count(state, batch, keys, jnp.int32(i))
        jax.tree.map(lambda a, b: np.testing.assert_allclose(a, b, rtol=1e-6, atol=1e-7), got, expected)
        np.testing.assert_allclose(m_count["q_loss"], m_state["q_loss"], rtol=1e-6)
        ran = (i + 1) % delay == 0
        np.testing.assert_allclose(m_count["policy_loss"], delay * m_state["policy_loss"] if ran else 0.0, rtol=1e-5)
        state = expected


def test_under_vmap_over_trials_the_loops_count_skips_the_actor_where_the_states_count_cannot():
    """The trials' states are batched, so a branch on their own count is a select that runs
    the actor every step; the loop's count is not batched, and the actor's pass sits inside a
    real cond (the same matmuls in all, the actor's now in a branch, the critic's outside)."""
    td3 = learner()
    states = jax.vmap(td3.init)(jax.random.split(jax.random.key(1), 2))
    batch = jax.vmap(toy_batch)(jax.random.split(jax.random.key(2), 2))
    keys = jax.vmap(lambda k: jax.random.split(k, BATCH))(jax.random.split(jax.random.key(3), 2))

    def primitives(jaxpr, inside_cond=False):
        """(primitive name, whether it sits inside a cond's branch) for every equation."""
        for eqn in jaxpr.eqns:
            yield eqn.primitive.name, inside_cond
            for sub in jax.extend.core.jaxprs_in_params(eqn.params):
                yield from primitives(sub, inside_cond or eqn.primitive.name == "cond")

    def dots(fn):
        found = list(primitives(jax.make_jaxpr(jax.vmap(fn))(states, batch, keys).jaxpr))
        return (sum(1 for name, inside in found if name == "dot_general" and not inside),
                sum(1 for name, inside in found if name == "dot_general" and inside))

    outside_state, inside_state = dots(lambda s, b, k: td3.update(s, b, k))
    outside_count, inside_count = dots(lambda s, b, k: td3.update(s, b, k, count=jnp.int32(4)))
    assert inside_state == 0 and inside_count > 0
    assert outside_count + inside_count == outside_state  # the same matmuls, the actor's moved into the branch
    assert outside_count < outside_state


def test_exploration_adds_gaussian_noise_of_the_configured_std_under_vmap():
    td3 = learner()
    states = jax.vmap(td3.init)(jax.random.split(jax.random.key(10), 2))  # untrained: μ near 0
    obs = 0.3 * jax.random.normal(jax.random.key(7), (2, 2048, OBS))
    keys = jax.vmap(lambda k: jax.random.split(k, 2048))(jax.random.split(jax.random.key(8), 2))
    explore = jax.jit(jax.vmap(td3.act))(states, obs, keys)
    mu = jax.vmap(lambda s, o: td3.act_deterministic(s, o)[0])(states, obs)
    assert np.all(np.abs(explore) <= 1.0)
    gap = np.asarray(explore - mu)
    inside = np.abs(np.asarray(mu)) < 0.5  # (clipping at ±1 cannot touch these at std 0.1)
    assert inside.sum() > 1000
    np.testing.assert_allclose(np.std(gap[inside]), CONFIG.exploration_noise, rtol=0.05)
    assert abs(np.mean(gap[inside])) < 0.01
    assert not np.allclose(gap[0], gap[1])  # each trial its own noise
