"""The ant scenes: shapes, reward terms by hand, goals, success, walls, blocks, the chasm,
long random rollouts, bad actions, auto-reset and the registry's ant entries.

Each scene's reset and step compile once (conftest's ``scene`` fixture).
"""

from __future__ import annotations

import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from conftest import JittedScene, types_of
from envs_mjx import ant as A
from envs_mjx import ant_model, base, registry
from envs_mjx.wrappers import EpisodeAutoReset

TASK_NAMES = ("ant_random_goal", "ant_cross_maze", "ant_maze", "ant_push", "ant_fall")


# ---- shapes and types ------------------------------------------------------------------------
@pytest.mark.parametrize("name,size,task", [
    ("ant_random_goal", 31, 4), ("ant_cross_maze", 31, 4), ("ant_maze", 31, 4), ("ant_push", 34, 7),
    ("ant_fall", 36, 9), ("ant_maze_low_torque", 31, 4),
])
def test_task_shapes_and_no_recompile(name, size, task):
    env = registry.make(name)
    assert env.observation_size == size and env.action_size == 8 and env.backend == "mjx"
    assert (env.split.skill, env.split.goal) == (A.SKILL_STATE_SIZE, task)
    # The paper's ant acts every 0.02 s physics step, HIRO's low-torque ant every 0.1 s;
    # both get episodes of the same duration.
    low = name.endswith("_low_torque")
    assert math.isclose(env.dt, 0.1 if low else 0.02)
    seconds = 20.0 if name in ("ant_random_goal", "ant_cross_maze") else 50.0
    assert env.episode_length == round(seconds / env.dt)
    state = jax.eval_shape(env.reset, jax.random.key(0))
    assert state.obs.shape == (size,) and state.obs.dtype == jnp.float32
    nxt = jax.eval_shape(env.step, state, jax.ShapeDtypeStruct((8,), jnp.float32))
    # The step returns exactly the types it takes (no weak types): a jitted loop never recompiles.
    assert types_of(nxt) == types_of(state)


def test_skill_task_shapes_and_no_recompile():
    for family in ("ant", "ant_low_torque"):
        assert registry.skill_names(family) == ["up", "down", "left", "right"]
        env = registry.make_skill_task(family, "left")
        assert env.observation_size == A.SKILL_STATE_SIZE and env.split.goal == 0
        state = jax.eval_shape(env.reset, jax.random.key(0))
        nxt = jax.eval_shape(env.step, state, jax.ShapeDtypeStruct((8,), jnp.float32))
        assert types_of(nxt) == types_of(state)


def test_torque_variants_and_skill_families():
    gears = {n: registry.make(n).mj_model.actuator_gear[:, 0] for n in ("ant_push", "ant_push_low_torque")}
    np.testing.assert_array_equal(gears["ant_push"], 150.0)
    np.testing.assert_array_equal(gears["ant_push_low_torque"], 30.0)
    for name in TASK_NAMES:
        assert registry.skill_family(name) == "ant"
        assert registry.skill_family(f"{name}_low_torque") == "ant_low_torque"
    assert registry.make_skill_task("ant_maze_low_torque", "up").torque == 30.0
    with pytest.raises(registry.UnknownSceneError, match="known scenes: .*ant_cross_maze"):
        registry.make("ant_labyrinth")
    with pytest.raises(registry.UnknownSceneError, match="up, down, left, right"):
        registry.make_skill_task("ant", "jump")
    with pytest.raises(ValueError, match="known"):
        A.AntMove("north")
    with pytest.raises(ValueError, match="'train' or 'test'"):
        A.AntMaze(goals="eval")


def test_control_step_follows_the_variant():
    """A skill task and the tasks its skills serve share one control step: the paper's ant
    acts every physics step, HIRO's low-torque ant every fifth; episodes last equally long."""
    for family, frames in (("ant", 1), ("ant_low_torque", 5)):
        skill = registry.make_skill_task(family, "up")
        suffix = "" if family == "ant" else "_low_torque"
        for name in TASK_NAMES:
            assert registry.make(name + suffix).n_frames == skill.n_frames == frames
        assert skill.episode_length * skill.dt == pytest.approx(20.0)
    assert A.AntMove("up", n_frames=2).dt == pytest.approx(0.04)
    with pytest.raises(ValueError, match="n_frames .* must be >= 1, got 0"):
        A.AntMove("up", n_frames=0)


