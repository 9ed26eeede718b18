"""SAC's pieces against hand computations: the critic's target, the terminal/truncation
mapping of the loop, the temperature's direction, uniform replay sampling, the attention
score and the evaluation weights."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from brax.envs.base import Env, State
from scipy import stats

from composer import config as C
from composer import replay
from composer.networks import BiLSTMEncoder, CompositeNetwork
from composer.policies import Policy, flat_policy
from composer.sac import losses, make_learner
from composer.sac.networks import SACNetworks
from composer.training import make_train
from composer.types import Transition


class _FixedPolicy:
    """A policy whose sample is known: action = 0.5 * obs[0], log-prob = -obs[0]."""

    @staticmethod
    def as_policy() -> Policy:
        def sample(params, obs, key, features=None):
            return 0.5 * obs[..., :1], -obs[..., 0], {}

        return Policy(init=None, sample=sample, mode=None)


class _LinearCritic:
    """Two heads with known values: Q1 = w1 . [s, a], Q2 = w2 . [s, a]."""

    @staticmethod
    def apply(params, obs, action):
        x = jnp.concatenate([obs, action], axis=-1)
        return jnp.stack([x @ params["w1"], x @ params["w2"]])


def test_critic_target_with_discount_matches_the_hand_computation():
    nets = SACNetworks(policy=_FixedPolicy.as_policy(), critic=_LinearCritic, value=None)
    online = {"w1": jnp.array([1.0, 0.0, 2.0]), "w2": jnp.array([0.0, 1.0, -1.0])}
    target = {"w1": jnp.array([1.0, 1.0, 1.0]), "w2": jnp.array([2.0, 0.0, 0.5])}
    batch = Transition(
        obs=jnp.array([[1.0, 2.0], [0.5, -1.0]]), action=jnp.array([[0.2], [-0.4]]),
        reward=jnp.array([1.0, -2.0]), discount=jnp.array([1.0, 0.0]),  # the second one terminated
        next_obs=jnp.array([[2.0, 1.0], [4.0, 3.0]]),
    )
    alpha, gamma, scale = 0.2, 0.9, 5.0
    loss, _ = losses.critic_loss(online, target, None, alpha, batch, jax.random.split(jax.random.key(0), 2), nets,
                                 gamma, scale)
    # Row 0: a' = 1.0, log pi' = -2; target Q1 = 2 + 1 + 1 = 4, Q2 = 4 + 0 + 0.5 = 4.5; min 4.
    # y0 = 5 * 1 + 0.9 * 1 * (4 - 0.2 * -2) = 5 + 0.9 * 4.4 = 8.96
    # Row 1 terminated: y1 = 5 * -2 = -10, whatever comes next.
    y = np.array([8.96, -10.0])
    q1 = np.array([1.0 + 0.0 + 0.4, 0.5 + 0.0 - 0.8])  # w1 . [s, a]
    q2 = np.array([0.0 + 2.0 - 0.2, 0.0 - 1.0 + 0.4])
    want = 0.5 * np.mean((q1 - y) ** 2 + (q2 - y) ** 2)
    np.testing.assert_allclose(loss, want, rtol=1e-6)


class _Counter(Env):
    """obs = [steps since reset]; reward = that count; the episode really ends at step 3."""

    def reset(self, rng):
        zero = jnp.zeros(())
        return State(pipeline_state=zero, obs=jnp.zeros(1), reward=zero, done=zero, metrics={}, info={})

    def step(self, state, action):
        t = state.pipeline_state + 1.0
        return state.replace(pipeline_state=t, obs=t[None], reward=t, done=(t >= 3).astype(jnp.float32))

    @property
    def observation_size(self):
        return 1

    @property
    def action_size(self):
        return 1

    @property
    def backend(self):
        return "test"


@pytest.mark.parametrize("episode_length,ends", [(5, "terminal"), (2, "time limit")])
def test_a_time_limit_bootstraps_and_a_real_end_does_not(episode_length, ends):
    learner = make_learner(flat_policy(1, (4,)), 1, 1, C.SACConfig(hidden=(4,), batch_size=2))
    config = C.TrainConfig(num_envs=1, steps_per_epoch=1, buffer_size=16, warmup_steps=6,
                           episode_length=episode_length, cache_skill_outputs="off")
    ts = jax.jit(make_train(_Counter(), learner, config, batch_size=2).init)(jax.random.key(0))
    data = jax.tree.map(lambda x: np.asarray(x[:6, 0]), ts.buffer.data)
    if ends == "terminal":  # steps 1, 2, 3 (ends), 1, 2, 3 (ends)
        np.testing.assert_array_equal(data.obs[:, 0], [0, 1, 2, 0, 1, 2])
        np.testing.assert_array_equal(data.next_obs[:, 0], [1, 2, 3, 1, 2, 3])  # before the reset
        np.testing.assert_array_equal(data.discount, [1, 1, 0, 1, 1, 0])
    else:  # cut at 2 steps, before the real end
        np.testing.assert_array_equal(data.obs[:, 0], [0, 1, 0, 1, 0, 1])
        np.testing.assert_array_equal(data.next_obs[:, 0], [1, 2, 1, 2, 1, 2])
        np.testing.assert_array_equal(data.discount, [1, 1, 1, 1, 1, 1])
    np.testing.assert_array_equal(data.reward, data.next_obs[:, 0])


class _DivergingCounter(_Counter):
    """The counter whose physics diverges at step 3, as envs_mjx's scenes say it: the episode
    ends there with its reward and observation zeroed and ``unstable`` set."""

    def reset(self, rng):
        state = super().reset(rng)
        return state.replace(metrics={"unstable": jnp.zeros(())})

    def step(self, state, action):
        state = super().step(state, action)
        unstable = (state.pipeline_state >= 3).astype(jnp.float32)
        return state.replace(obs=state.obs * (1.0 - unstable), reward=state.reward * (1.0 - unstable),
                             metrics={"unstable": unstable})


def test_a_diverged_step_is_stored_as_staying_put_and_bootstraps():
    learner = make_learner(flat_policy(1, (4,)), 1, 1, C.SACConfig(hidden=(4,), batch_size=2))
    config = C.TrainConfig(num_envs=1, steps_per_epoch=1, buffer_size=16, warmup_steps=6,
                           episode_length=5, cache_skill_outputs="off")
    ts = jax.jit(make_train(_DivergingCounter(), learner, config, batch_size=2).init)(jax.random.key(0))
    data = jax.tree.map(lambda x: np.asarray(x[:6, 0]), ts.buffer.data)
    np.testing.assert_array_equal(data.obs[:, 0], [0, 1, 2, 0, 1, 2])  # it still ends the episode
    # not the zeroed observation, nor a terminal: the step back to where it was, with its 0 reward
    np.testing.assert_array_equal(data.next_obs[:, 0], [1, 2, 2, 1, 2, 2])
    np.testing.assert_array_equal(data.discount, [1, 1, 1, 1, 1, 1])
    np.testing.assert_array_equal(data.reward, [1, 2, 0, 1, 2, 0])


@pytest.mark.parametrize("init_log_std_shift,falls", [(0.0, True), (-6.0, False)])
def test_alpha_falls_when_entropy_is_above_target_and_rises_below(init_log_std_shift, falls):
    """A policy of unit pre-squash std (entropy above the target, -|A|) lowers alpha; a very narrow one
    (std e^-6) raises it. (Wider is not higher: tanh piles a very wide Gaussian up at the bounds.)"""
    policy = flat_policy(2, (8,))
    learner = make_learner(policy, 3, 2, C.SACConfig(hidden=(8,), init_alpha=0.5))
    state = learner.init(jax.random.key(0))
    # shift the log-std half of the output layer's bias: the head's last Dense outputs [mean, log_std]
    params = jax.tree_util.tree_map_with_path(
        lambda path, x: x.at[2:].add(init_log_std_shift) if "bias" in jax.tree_util.keystr(path)
        and x.shape == (4,) else x, state.policy_params)
    state = state._replace(policy_params=params)
    batch = Transition(jnp.ones((32, 3)), jnp.zeros((32, 2)), jnp.zeros(32), jnp.ones(32), jnp.ones((32, 3)))
    new, metrics = jax.jit(learner.update)(state, batch, jax.random.split(jax.random.key(1), 32))
    entropy = -float(metrics["log_prob"])
    assert (entropy > -2.0) == falls  # the target entropy is -2
    assert (float(metrics["alpha"]) < 0.5) == falls
    assert float(new.log_alpha) != float(state.log_alpha)


def test_replay_samples_every_filled_slot_equally_often():
    rows, envs, filled = 10, 3, 4
    buffer = replay.init(jnp.zeros(()), rows * envs, envs)
    for r in range(filled + rows):  # wraps around: all rows are filled, the oldest overwritten
        buffer = replay.insert(buffer, jnp.arange(envs, dtype=jnp.float32) + 100.0 * (r % rows))
        if r == filled - 1:
            partial = buffer
    for buf, slots in ((partial, filled * envs), (buffer, rows * envs)):
        draws = np.asarray(jax.jit(lambda k: replay.sample(buf, k, 60_000))(jax.random.key(2)))
        values, counts = np.unique(draws, return_counts=True)
        assert len(values) == slots  # every filled slot, and nothing else
        assert stats.chisquare(counts).pvalue > 1e-3  # uniform


def test_attention_score_is_the_papers_formula():
    net = CompositeNetwork(action_size=2, lstm_units=6, decoder_layers=(5,), attention_units=7)
    obs = jax.random.normal(jax.random.key(0), (4, 3))
    enc = jax.random.normal(jax.random.key(1), (4, 3, 4))  # 3 skills
    params = net.init(jax.random.key(2), obs, enc)
    logits = net.apply(params, obs, enc)["logits"]
    p = params["params"]
    per_f, per_b, last_f, last_b = BiLSTMEncoder(6).apply({"params": p["encoder"]}, enc)
    dense = p["decoder"]["Dense_0"]
    h = jax.nn.relu(jnp.concatenate([obs, last_f, last_b], -1) @ dense["kernel"] + dense["bias"])
    # q_i = W^T tanh(W_f h_i^f + W_b h_i^b + W_d h)
    inner = jnp.tanh(per_f @ p["W_f"]["kernel"] + per_b @ p["W_b"]["kernel"] + (h @ p["W_d"]["kernel"])[:, None])
    want = (inner @ p["W"]["kernel"])[..., 0]
    np.testing.assert_allclose(logits, want, rtol=1e-5, atol=1e-6)


def test_evaluation_weights_are_the_softmax_of_the_scores_over_the_temperature(composite_factory):
    from tests.conftest import TINY_COMPOSITE
    from tests.test_policies import observations

    policy, skills = composite_factory("attention", "paper")
    obs = observations(3)
    params = policy.init(jax.random.key(0), obs)
    _, info = policy.mode(params, obs)
    means, log_stds = skills.distributions(obs[:, :4])
    net = CompositeNetwork(action_size=2, lstm_units=TINY_COMPOSITE.lstm_units,
                           decoder_layers=tuple(TINY_COMPOSITE.decoder_layers),
                           attention_units=TINY_COMPOSITE.attention_units)
    logits = net.apply(params, obs, jnp.concatenate([means, log_stds], -1))["logits"]
    assert TINY_COMPOSITE.temperature == 0.5  # the paper's T
    np.testing.assert_allclose(info["weights"], jax.nn.softmax(logits / 0.5), rtol=1e-5, atol=1e-7)
    assert not np.allclose(info["weights"], 1.0 / len(skills))  # the scores are not all equal


def test_the_fixed_policy_stub_is_what_the_loss_sees():
    """The hand computation above rests on the stub: check it under sample_each's row-vmap."""
    from composer.policies import sample_each

    a, logp, _ = sample_each(_FixedPolicy.as_policy(), None, jnp.array([[2.0, 1.0]]),
                             jax.random.split(jax.random.key(0), 1))
    np.testing.assert_allclose(a, [[1.0]])
    np.testing.assert_allclose(logp, [-2.0])
