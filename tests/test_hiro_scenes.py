"""HIRO's scenes: their training and test goals, the registry's evaluation variants and
aliases, and the point-mass maze (walls, reward, observation, time limit, the point-mass
skills on it).

The maze's programs compile once per module: one reset and one 100-step rollout of given
actions (``maze`` fixture), so every physics check here is a rollout of that program.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from composer import skills
from envs_mjx import ant as A
from envs_mjx import pointmass as P
from envs_mjx import registry

HIRO = ("ant_maze", "ant_push", "ant_fall")
KEYS = jax.random.split(jax.random.key(0), 1000)


def _goals(scene) -> np.ndarray:
    return np.asarray(jax.vmap(scene.sample_goal)(KEYS))


# ---- goal modes ---------------------------------------------------------------------------------
@pytest.mark.parametrize("cls,box", [
    (A.AntMaze, ((-4.0, -4.0), (20.0, 20.0))),
    (A.AntPush, ((-12.0, -4.0), (12.0, 20.0))),
    (P.PointMassMaze, ((-1.0, -1.0), (5.0, 5.0))),
])
def test_training_goals_fill_their_box(cls, box):
    goals = _goals(cls(goals="train"))
    lo, hi = np.array(box)
    assert np.all(goals >= lo) and np.all(goals <= hi)
    # uniform over the whole box: its corners' neighbourhoods are reached, and each tenth of
    # each axis holds about a tenth of the goals
    span = hi - lo
    assert np.all(goals.min(0) < lo + 0.01 * span) and np.all(goals.max(0) > hi - 0.01 * span)
    for k in range(2):
        counts = np.histogram(goals[:, k], bins=10, range=(lo[k], hi[k]))[0]
        assert counts.min() > 60, counts
    assert len({tuple(g) for g in np.round(goals, 4)}) == len(goals)  # a new goal for each key


@pytest.mark.parametrize("cls,goal", [
    (A.AntMaze, (0.0, 16.0)), (A.AntPush, (0.0, 19.0)), (A.AntFall, (0.0, 27.0, 4.5)),
    (P.PointMassMaze, (0.0, 4.0)),
])
def test_test_goal_is_fixed(cls, goal):
    scene = cls(goals="test")
    goals = _goals(scene)
    np.testing.assert_array_equal(goals, np.broadcast_to(np.float32(goal), goals.shape))
    if cls is A.AntFall:  # HIRO trains Fall at its test goal too
        np.testing.assert_array_equal(_goals(A.AntFall()), goals)
    with pytest.raises(ValueError, match=r"^goals must be 'train' or 'test', got 'eval'$"):
        cls(goals="eval")


def test_training_is_the_default():
    for cls in (A.AntMaze, A.AntPush, A.AntFall, P.PointMassMaze):
        assert cls().goals_mode == "train", cls


def test_reset_uses_the_variants_goal():
    """Through the registry, end to end: the goal in info, in the observation, and the
    initial distance from the start to it."""
    key = jax.random.key(5)
    train, test = registry.make("ant_push"), registry.make_evaluation("ant_push")
    for env, expect in ((train, None), (test, (0.0, 19.0))):
        state = env.reset(key)
        goal = np.asarray(state.info["goal"])
        np.testing.assert_array_equal(np.asarray(state.obs)[29:31], goal)  # after the torso's xy
        np.testing.assert_allclose(state.info["initial_distance"], np.linalg.norm(goal), rtol=1e-5)  # starts at 0
        if expect is None:
            assert not np.allclose(goal, (0.0, 19.0)) and -12 <= goal[0] <= 12 and -4 <= goal[1] <= 20
        else:
            np.testing.assert_array_equal(goal, expect)


# ---- registry -------------------------------------------------------------------------------------
def test_evaluation_variants():
    for name in HIRO:
        for suffix, torque in (("", 150.0), ("_low_torque", 30.0)):
            train, test = registry.make(name + suffix), registry.make_evaluation(name + suffix)
            assert type(train) is type(test) and train.torque == test.torque == torque, name + suffix
            assert (train.goals_mode, test.goals_mode) == ("train", "test"), name + suffix
    assert registry.make("pointmass_maze").goals_mode == "train"
    assert registry.make_evaluation("pointmass_maze").goals_mode == "test"
    # Every other task is evaluated as it trains.
    hiro = {n + s for n in HIRO for s in ("", "_low_torque")} | {"pointmass_maze"}
    assert set(registry.EVALUATION_TASKS) == hiro
    for name in ("pointmass", "ant_cross_maze"):
        assert type(registry.make_evaluation(name)) is type(registry.make(name))
    np.testing.assert_allclose(registry.make_evaluation("pointmass").goals, P.DIAGONAL_GOALS, rtol=1e-6)


def test_aliases():
    for alias, name in (("antmaze", "ant_maze"), ("antpush", "ant_push"), ("antfall", "ant_fall")):
        assert registry.canonical(alias) == name and registry.canonical(name) == name
        env, canon = registry.make(alias), registry.make(name)
        assert type(env) is type(canon) and env.torque == canon.torque == 150.0 and env.goals_mode == "train"
        assert env.observation_size == canon.observation_size
        evaluated = registry.make_evaluation(alias)
        assert type(evaluated) is type(canon) and evaluated.goals_mode == "test" and evaluated.torque == 150.0
        assert registry.skill_family(alias) == registry.skill_family(name) == "ant"
        assert registry.skill_names(alias) == ["up", "down", "left", "right"]
        skill = registry.make_skill_task(alias, "left")
        assert isinstance(skill, A.AntMove) and skill.direction_name == "left" and skill.torque == 150.0
        assert alias not in registry.known_scenes() and name in registry.known_scenes()
    for call in (registry.make, registry.make_evaluation, registry.skill_family, registry.skill_names):
        with pytest.raises(registry.UnknownSceneError,
                           match=r"unknown scene 'antlabyrinth'; known scenes: ant_cross_maze, .*pointmass_maze.*"
                                 r"\(aliases: antfall = ant_fall, antmaze = ant_maze, antpush = ant_push\)"):
            call("antlabyrinth")


def test_point_mass_maze_in_the_registry():
    assert "pointmass_maze" in registry.known_scenes()
    assert registry.skill_family("pointmass_maze") == "pointmass"
    assert registry.skill_names("pointmass_maze") == ["up", "down", "left", "right"]
    assert registry.make_skill_task("pointmass_maze", "up").direction_name == "up"


# ---- the point-mass maze ---------------------------------------------------------------------
EPISODE = 100


@pytest.fixture(scope="module")
def maze():
    """The training maze, its jitted reset, and a jitted rollout of 100 given actions from a
    state (returns the final state and each step's positions, velocities, observations,
    rewards, done flags and metrics)."""
    env = registry.make("pointmass_maze")

    def rollout(state, actions):
        def step(s, a):
            s = env.step(s, a)
            return s, (s.pipeline_state.qpos, s.pipeline_state.qvel, s.obs, s.reward, s.done, s.metrics)

        return jax.lax.scan(step, state, actions)

    return env, jax.jit(env.reset), jax.jit(rollout)


def _at(state, xy, goal=None):
    """The state with the mass at rest at ``xy`` (and the goal set to ``goal``)."""
    data = state.pipeline_state.replace(qpos=jnp.asarray(xy, jnp.float32), qvel=jnp.zeros(2))
    info = state.info if goal is None else {**state.info, "goal": jnp.asarray(goal, jnp.float32)}
    return state.replace(pipeline_state=data, info=info)


def _held(*segments):
    """Actions: (action, steps) segments, then zeros up to the episode's length."""
    actions = [np.tile(np.float32(a), (n, 1)) for a, n in segments]
    rest = EPISODE - sum(n for _, n in segments)
    return jnp.asarray(np.concatenate(actions + [np.zeros((rest, 2), np.float32)]))