def test_observation_parts(scene):
    s = scene("ant_fall")
    state = s.reset(jax.random.key(3))
    data, obs = state.pipeline_state, np.asarray(state.obs)
    # skill state: height above the raised floor, orientation, joints, velocities
    np.testing.assert_allclose(obs[0], data.qpos[2] - 4.0, atol=1e-6)
    np.testing.assert_allclose(obs[1:13], data.qpos[3:15], atol=1e-6)
    np.testing.assert_allclose(obs[13:27], data.qvel[:14], atol=1e-6)
    # task part: torso xyz, goal xyz, block xyz
    np.testing.assert_allclose(obs[27:30], data.qpos[:3], atol=1e-6)
    np.testing.assert_allclose(obs[30:33], (0.0, 27.0, 4.5))
    np.testing.assert_allclose(obs[33:36], (8.0, 8.0, 6.0), atol=1e-5)
    assert abs(obs[0] - A.START_HEIGHT) < 1e-6 and np.allclose(obs[27:29], 0.0)


# ---- goals and success -------------------------------------------------------------------------
def test_goal_sampling_ranges():
    keys = jax.random.split(jax.random.key(0), 2000)
    goals = np.asarray(jax.vmap(A.AntRandomGoal().sample_goal)(keys))
    np.testing.assert_allclose(np.linalg.norm(goals, axis=1), 5.0, rtol=1e-5)
    angles = np.arctan2(goals[:, 1], goals[:, 0])
    assert np.histogram(angles, bins=8, range=(-np.pi, np.pi))[0].min() > 150  # uniform on the circle
    cross = np.asarray(jax.vmap(A.AntCrossMaze().sample_goal)(keys[:300]))
    seen = {tuple(g) for g in np.round(cross, 4)}
    assert seen == set(A.CROSS_MAZE_GOALS)
    maze = np.asarray(jax.vmap(A.AntMaze().sample_goal)(keys))
    assert maze.min() >= -4.0 and maze.max() <= 20.0 and maze.min() < -3.9 and maze.max() > 19.9
    np.testing.assert_array_equal(A.AntMaze(goals="test").sample_goal(keys[0]), (0.0, 16.0))
    np.testing.assert_array_equal(A.AntPush(goals="test").sample_goal(keys[0]), (0.0, 19.0))
    np.testing.assert_array_equal(A.AntFall().sample_goal(keys[0]), (0.0, 27.0, 4.5))


def test_random_goal_success_ends_the_episode(scene):
    s = scene("ant_random_goal")
    state = s.reset(jax.random.key(1))
    goal = np.asarray(state.info["goal"])
    qpos = np.asarray(state.pipeline_state.qpos).copy()
    qpos[:2] = goal - (0.1, 0.0)
    nxt = s.step(s.set(state, qpos=qpos, qvel=np.zeros(14)), jnp.zeros(8))
    assert float(nxt.metrics["distance"]) < 0.25
    assert float(nxt.metrics["success"]) == 1.0 and float(nxt.done) == 1.0
    qpos[:2] = goal - (0.5, 0.0)
    nxt = s.step(s.set(state, qpos=qpos, qvel=np.zeros(14)), jnp.zeros(8))
    assert float(nxt.metrics["success"]) == 0.0 and float(nxt.done) == 0.0


