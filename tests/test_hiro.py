"""HIRO's goal arithmetic and off-policy correction against hand computations, its acting
through the loop's memory (a goal exactly every c steps, carried in between, afresh at each
episode's start), and the high level's batch against the replay it was drawn from."""

from __future__ import annotations

import dataclasses
import functools

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from composer import config as C
from composer import hiro, replay
from composer.hiro import goals as G
from composer.hiro import learner as hiro_learner
from composer.policies import flat_policy
from composer.training import make_train
from envs_mjx import registry
from experiments.configs import EXPERIMENTS

RANGE = 10.0


def test_goal_carry_and_intrinsic_reward_by_hand_under_jit_and_vmap():
    s, g, s2 = jnp.array([1.0, 2.0]), jnp.array([3.0, -1.0]), jnp.array([1.5, 1.0])
    np.testing.assert_allclose(G.carry_goal(s, g, s2), [2.5, 0.0])  # still points at (4, 1)
    np.testing.assert_allclose(G.intrinsic_reward(s, g, s2), -np.hypot(2.5, 0.0))
    batch = jax.random.normal(jax.random.key(0), (3, 5, 2))
    carried = jax.jit(jax.vmap(G.carry_goal))(*batch)
    np.testing.assert_allclose(carried, batch[0] + batch[1] - batch[2], rtol=1e-6)
    reward = jax.jit(jax.vmap(G.intrinsic_reward))(*batch)
    np.testing.assert_allclose(reward, -np.linalg.norm(batch[0] + batch[1] - batch[2], axis=-1), rtol=1e-6)
    # reaching the goal pays 0, the most there is
    assert float(G.intrinsic_reward(s, g, s + g)) == 0.0


def test_goals_along_a_segment_equal_carrying_step_by_step():
    positions = jax.random.normal(jax.random.key(1), (4, 7, 2)).cumsum(axis=1)  # (B, c, d) paths
    first = jax.random.normal(jax.random.key(2), (4, 2))
    along = np.asarray(G.goals_along(first, positions))
    goal = np.asarray(first)
    for j in range(7):
        np.testing.assert_allclose(along[:, j], goal, rtol=1e-5, atol=1e-5)
        if j < 6:
            goal = np.asarray(G.carry_goal(positions[:, j], goal, positions[:, j + 1]))


def test_candidates_are_the_original_the_achieved_and_clipped_draws():
    original, achieved = jnp.array([9.0, -9.0]), jnp.array([12.0, 1.0])
    cand = np.asarray(G.candidate_goals(jax.random.key(3), original, achieved, 10, RANGE))
    assert cand.shape == (10, 2)
    np.testing.assert_array_equal(cand[0], original)
    np.testing.assert_array_equal(cand[1], [10.0, 1.0])  # clipped to the range
    assert np.all(np.abs(cand) <= RANGE) and len(np.unique(cand[2:, 1])) == 8
    other = np.asarray(G.candidate_goals(jax.random.key(4), original, achieved, 10, RANGE))
    assert not np.allclose(cand[2:], other[2:])
    np.testing.assert_array_equal(G.candidate_goals(jax.random.key(3), original, achieved, 1, RANGE), [original])
    # the draws spread around the achieved displacement with std 0.5 x range (before clipping)
    many = np.asarray(G.candidate_goals(jax.random.key(5), jnp.zeros(2), jnp.zeros(2), 4002, RANGE))[2:]
    np.testing.assert_allclose(many.std(axis=0), 0.5 * RANGE * 0.9, rtol=0.1)  # clipping at 2 std trims ~10%


def test_segment_mask_on_built_windows():
    c = 4
    steps = jnp.array([
        [0, 1, 2, 3, 0],  # a whole segment
        [0, 1, 0, 1, 2],  # cut by its episode's end after 2 steps, the next episode written
        [0, 1, 2, 0, 0],  # at the replay's head: rows 3, 4 not written yet
        [2, 3, 0, 1, 2],  # row 0 does not start a segment (overwritten start)
    ])
    written = jnp.array([[True] * 5, [True] * 5, [True, True, True, False, False], [True] * 5])
    inside, usable = G.segment_mask(steps, written, c)
    np.testing.assert_array_equal(inside, [[1, 1, 1, 1], [1, 1, 0, 0], [1, 1, 1, 0], [0, 0, 0, 0]])
    np.testing.assert_array_equal(usable, [True, True, False, False])