# How far the mass may overlap a wall: at its top speed of 1 it moves 5 cm per 0.05 s physics
# step, so it can be that deep in when the contact first acts; at rest against a wall, 0.5 cm.
OVERLAP = 0.06


def _wall_gap(env, xy) -> np.ndarray:
    """Each position's distance (xy) to the nearest wall box, minus the mass's radius."""
    xy = np.asarray(xy).reshape(-1, 2)
    gaps = []
    for box in env.walls:
        lo, hi = box.lower()[:2], box.upper()[:2]
        gaps.append(np.linalg.norm(np.maximum(np.maximum(lo - xy, xy - hi), 0.0), axis=-1))
    return np.min(gaps, axis=0) - float(env.mj_model.geom("mass").size[0])


def test_maze_layout():
    env = P.PointMassMaze()
    assert env.cell == 2.0 and env.success_radius == 1.25 and env.episode_length == EPISODE
    assert env.dt == pytest.approx(0.25)  # the point-mass skills' control step
    # Five boxes (the outer ring's sides and the inner wall), one contact pair each.
    assert len(env.walls) == 5 and env.mj_model.npair == 5
    # Every wall cell of HIRO's rows is inside a box, every free cell outside all of them.
    oi, oj = 1, 1  # the robot's cell
    for i, row in enumerate(A.MAZE_ROWS):
        for j, c in enumerate(row):
            centre = np.array([[2.0 * (j - oj), 2.0 * (i - oi)]])
            inside = _wall_gap(env, centre)[0] < 0
            assert inside == (c == "1"), (i, j, c)
    # The inner wall separates the start's row from the far end's: x in [-1, 3], y in [1, 3].
    inner = env.walls[-1]
    np.testing.assert_allclose(inner.lower()[:2], (-1.0, 1.0))
    np.testing.assert_allclose(inner.upper()[:2], (3.0, 3.0))