def test_paper_goal_reward_by_hand(scene):
    s = scene("ant_random_goal")
    state = s.reset(jax.random.key(2))
    for _ in range(10):  # land on the feet first, so there are contact forces
        state = s.step(state, jnp.zeros(8))
    action = jnp.linspace(-0.1, 0.1, 8)  # gentle, so the feet stay on the floor
    nxt = s.step(state, action)
    xy, goal = np.asarray(nxt.pipeline_state.qpos[:2]), np.asarray(state.info["goal"])
    distance = np.linalg.norm(xy - goal)
    alive = float(0.2 < nxt.pipeline_state.qpos[2] < 1.0)
    m = nxt.metrics
    np.testing.assert_allclose(m["distance"], distance, rtol=1e-5)
    np.testing.assert_allclose(m["reward_distance"], -0.3 * distance**2, rtol=1e-5)
    np.testing.assert_allclose(m["reward_survive"], 0.05 * alive)
    np.testing.assert_allclose(m["reward_control"], -0.01 * float(jnp.sum(action**2)), rtol=1e-5)
    # contact: clipped wrenches, at most 1 per component on 13 bodies x 6
    assert -0.001 * 13 * 6 <= float(m["reward_contact"]) < 0.0
    total = sum(float(m[k]) for k in ("reward_distance", "reward_survive", "reward_control", "reward_contact"))
    np.testing.assert_allclose(nxt.reward, total, rtol=1e-5)


def test_progress_distance_reward_by_hand(scene):
    """scene.distance_reward=progress (the released code's term): 0.3 x (distance before the
    step - distance after it); the step's physics and every other term as the squared default's."""
    squared = scene("ant_random_goal")
    progress = JittedScene(registry.make("ant_random_goal", distance_reward="progress"))
    state = progress.reset(jax.random.key(2))
    assert float(state.metrics["reward_distance"]) == 0.0  # a reset's previous distance is its own
    for _ in range(10):
        state = progress.step(state, jnp.zeros(8))
    action = jnp.linspace(-0.1, 0.1, 8)
    before = float(state.metrics["distance"])
    goal = np.asarray(state.info["goal"])
    nxt, same = progress.step(state, action), squared.step(state, action)
    after = np.linalg.norm(np.asarray(nxt.pipeline_state.qpos[:2]) - goal)
    assert before != pytest.approx(after, abs=1e-4)  # the ant moved, so the term is not trivially 0
    np.testing.assert_allclose(nxt.metrics["reward_distance"], 0.3 * (before - after), rtol=1e-3, atol=1e-6)
    np.testing.assert_allclose(same.metrics["reward_distance"], -0.3 * after**2, rtol=1e-5)
    for term in ("reward_survive", "reward_control", "reward_contact", "distance"):
        np.testing.assert_allclose(nxt.metrics[term], same.metrics[term], rtol=1e-6)
    np.testing.assert_allclose(nxt.reward - nxt.metrics["reward_distance"],
                               same.reward - same.metrics["reward_distance"], rtol=1e-5, atol=1e-6)
    # after an auto-reset the term starts from the new episode's initial distance, not from the
    # last one's final distance (the auto-reset keeps the stepped state's metrics, not its info)
    wrapped = EpisodeAutoReset(progress.env, episode_length=1)  # every step ends an episode
    reset, step = jax.jit(wrapped.reset), jax.jit(wrapped.step)
    start = reset(jax.random.key(3))
    qpos = np.asarray(start.pipeline_state.qpos).copy()
    qpos[:2] = 0.4 * np.asarray(start.info["goal"])  # the episode ends 3 m from its goal, the next starts 5 m away
    first = step(progress.set(start, qpos=qpos), action)
    assert float(first.metrics["distance"]) == pytest.approx(3.0, abs=0.1)
    assert float(first.info["initial_distance"]) == pytest.approx(5.0, abs=0.1)
    second = step(first, action)
    np.testing.assert_allclose(second.metrics["reward_distance"],
                               0.3 * (first.info["initial_distance"] - second.metrics["distance"]), rtol=1e-3, atol=1e-6)


def test_scene_parameters_are_named_and_checked():
    assert registry.scene_params("ant_random_goal") == ["distance_reward"]
    assert registry.scene_params("ant_cross_maze_low_torque") == ["distance_reward"]
    assert registry.scene_params("ant_maze") == [] and registry.scene_params("pusher") == []
    assert registry.make("ant_cross_maze", distance_reward="progress").distance_reward == "progress"
    assert registry.make("ant_random_goal").distance_reward == "squared"
    with pytest.raises(registry.UnknownSceneError, match="'pusher' takes no parameter distance_reward; its "
                                                         "parameters: none"):
        registry.make("pusher", distance_reward="progress")
    with pytest.raises(registry.UnknownSceneError, match="'cubed' is not one of: squared, progress"):
        registry.make_evaluation("ant_random_goal", distance_reward="cubed")