def test_correction_picks_the_goal_that_reproduces_the_actions():
    """A low level that heads for its goal (a = clip(g / 4)): segments whose actions it took
    under one candidate get that candidate back, and steps outside the segment do not count."""
    predict = lambda pursued: jnp.clip(pursued / 4.0, -1.0, 1.0)  # noqa: E731
    key = jax.random.key(6)
    positions = jnp.cumsum(0.3 * jax.random.normal(key, (3, 5, 2)), axis=1)
    true_goal = jnp.array([[2.0, 1.0], [-1.0, 3.0], [0.5, -2.0]])
    actions = predict(G.goals_along(true_goal, positions))  # (3, 5, 2)
    inside = jnp.array([[True] * 5, [True] * 5, [True, True, True, False, False]])
    actions = actions.at[2, 3:].set(-actions[2, 3:])  # past the cut: anything
    candidates = jnp.stack([jnp.array([[5.0, 5.0]] * 3), true_goal, -true_goal, jnp.zeros((3, 2))], axis=1)
    goal, best = G.choose_goal(candidates, positions, actions, inside, predict)
    np.testing.assert_array_equal(best, [1, 1, 1])
    np.testing.assert_allclose(goal, true_goal)
    # under the original goal's own actions it is kept
    kept_actions = predict(G.goals_along(candidates[:, 0], positions))
    _, best = G.choose_goal(candidates, positions, kept_actions, inside, predict)
    np.testing.assert_array_equal(best, [0, 0, 0])


# ---- the learner in the loop -------------------------------------------------------------
EPISODE = 6  # not a multiple of c, so episodes cut segments short
CONFIG = C.Config(env="pointmass", learner="hiro", policy="flat", td3=C.TD3Config(batch_size=32, hidden=(16, 16)),
                  hiro=C.HIROConfig(high_level_seconds=1.0, goal_range=RANGE),
                  train=C.TrainConfig(num_envs=3, epochs=1, steps_per_epoch=3 * 14, updates_per_step=1,
                                      buffer_size=3 * 64, warmup_steps=3 * 10, eval_episodes=2, seeds=1,
                                      episode_length=EPISODE))


@functools.lru_cache(maxsize=None)
def parts():
    env = registry.make("pointmass")
    return env, hiro.make_parts(env, flat_policy(env.action_size, CONFIG.td3.hidden), CONFIG)


@functools.lru_cache(maxsize=None)
def trained_state():
    env, p = parts()
    trainer = make_train(env, p.learner, CONFIG.train, CONFIG.td3.batch_size)
    ts = jax.jit(trainer.init)(jax.random.key(0))
    ts, metrics = jax.jit(trainer.epoch)(ts)
    return jax.device_get(ts), jax.device_get(metrics)


def test_steps_per_goal_is_set_in_seconds():
    env, p = parts()
    assert env.dt == pytest.approx(0.25) and p.c == 4
    ant = registry.make("ant_maze")
    assert hiro.steps_per_goal(ant, 1.0) == round(1.0 / ant.dt)  # 50 for the paper's ant (0.02 s)