def test_walls_stop_the_mass(maze):
    env, reset, rollout = maze
    start = reset(jax.random.key(0))
    runs = {
        "left wall": (_at(start, (0.0, 0.0)), _held(((-1.0, 0.0), EPISODE)), 0, -0.9),
        "inner wall from below": (_at(start, (0.0, 0.0)), _held(((0.0, 1.0), EPISODE)), 1, 0.9),
        "inner wall from above": (_at(start, (0.0, 4.0)), _held(((0.0, -1.0), EPISODE)), 1, 3.1),
        "top wall": (_at(start, (0.0, 4.0)), _held(((0.0, 1.0), EPISODE)), 1, 4.9),
    }
    for what, (state, actions, axis, face) in runs.items():
        _, (qpos, _, _, _, _, _) = rollout(state, actions)
        qpos = np.asarray(qpos)
        # pressed against the wall's face (the mass's radius, 0.1, from it), never deep into it
        assert abs(qpos[-1, axis] - face) < 0.01, (what, qpos[-1])
        assert _wall_gap(env, qpos).min() > -OVERLAP, what
        np.testing.assert_allclose(qpos[:, 1 - axis], state.pipeline_state.qpos[1 - axis], atol=1e-4)  # no drift
    # Along the free corridor the mass moves at its top speed, 1 m/s, to the corridor's end.
    _, (qpos, qvel, _, _, _, _) = rollout(_at(start, (0.0, 0.0)), _held(((1.0, 0.0), 30)))
    qpos, qvel = np.asarray(qpos), np.asarray(qvel)
    assert abs(qpos[-1, 0] - 4.9) < 0.01 and np.abs(qpos[:, 1]).max() < 1e-4
    np.testing.assert_allclose(qvel[2:15, 0], 1.0, atol=0.02)
    np.testing.assert_allclose(qpos[8, 0] - qpos[4, 0], 1.0, atol=0.02)  # 4 steps of 0.25 s


def test_the_far_end_is_reachable_and_scored(maze):
    """Right along the corridor, up, and left to the far end: well inside the episode, with
    HIRO's reward and success, and the episode goes on at the goal."""
    env, reset, rollout = maze
    test_goal = registry.make_evaluation("pointmass_maze").test_goal
    state = _at(reset(jax.random.key(1)), (0.0, 0.0), goal=test_goal)
    final, (qpos, qvel, obs, reward, done, metrics) = rollout(state, _held(((1.0, 0.0), 20), ((0.0, 1.0), 16),
                                                                          ((-1.0, 0.0), 24)))
    qpos, reward, obs = np.asarray(qpos), np.asarray(reward), np.asarray(obs)
    distance = np.linalg.norm(qpos - np.float32(test_goal), axis=-1)
    np.testing.assert_allclose(reward, -distance, rtol=1e-5, atol=1e-6)
    np.testing.assert_allclose(metrics["distance"], distance, rtol=1e-5, atol=1e-6)
    np.testing.assert_array_equal(metrics["success"], (distance < 1.25).astype(np.float32))
    assert distance[59] < 1.0 and metrics["success"][59:].all()  # there after 60 of the 100 steps
    # first within the radius on the way back left along the far row, past the inner wall's end
    first = int(np.argmax(np.asarray(metrics["success"]) > 0))
    assert 40 < first < 60 and qpos[first, 1] > 3.1 and qpos[first, 0] < 1.25
    assert _wall_gap(env, qpos).min() > -OVERLAP
    assert not np.asarray(done).any()  # no end at the goal: only the time limit ends it
    np.testing.assert_array_equal(obs[:, 4:], np.broadcast_to(np.float32(test_goal), (EPISODE, 2)))