def test_hiro_reward_and_success_do_not_end_the_episode(scene):
    s = scene("ant_maze")
    state = s.reset(jax.random.key(4))
    goal = np.asarray(state.info["goal"])
    nxt = s.step(state, jnp.zeros(8))
    distance = np.linalg.norm(np.asarray(nxt.pipeline_state.qpos[:2]) - goal)
    np.testing.assert_allclose(nxt.reward, -distance, rtol=1e-5)
    np.testing.assert_allclose(nxt.metrics["success"], float(distance < 5.0))
    # at the goal: success, but HIRO's episodes run their full 50 s
    qpos = np.asarray(state.pipeline_state.qpos).copy()
    qpos[:2] = (0.0, 16.0)
    state = s.set(state, qpos=qpos, qvel=np.zeros(14), )
    state = state.replace(info={**state.info, "goal": jnp.array([1.0, 17.0])})
    nxt = s.step(state, jnp.zeros(8))
    assert float(nxt.metrics["success"]) == 1.0 and float(nxt.done) == 0.0
    assert s.env.episode_length == 2500


# ---- skill tasks ---------------------------------------------------------------------------------
def test_move_reward_by_hand(scene):
    s = scene("ant", "left")
    state = s.reset(jax.random.key(5))
    qvel = np.zeros(14, np.float32)
    qvel[:2] = (-2.0, 0.6)  # moving left, drifting up
    state = s.set(state, qvel=qvel)
    action = jnp.full(8, 0.5)
    nxt = s.step(state, action)
    before, after = np.asarray(state.pipeline_state.qpos[:2]), np.asarray(nxt.pipeline_state.qpos[:2])
    vx, vy = (after - before) / s.env.dt
    m = nxt.metrics
    assert vx < -0.5  # it did move left
    np.testing.assert_allclose(m["velocity_along"], -vx, rtol=1e-4)
    np.testing.assert_allclose(m["velocity_across"], abs(vy), rtol=1e-4, atol=1e-6)
    np.testing.assert_allclose(m["drift_across"], abs(vy), rtol=1e-4, atol=1e-6)  # one step: net = its own
    # the paper's ant's gait reward pays at most 1.5 m/s (AntMove.STANDARD_REWARD)
    assert s.env.velocity_cap == 1.5 and -vx > 1.5
    np.testing.assert_allclose(m["reward_velocity"], 1.5, rtol=1e-6)
    np.testing.assert_allclose(m["reward_drift"], -0.5 * abs(vy), rtol=1e-4, atol=1e-6)
    np.testing.assert_allclose(m["reward_control"], -0.3 * 8 * 0.25, rtol=1e-5)  # the 150-torque ant's control cost
    np.testing.assert_allclose(m["reward_survive"], 0.5)  # and its survive term
    assert float(m["reward_tilt"]) == 0.0  # no tilt cost by default
    terms = ("reward_velocity", "reward_drift", "reward_survive", "reward_control", "reward_contact", "reward_tilt")
    np.testing.assert_allclose(nxt.reward, sum(float(m[k]) for k in terms), rtol=1e-5)
    assert float(nxt.done) == 0.0