def test_each_levels_noises_are_in_its_own_units(monkeypatch):
    """The low level's TD3 noises are the config's (fractions of its [-1, 1] actions); the
    high level's exploration is in goal units over the range, and its target smoothing too
    where set (the HIRO ant experiments: 0.2 clipped at 0.5, as HIRO's code adds them to its
    raw goals), else the low level's fractions."""
    seen = []
    real = hiro_learner.td3.make_learner

    def spy(policy, obs_size, action_size, config, axis_name=None):
        seen.append(config)
        return real(policy, obs_size, action_size, config, axis_name)

    monkeypatch.setattr(hiro_learner.td3, "make_learner", spy)
    env = registry.make("pointmass")
    low_td3 = dataclasses.replace(CONFIG.td3, exploration_noise=0.05, target_noise=0.01, target_noise_clip=0.02)
    config = dataclasses.replace(CONFIG, td3=low_td3)
    hiro.make_parts(env, flat_policy(env.action_size, config.td3.hidden), config)
    low, high = seen
    assert (low.exploration_noise, low.target_noise, low.target_noise_clip) == (0.05, 0.01, 0.02)
    assert (high.exploration_noise, high.target_noise, high.target_noise_clip) == pytest.approx(
        (1.0 / RANGE, 0.01, 0.02))
    seen.clear()
    wide = dataclasses.replace(config, hiro=dataclasses.replace(config.hiro, goal_target_noise=3.0,
                                                                  goal_target_noise_clip=4.0))
    hiro.make_parts(env, flat_policy(env.action_size, config.td3.hidden), wide)
    assert (seen[1].target_noise, seen[1].target_noise_clip) == pytest.approx((3.0 / RANGE, 4.0 / RANGE))
    ant = EXPERIMENTS["ant_maze"]
    assert (ant.hiro.goal_target_noise, ant.hiro.goal_target_noise_clip) == (0.2, 0.5)
    assert (ant.td3.target_noise, ant.td3.target_noise_clip) == pytest.approx((0.2 / 30, 0.5 / 30))
    with pytest.raises(C.ConfigError, match="hiro.goal_target_noise must be >= 0"):
        C.validate(dataclasses.replace(config, hiro=dataclasses.replace(config.hiro, goal_target_noise=-0.1)))


def test_memory_sets_a_goal_every_c_steps_and_carries_it_in_between():
    env, p = parts()
    state = p.learner.init(jax.random.key(1))
    memory = p.learner.memory.init(2)
    act = jax.jit(p.learner.memory.act)
    obs = jnp.zeros((2, env.observation_size))
    goals, steps = [], []
    for t in range(2 * p.c + 1):
        obs = obs.at[:, :2].set(jnp.array([[0.3 * t, -0.1 * t], [0.0, 0.2 * t * t]]))  # where the agents are
        action, memory, extras = act(state, obs, memory, jax.random.split(jax.random.key(10 + t), 2), None)
        assert action.shape == (2, env.action_size) and np.all(np.abs(action) <= 1)
        goals.append(np.asarray(extras["goal"]))
        steps.append(np.asarray(extras["step"]))
        positions = np.asarray(obs[:, :2]) if t == 0 else positions
        if t % p.c:  # carried: still pointing at the same place
            np.testing.assert_allclose(goals[t], goals[t - 1] + prev - np.asarray(obs[:, :2]), rtol=1e-5, atol=1e-6)
        prev = np.asarray(obs[:, :2])
    np.testing.assert_array_equal(np.stack(steps)[:, 0], [t % p.c for t in range(2 * p.c + 1)])
    for t in (p.c, 2 * p.c):  # a new decision, not the carried goal
        carried = goals[t - 1]
        assert not np.allclose(goals[t], carried) and np.all(np.abs(goals[t]) <= RANGE)


def test_the_loop_restarts_the_goal_at_each_episode_start():
    ts, metrics = trained_state()
    steps = np.asarray(ts.buffer.data.extras["step"])  # (rows, envs), rows in time order
    filled = int(ts.buffer.size)
    episode_step = np.arange(filled) % EPISODE  # every episode lasts EPISODE steps (no early end here)
    np.testing.assert_array_equal(steps[:filled], np.repeat((episode_step % 4)[:, None], 3, axis=1))
    assert np.isfinite(metrics["high_q_loss"]) and np.isfinite(metrics["low_q_loss"])
    assert 0.0 < metrics["high_usable"] <= 1.0