def test_observation_reward_and_no_early_end(maze):
    env, reset, rollout = maze
    assert (env.split.skill, env.split.goal, env.observation_size, env.action_size) == (4, 2, 6, 2)
    state = reset(jax.random.key(2))
    obs0, goal = np.asarray(state.obs), np.asarray(state.info["goal"])
    np.testing.assert_array_equal(obs0[:2], state.pipeline_state.qpos)
    np.testing.assert_array_equal(obs0[2:4], 0.0)
    np.testing.assert_array_equal(obs0[4:], goal)
    assert np.abs(obs0[:2]).max() <= 0.5  # the start: within a quarter cell of the origin
    np.testing.assert_allclose(state.info["initial_distance"], np.linalg.norm(obs0[:2] - goal), rtol=1e-6)
    np.testing.assert_allclose(state.metrics["distance"], state.info["initial_distance"])
    # Random actions held for 10 steps each (into and along the walls), over four episodes' worth.
    held = jax.random.uniform(jax.random.key(3), (4, EPISODE // 10, 1, 2), minval=-1.5, maxval=1.5)
    for actions in jnp.broadcast_to(held, (4, EPISODE // 10, 10, 2)).reshape(4, EPISODE, 2):
        state, (qpos, qvel, obs, reward, done, metrics) = rollout(state, actions)
        qpos, qvel, obs = np.asarray(qpos), np.asarray(qvel), np.asarray(obs)
        np.testing.assert_array_equal(obs[:, :2], qpos)
        np.testing.assert_array_equal(obs[:, 2:4], qvel)
        np.testing.assert_array_equal(obs[:, 4:], np.broadcast_to(goal, (EPISODE, 2)))
        np.testing.assert_array_equal(env.path_xy(obs), qpos)
        distance = np.linalg.norm(qpos - goal, axis=-1)
        np.testing.assert_allclose(reward, -distance, rtol=1e-5, atol=1e-6)
        np.testing.assert_array_equal(metrics["success"], (distance < 1.25).astype(np.float32))
        assert not np.asarray(done).any() and not np.asarray(metrics["invalid_action"]).any()
        # speed at most 1 per axis (a contact pushing the mass back out of a wall adds a little)
        assert np.abs(qvel).max() < 1.01
        assert _wall_gap(env, qpos).min() > -OVERLAP
    # A non-finite action is refused: flagged, the episode ends, the state stays finite.
    _, (qpos, _, _, _, done, metrics) = rollout(state, _held(((np.nan, 0.0), 1)))
    assert float(done[0]) == 1.0 and float(metrics["invalid_action"][0]) == 1.0
    assert np.isfinite(np.asarray(qpos)).all()


def test_point_mass_skills_apply(maze):
    env, reset, _ = maze
    names = registry.skill_names("pointmass_maze")
    skill_set = skills.load_set("pointmass", names)
    skill_set.check_scene("pointmass_maze", env.split.skill, env.action_size)
    with pytest.raises(skills.SkillError, match="observations of size 4"):
        skill_set.check_scene("pointmass_maze", env.observation_size, env.action_size)

    # The right skill, fed the skill part of the maze's observation, runs the corridor to its end.
    right = names.index("right")

    @jax.jit
    def run(state):
        def step(s, _):
            mean, _ = skill_set.distributions(env.split.skill_part(s.obs))
            s = env.step(s, jnp.tanh(mean[right]))
            return s, s.pipeline_state.qpos

        return jax.lax.scan(step, state, None, length=20)[1]

    qpos = np.asarray(run(reset(jax.random.key(0))))
    assert qpos[-1, 0] > 4.8 and np.all(np.abs(qpos[:, 1]) < 0.9)