def test_tilt_cost_and_min_upright_under_vmap(scene):
    """A torso tilted 60 degrees (upright 0.5) costs tilt_cost·0.5, and ends the episode only
    where min_upright is above 0.5; both are task parameters, traced under jit and vmap."""
    s = scene("ant", "up")
    state = s.reset(jax.random.key(2))
    qpos = np.array(state.pipeline_state.qpos)
    qpos[3:7] = (np.cos(np.pi / 6), np.sin(np.pi / 6), 0.0, 0.0)  # 60 degrees about x
    qpos[2] = 1.5  # high enough that no leg touches the floor in one step
    tilted = s.set(state, qpos=qpos)
    base = s.env.task_params
    params = jax.tree.map(lambda *x: jnp.stack(x), *[
        {**base, "tilt_cost": jnp.float32(c), "min_upright": jnp.float32(u), "max_height": jnp.float32(np.inf)}
        for c, u in ((0.0, 0.0), (2.0, 0.0), (2.0, 0.7))])

    def step(p):
        n = s.env.with_task_params(p).step(tilted, jnp.zeros(8))
        return n.metrics["reward_tilt"], n.metrics["up_z"], n.done

    cost, upright, done = jax.jit(jax.vmap(step))(params)
    np.testing.assert_allclose(upright, 0.5, atol=0.02)
    np.testing.assert_allclose(cost, -2.0 * np.array([0.0, 1.0, 1.0]) * (1 - np.asarray(upright)), rtol=1e-5)
    np.testing.assert_array_equal(done, [0.0, 0.0, 1.0])


def test_net_drift_cancels_sway_under_jit_and_vmap():
    """Swaying left and right at 0.5 m/s drifts nothing; a steady 0.1 m/s drifts 0.1 m/s."""
    from envs_mjx.base import DRIFT_INFO, net_drift

    def drift_of(velocities):
        def body(info, v):
            info, drift = net_drift(info, v, 0.02)
            return info, drift
        return jax.lax.scan(body, {k: jnp.zeros(()) for k in DRIFT_INFO}, velocities)[1][-1]

    sway = 0.5 * jnp.tile(jnp.array([1.0, -1.0]), 50)
    got = jax.jit(jax.vmap(drift_of))(jnp.stack([sway, jnp.full(100, 0.1), jnp.full(100, -0.1)]))
    np.testing.assert_allclose(got, [0.0, 0.1, 0.1], atol=1e-6)


def test_move_ends_when_fallen(scene):
    """Torso on the ground, or upside down: not paid to survive, and the episode ends."""
    s = scene("ant", "up")
    state = s.reset(jax.random.key(6))
    qpos = np.asarray(state.pipeline_state.qpos).copy()
    flipped = qpos.copy()
    flipped[3:7] = (0.0, 1.0, 0.0, 0.0)  # turned over about x, at its standing height
    nxt = s.step(s.set(state, qpos=flipped), jnp.zeros(8))
    assert float(nxt.done) == 1.0
    assert float(nxt.metrics["reward_survive"]) == 0.0 and float(nxt.metrics["alive"]) == 0.0
    # the torso below 0.2 m counts as fallen (set directly: a step's contacts would lift it)
    low = qpos.copy()
    low[2] = 0.15
    assert float(s.env.alive(s.set(state, qpos=low).pipeline_state)) == 0.0
    low[2] = 0.25
    assert float(s.env.alive(s.set(state, qpos=low).pipeline_state)) == 1.0
    upright = s.step(state, jnp.zeros(8))
    assert float(upright.metrics["alive"]) == 1.0 and float(upright.done) == 0.0
    # A leap above 1 m ends the 150-torque ant's skill episode (Gym's limit, against leaping),
    # but is no fall for the task scenes, nor for the low-torque ant's skills.
    high = qpos.copy()
    high[2] = 3.0
    hop = s.step(s.set(state, qpos=high), jnp.zeros(8))
    assert float(hop.metrics["alive"]) == 0.0 and float(hop.done) == 1.0
    assert float(s.env.alive(hop.pipeline_state)) == 1.0
    low_torque = registry.make_skill_task("ant_low_torque", "up")
    assert low_torque.max_height == math.inf and low_torque.velocity_cap == math.inf
    assert low_torque.survive_reward == 0.25 and low_torque.control_cost == 0.01


@pytest.mark.parametrize("name", ["ant_cross_maze", "ant_maze"])
def test_a_goal_task_goes_on_after_a_fall_and_says_the_ant_is_down(scene, name):
    """The goal tasks do not end an episode at a fall: its ``fallen`` metric (1 - alive) says
    the ant lies on its side or back, so evaluation can count the episodes that ended so."""
    s = scene(name)
    state = s.reset(jax.random.key(6))
    assert float(state.metrics["fallen"]) == 0.0
    assert float(s.step(state, jnp.zeros(8)).metrics["fallen"]) == 0.0
    flipped = np.asarray(state.pipeline_state.qpos).copy()
    flipped[3:7] = (0.0, 1.0, 0.0, 0.0)  # turned over about x, at its standing height
    nxt = s.step(s.set(state, qpos=flipped), jnp.zeros(8))
    assert float(nxt.metrics["fallen"]) == 1.0 and float(nxt.done) == 0.0