@pytest.mark.parametrize("period", [5])
def test_the_high_level_trains_once_per_period_of_low_level_steps(period):
    """14 low-level steps in the epoch (14 vec steps x 1 update): the high level trains at
    steps 0, period, 2 period, ... of them (HIRO's reference: once per 10)."""
    env, _ = parts()
    config = dataclasses.replace(CONFIG, hiro=dataclasses.replace(CONFIG.hiro, high_update_period=period))
    p = hiro.make_parts(env, flat_policy(env.action_size, config.td3.hidden), config)
    trainer = make_train(env, p.learner, config.train, config.td3.batch_size)
    before = jax.jit(trainer.init)(jax.random.key(0))
    after, metrics = jax.jit(trainer.epoch)(before)
    low_steps, high_steps = 14, -(-14 // period)
    assert int(after.learner.low.steps - before.learner.low.steps) == low_steps
    assert int(after.learner.high.steps - before.learner.high.steps) == high_steps
    assert int(metrics["periodic_updates"]) == high_steps
    assert np.isfinite(metrics["high_q_loss"]) and 0.0 < metrics["high_usable"] <= 1.0


def test_the_high_levels_delay_follows_its_own_count_in_the_epoch_and_branches_under_vmap():
    """The loop hands the high level its own index within the epoch (PeriodicUpdate), so TD3's
    delayed actor half is a real branch under vmap over trials; with an even number of high
    updates per epoch (as in the shipped configs) it trains as the state's own count would."""
    from composer.training import over_trials

    env, _ = parts()
    config = dataclasses.replace(CONFIG, hiro=dataclasses.replace(CONFIG.hiro, high_update_period=7))
    p = hiro.make_parts(env, flat_policy(env.action_size, config.td3.hidden), config)  # 2 high updates an epoch
    update_high = p.learner.periodic.update
    own_count = p.learner._replace(periodic=p.learner.periodic._replace(
        update=lambda state, batch, keys, count: update_high(state, batch, keys)))
    ends = []
    for learner in (p.learner, own_count):
        trainer = make_train(env, learner, config.train, config.td3.batch_size)
        ts = jax.jit(trainer.init)(jax.random.key(0))
        for _ in range(2):
            ts, _ = jax.jit(trainer.epoch)(ts)
        ends.append(jax.device_get(ts.learner.high))
    assert int(ends[0].steps) == 4
    jax.tree.map(lambda a, b: np.testing.assert_allclose(a, b, rtol=1e-5, atol=1e-6), ends[0], ends[1])
    conds = lambda learner: str(jax.make_jaxpr(over_trials(env, learner, config.train, 32).epoch)(  # noqa: E731
        jax.eval_shape(over_trials(env, learner, config.train, 32).init, jax.random.split(jax.random.key(0), 2), {}),
        {})).count(" cond[")
    assert conds(p.learner) == conds(own_count) + 1  # the delay's branch


def test_high_level_batch_sums_its_segments_rewards_and_ends_where_they_end():
    ts, _ = trained_state()
    env, p = parts()
    buffer = jax.tree.map(jnp.asarray, ts.buffer)
    batch = p.learner.periodic.sample(buffer, jax.random.key(2), 64)
    high, usable, _ = p.high_transitions(ts.learner.low.policy_params, batch["segment"], batch["written"],
                                         jax.random.key(3))
    data = jax.device_get(buffer.data)
    start_obs, reward, next_obs = np.asarray(high.obs), np.asarray(high.reward), np.asarray(high.next_obs)
    # find each drawn segment in the replay by its first observation and add its rewards by hand
    lengths = []
    for i in np.flatnonzero(np.asarray(usable) > 0):
        row, col = np.argwhere(np.all(np.isclose(data.obs, start_obs[i]), axis=-1))[0]
        assert data.extras["step"][row, col] == 0
        rows = [row]
        while len(rows) < p.c and rows[-1] + 1 < int(buffer.size) and data.extras["step"][rows[-1] + 1, col] == len(rows):
            rows.append(rows[-1] + 1)
        np.testing.assert_allclose(reward[i], 0.1 * sum(data.reward[r, col] for r in rows), rtol=1e-5, atol=1e-6)
        np.testing.assert_allclose(next_obs[i], data.next_obs[rows[-1], col], rtol=1e-6)
        lengths.append(len(rows))
    assert len(lengths) > 32 and set(lengths) == {2, p.c}  # most draws usable; whole and cut segments both
    assert np.all(np.abs(np.asarray(high.action)) <= 1.0)


def test_a_strided_correction_scores_only_every_kth_step_of_a_segment():
    """hiro.correction_step_seconds: the candidates are scored on steps 0, k, 2k, ... only, so
    the actions between them do not move the relabelled goals (they do when every step
    counts); the segment's reward, end and weight are the whole segment's either way."""
    ts, _ = trained_state()
    env, p = parts()  # c = 4 steps of 0.25 s
    every_2nd = hiro.make_parts(env, flat_policy(env.action_size, CONFIG.td3.hidden), dataclasses.replace(
        CONFIG, hiro=dataclasses.replace(CONFIG.hiro, correction_step_seconds=0.5)))
    every_step = hiro.make_parts(env, flat_policy(env.action_size, CONFIG.td3.hidden), dataclasses.replace(
        CONFIG, hiro=dataclasses.replace(CONFIG.hiro, correction_step_seconds=0.25)))
    batch = p.learner.periodic.sample(jax.tree.map(jnp.asarray, ts.buffer), jax.random.key(2), 64)
    segment, low_params = batch["segment"], ts.learner.low.policy_params
    flipped = lambda steps: segment._replace(action=segment.action.at[:, steps].multiply(-1.0))  # noqa: E731

    def relabel(parts, seg):
        return jax.device_get(jax.jit(parts.high_transitions)(low_params, seg, batch["written"], jax.random.key(3)))

    (high, usable, _), (high_odd, _, _) = relabel(every_2nd, segment), relabel(every_2nd, flipped(slice(1, None, 2)))
    np.testing.assert_array_equal(high.action, high_odd.action)
    assert not np.array_equal(high.action, relabel(every_2nd, flipped(slice(2, None, 2)))[0].action)
    assert not np.array_equal(relabel(p, segment)[0].action, relabel(p, flipped(slice(1, None, 2)))[0].action)
    whole, whole_usable, _ = relabel(p, segment)
    for field in ("obs", "reward", "discount", "next_obs"):
        np.testing.assert_array_equal(getattr(high, field), getattr(whole, field))
    np.testing.assert_array_equal(usable, whole_usable)
    # a step's worth of seconds is every step: the default's relabelling, bit for bit
    np.testing.assert_array_equal(relabel(every_step, segment)[0].action, whole.action)
    with pytest.raises(C.ConfigError, match="hiro.correction_step_seconds must be > 0 seconds"):
        C.validate(C.apply_overrides(CONFIG, ["hiro.correction_step_seconds=0"]))


def test_make_train_env_antpush_is_composite_hiro_on_ant_push_and_bad_learners_are_refused():
    from composer.cli import _experiment
    from experiments.configs import EXPERIMENTS

    config = _experiment("antpush", EXPERIMENTS, registry.known_scenes())
    assert (config.env, config.learner, config.policy) == ("ant_push", "hiro", "composite")
    assert C.validate(config) == config
    with pytest.raises(C.ConfigError, match="learner 'ppo' is not one of: sac, td3, hiro"):
        C.validate(C.Config(learner="ppo"))
    with pytest.raises(C.ConfigError, match="hiro runs on one device"):
        C.validate(dataclasses.replace(CONFIG, train=dataclasses.replace(CONFIG.train, devices=3, num_envs=3)))
    with pytest.raises(C.ConfigError, match="td3.loss 'l1' is not one of: huber, squared"):
        C.validate(C.apply_overrides(CONFIG, ["td3.loss=l1"]))


def test_evaluation_reuses_the_training_scene_unless_the_task_is_evaluated_otherwise():
    from composer import runner

    env = registry.make("pointmass")
    assert registry.evaluated_as_trained("pointmass") and runner.evaluation_scene(C.Config(env="pointmass"), env) is env
    assert not registry.evaluated_as_trained("antmaze")
    maze = runner.evaluation_scene(C.Config(env="ant_maze"), registry.make("ant_maze"))
    assert maze.goals_mode == "test"


@pytest.mark.parametrize("step_seconds", [None, 0.5])  # every step; every 2nd (the context strided too)
def test_relabelling_with_a_composite_low_level_is_the_same_with_its_context(composite_factory, step_seconds):
    """The composite's goal-free context, once per step, relabels as its full mode per candidate."""
    ts, _ = trained_state()
    env, _ = parts()
    policy, _ = composite_factory("attention", "paper")
    config = dataclasses.replace(CONFIG, hiro=dataclasses.replace(CONFIG.hiro, correction_step_seconds=step_seconds))
    with_context = hiro.make_parts(env, policy, config)
    without = hiro.make_parts(env, policy._replace(context=None), config)
    batch = with_context.learner.periodic.sample(jax.tree.map(jnp.asarray, ts.buffer), jax.random.key(2), 64)
    low_params = with_context.learner.init(jax.random.key(4)).low.policy_params

    def relabel(p):
        return jax.jit(p.high_transitions)(low_params, batch["segment"], batch["written"], jax.random.key(3))

    (high, usable, kept), (high_old, usable_old, kept_old) = relabel(with_context), relabel(without)
    np.testing.assert_allclose(high.action, high_old.action, rtol=1e-6, atol=1e-6)
    np.testing.assert_array_equal(usable, usable_old)
    np.testing.assert_array_equal(kept, kept_old)
    assert 0 < int(np.sum(np.asarray(usable) * ~np.asarray(kept))), "some goals must be relabelled"


def test_full_state_goals_are_the_ants_qpos15_within_hiros_limits():
    ant = registry.make("ant_fall")  # raised floor: the goal's height is above the ground, as the skills see it
    state = jax.jit(ant.reset)(jax.random.key(2))
    q = np.asarray(state.pipeline_state.qpos)
    expected = np.concatenate([q[:2], [q[2] - ant.ground], q[3:15]])
    np.testing.assert_allclose(np.asarray(ant.goal_state(state.obs)), expected, rtol=1e-6, atol=1e-6)
    assert len(ant.goal_state_bounds) == 15
    config = C.apply_overrides(C.Config(env="ant_fall", learner="hiro", policy="flat", td3=C.TD3Config(hidden=(8,))),
                               ["hiro.goal_space=full", "hiro.goal_range=6"])
    p = hiro.make_parts(ant, flat_policy(ant.action_size, (8,)), config)
    bound = np.array((6.0, 6.0) + ant.goal_state_bounds[2:])
    learner_state = p.learner.init(jax.random.key(3))
    obs = jnp.tile(state.obs, (3, 1))
    action, memory, extras = jax.jit(p.learner.memory.act)(learner_state, obs, p.learner.memory.init(3),
                                                           jax.random.split(jax.random.key(4), 3), None)
    goal = np.asarray(extras["goal"])
    assert goal.shape == (3, 15) and np.all(np.abs(goal) <= bound + 1e-6)
    assert np.abs(goal[:, 2]).max() > 0.02  # the height is a goal dimension of its own scale, not xy's
    assert p.low_obs(obs, extras["goal"]).shape == (3, ant.split.skill + 15)
    np.testing.assert_allclose(p.low_obs(obs, extras["goal"])[:, ant.split.skill:], goal / bound, rtol=1e-6)
    # relabelling candidates are clipped to each dimension's own limit
    candidates = jax.jit(lambda k: G.candidate_goals(k, jnp.zeros(15), jnp.full(15, 5.0), 10, jnp.asarray(bound)))(
        jax.random.key(5))
    np.testing.assert_allclose(np.asarray(candidates[1]), np.minimum(5.0, bound))


def test_full_state_goals_are_refused_where_a_scene_has_none():
    from composer import runner

    config = C.apply_overrides(C.Config(env="pointmass_maze", learner="hiro", policy="flat"), ["hiro.goal_space=full"])
    with pytest.raises(C.ConfigError, match="hiro.goal_space 'full' needs a scene with a full-state goal space"):
        runner.build(config)
    with pytest.raises(C.ConfigError, match="is not one of: xy, full"):
        C.validate(C.apply_overrides(C.Config(learner="hiro"), ["hiro.goal_space=joints"]))


def test_a_strided_correction_cuts_the_high_steps_arithmetic_and_nothing_else():
    """experiments.hiro_cost on the point-mass stand-in (c = 10): scoring every 2nd step
    roughly halves the high level's flops (its correction is most of them); the low level's
    step and acting are untouched."""
    from experiments import hiro_cost

    base = dataclasses.replace(EXPERIMENTS["pointmass_maze"], td3=dataclasses.replace(
        EXPERIMENTS["pointmass_maze"].td3, batch_size=16))
    every = hiro_cost.measure(base)
    strided = hiro_cost.measure(C.apply_overrides(base, ["hiro.correction_step_seconds=0.5"]))
    for piece in ("low_step_without_actor", "low_step_with_actor", "act_per_env"):
        assert strided[piece]["flops"] == every[piece]["flops"]
    ratio = strided["high_step"]["flops"] / every["high_step"]["flops"]
    assert 0.4 < ratio < 0.75, ratio
    assert every["high_share_of_flops"] > strided["high_share_of_flops"]