# ---- bad input --------------------------------------------------------------------------------
def test_bad_actions(scene):
    s = scene("ant_cross_maze")
    state = s.reset(jax.random.key(7))
    with pytest.raises(ValueError, match=r"expected \(\.\.\., 8\)"):
        s.step(state, jnp.zeros(3))
    nxt = s.step(state, jnp.full(8, jnp.nan))
    assert float(nxt.done) == 1.0 and float(nxt.metrics["invalid_action"]) == 1.0
    leaves = jax.tree.leaves((nxt.obs, nxt.reward, nxt.pipeline_state.qpos, nxt.pipeline_state.qvel))
    assert all(np.all(np.isfinite(x)) for x in leaves)


def test_a_diverged_physics_state_ends_the_episode_as_unstable(scene):
    # the torso thrown upward at 20 m/s is motion; at 5,000 m/s it stays finite after the step
    # but is a divergence (envs_mjx.base.DIVERGED): the episode ends, nothing of it is observed
    s = scene("ant_cross_maze")
    state = s.reset(jax.random.key(7))
    for speed, diverged in ((20.0, False), (5e3, True)):
        qvel = np.zeros(s.env.mj_model.nv)
        qvel[2] = speed
        nxt = s.step(s.set(state, qvel=qvel), jnp.zeros(8))
        physics = np.concatenate([np.asarray(nxt.pipeline_state.qpos), np.asarray(nxt.pipeline_state.qvel)])
        assert np.all(np.isfinite(physics))  # a finite state: the bound, not the NaN check, flags it
        assert float(nxt.metrics["unstable"]) == float(diverged) == float(nxt.done)
        assert (np.max(np.abs(physics)) > base.DIVERGED) == diverged
        if diverged:
            assert not np.any(np.asarray(nxt.obs)) and float(nxt.reward) == 0.0
        else:
            assert np.any(np.asarray(nxt.obs)) and float(nxt.reward) != 0.0


# ---- walls, blocks and the chasm -------------------------------------------------------------------
def _inside(points, box: ant_model.Box, margin: float) -> np.ndarray:
    lo, hi = box.lower() + margin, box.upper() - margin
    return np.all((points > lo) & (points < hi), axis=-1)


def _collider_positions(env, data):
    ids = [env.mj_model.geom(g).id for g in ant_model.COLLIDERS]
    return np.asarray(data.geom_xpos)[ids]


@pytest.mark.parametrize("name,start,force", [
    ("ant_cross_maze", (11.0, 0.0), (30.0, 0.0, 0.0)),  # the east arm's end wall, x = 13..14
    ("ant_cross_maze", (1.0, 0.0), (0.0, 30.0, 0.0)),   # the west arm's side wall, y = 2..3
    ("ant_maze", (4.0, 0.0), (0.0, 30.0, 0.0)),         # the maze's inner wall, where two cells meet
    ("ant_maze", (16.0, 0.0), (30.0, -30.0, 0.0)),      # into a corner: two walls at once
    ("ant_push", (-8.0, 0.0), (-30.0, -30.0, 0.0)),     # Push's north-west corner
    ("ant_fall", (0.0, 0.0), (-30.0, -30.0, 0.0)),      # Fall's corner, on the raised floor
])
def test_ant_cannot_pass_through_walls(scene, name, start, force):
    s = scene(name)
    env = s.env
    state = s.reset(jax.random.key(8))
    qpos = np.asarray(state.pipeline_state.qpos).copy()
    qpos[:2] = start
    state = s.set(state, qpos=qpos, qvel=np.zeros(env.mj_model.nv))
    # 30 N is 3x the ant's weight: far more than its legs push with
    state = s.push(state, "torso", force, seconds=4)
    data = state.pipeline_state
    colliders = _collider_positions(env, data)
    axis = int(np.argmax(np.abs(force)))
    assert abs(float(data.qpos[axis]) - start[axis]) > 0.5  # it did reach the wall
    for box in env.layout.walls:
        # no torso or foot centre inside a wall (less the sphere radius, some penetration allowed)
        assert not _inside(colliders, box, margin=0.05).any(), (name, box, colliders)
    assert np.all(np.isfinite(np.asarray(data.qpos)))


def test_block_moves_when_pushed_and_only_then(scene):
    s = scene("ant_push")
    env = s.env
    state = s.reset(jax.random.key(9))
    qpos = np.asarray(state.pipeline_state.qpos).copy()
    qpos[:2] = (-5.5, 8.0)  # west of the block, which spans x = -3.92..3.92 around (0, 8)
    state = s.set(state, qpos=qpos, qvel=np.zeros(env.mj_model.nv))
    idle = s.push(state, "torso", (0.0, 0.0, 0.0), seconds=1)
    np.testing.assert_allclose(idle.pipeline_state.qpos[15:17], 0.0, atol=1e-4)  # untouched: it stays
    pushed = s.push(state, "torso", (20.0, 0.0, 0.0), seconds=4)
    block_x = float(pushed.pipeline_state.qpos[15])
    assert block_x > 0.5, block_x
    np.testing.assert_allclose(pushed.obs[31:34], (block_x, 8.0 + float(pushed.pipeline_state.qpos[16]), 2.0),
                               atol=1e-4)
    # the picture's block path reads the same xy from the observation, one block
    np.testing.assert_allclose(env.block_path_xy(pushed.obs), [[block_x, 8.0 + float(pushed.pipeline_state.qpos[16])]],
                               atol=1e-4)
    np.testing.assert_allclose(env.block_path_xy(jnp.stack([idle.obs, pushed.obs]))[:, 0, 0], [0.0, block_x], atol=1e-4)
    # the block stops at the east wall (x = 12): its centre at 12 - 3.92, give or take the
    # soft contact's give under the ant's pushing with twice its weight
    far = s.push(pushed, "torso", (20.0, 0.0, 0.0), seconds=12)
    assert float(far.pipeline_state.qpos[15]) < 12.0 - A.BLOCK_HALF + 0.15
    assert np.all(np.isfinite(np.asarray(far.pipeline_state.qpos)))


@pytest.mark.parametrize("block_x,force_y,stopped", [
    (7.0, -1.0, True),    # shifted east under the wall cell at (8, 0): pushed north (-y) into it
    (7.0, 1.0, True),     # the same, pushed south into the wall cell at (8, 16)
    (-7.0, 1.0, True),    # shifted west, pushed south into the wall cell at (-8, 16)
    (-7.0, -1.0, False),  # shifted west, pushed north: the cell at (-8, 0) is open
    (0.0, -1.0, False),   # in its column, pushed north: the ant's start cell is open
])
def test_block_is_stopped_by_the_inner_walls_it_can_reach(scene, block_x, force_y, stopped):
    """Push's block moves on x and y joints limited to one cell each way, so the limits stop it
    at the outer walls; the three inner wall cells diagonal to its start stop it by contact."""
    s = scene("ant_push")
    env = s.env
    state = s.reset(jax.random.key(10))
    qpos = np.asarray(state.pipeline_state.qpos).copy()
    qpos[:2] = (0.0, 16.0)  # the ant out of the way, in the open cell south of the block
    qpos[15:17] = (block_x, 0.0)
    state = s.set(state, qpos=qpos, qvel=np.zeros(env.mj_model.nv))
    # 0.2 N on a block of 0.01: 20 m/s^2, 8 m (to its joint's limit) in about a second unstopped
    pushed = s.push(state, "block", (0.0, 0.2 * force_y, 0.0), seconds=3)
    block = np.asarray(pushed.pipeline_state.qpos[15:17])
    assert np.all(np.isfinite(np.asarray(pushed.pipeline_state.qpos)))
    assert abs(block[0] - block_x) < 0.1, block  # pushed along y only, it keeps its x
    if stopped:  # against the wall 0.08 m away, give or take the soft contact's give
        assert abs(block[1]) < 0.3, block
    else:
        assert abs(block[1]) > 7.0, block


def test_block_falls_into_the_chasm_and_not_before(scene):
    s = scene("ant_fall")
    state = s.reset(jax.random.key(10))
    nv = s.env.mj_model.nv
    on_floor = s.push(s.set(state, qvel=np.zeros(nv)), "torso", (0, 0, 0), seconds=2)
    np.testing.assert_allclose(on_floor.pipeline_state.qpos[16], 0.0, atol=0.02)  # rests on the raised floor
    # pushed in +y to the chasm (its joint's end, centre y = 16): it drops 4 m, level with the floor
    qpos = np.asarray(state.pipeline_state.qpos).copy()
    qpos[15] = 6.0
    moved = s.set(state, qpos=qpos, qvel=np.zeros(nv))
    fallen = s.push(moved, "block", (0.0, 0.5, 0.0), seconds=6)
    y, z = (float(v) for v in fallen.pipeline_state.qpos[15:17])
    assert y > 7.9 and z < -3.9, (y, z)
    np.testing.assert_allclose(fallen.obs[33:36], (8.0, 8.0 + y, 6.0 + z), atol=1e-3)
    np.testing.assert_allclose(s.env.block_path_xy(fallen.obs), [[8.0, 8.0 + y]], atol=1e-3)


def test_grid_boxes_cover_exactly_the_wall_cells():
    for rows in (A.MAZE_ROWS, A.PUSH_ROWS, A.FALL_ROWS):
        origin = ant_model.find_cell(rows, "r")
        boxes = ant_model.grid_boxes(rows, 8.0, origin, (0.0, 4.0))
        assert len(boxes) < sum(r.count("1") for r in rows)  # merged
        for i, row in enumerate(rows):
            for j, c in enumerate(row):
                centre = np.array([8.0 * (j - origin[1]), 8.0 * (i - origin[0]), 2.0])
                covered = sum(bool(_inside(centre[None], b, 0.0)[0]) for b in boxes)
                assert covered == (1 if c == "1" else 0), (rows, i, j)


# ---- long rollouts and auto-reset ---------------------------------------------------------------
@pytest.mark.parametrize("name,skill", [("ant", "right"), *[(n, None) for n in TASK_NAMES]])
def test_random_rollout_of_1000_steps_stays_finite(scene, name, skill):
    s = scene(name, skill)
    key = jax.random.key(11)
    state = s.reset(key)
    actions = np.asarray(jax.random.uniform(key, (1000, 8), minval=-1.0, maxval=1.0))
    for t in range(1000):
        state = s.step(state, actions[t])
        if t % 100 == 99 or float(state.done):
            finite = [np.all(np.isfinite(np.asarray(x))) for x in
                      (state.obs, state.reward, state.pipeline_state.qpos, state.pipeline_state.qvel)]
            assert all(finite), (name, t)
            assert float(state.metrics["unstable"]) == 0.0
        if float(state.done):
            # the 150-torque ant hops wildly at random: it may fall over or stumble on a goal
            why = "success" if name != "ant" else "reward_survive"
            assert float(state.metrics[why]) == (1.0 if name != "ant" else 0.0), (name, t)
            state = s.reset(jax.random.fold_in(key, t))


def test_auto_reset_on_an_ant_scene(scene):
    env = scene("ant", "up").env
    wrapped = EpisodeAutoReset(env, 3)
    step = jax.jit(wrapped.step)
    state = jax.jit(wrapped.reset)(jax.random.key(12))
    first = np.asarray(state.obs)
    for t in range(3):
        state = step(state, jnp.zeros(8))
    assert float(state.done) == 1.0 and float(state.info["truncation"]) == 1.0
    assert float(state.info["steps"]) == 0.0
    assert not np.allclose(np.asarray(state.obs), first)  # a fresh start, not the first one replayed
    np.testing.assert_allclose(state.obs[0], A.START_HEIGHT, atol=1e-6)
