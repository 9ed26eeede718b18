"""HalfCheetah (run, jump, Hurdle) and the 2-D pusher (down, left, the task): shapes, reward
terms by hand, hurdle collision and counting, goal termination, the puck moving only when
touched, and long random rollouts. Each scene's reset and step compile once (conftest's
``scene`` fixture)."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from mujoco import mjx

from conftest import types_of
from envs_mjx import cheetah as C
from envs_mjx import pusher as P
from envs_mjx import registry


@pytest.mark.parametrize("family,skill,size,action", [
    ("halfcheetah_hurdle", None, 19, 6), ("halfcheetah", "run", 17, 6), ("halfcheetah", "jump", 17, 6),
    ("pusher", None, 12, 3), ("pusher", "down", 10, 3), ("pusher", "left", 10, 3),
])
def test_shapes_and_no_recompile(family, skill, size, action):
    env = registry.make_skill_task(family, skill) if skill else registry.make(family)
    assert env.observation_size == size and env.action_size == action
    state = jax.eval_shape(env.reset, jax.random.key(0))
    assert state.obs.shape == (size,) and state.obs.dtype == jnp.float32
    nxt = jax.eval_shape(env.step, state, jax.ShapeDtypeStruct((action,), jnp.float32))
    assert types_of(nxt) == types_of(state)


def test_registry_entries():
    assert registry.skill_family("halfcheetah_hurdle") == "halfcheetah"
    assert registry.skill_names("halfcheetah_hurdle") == ["run", "jump"]
    assert registry.skill_names("pusher") == ["down", "left"]
    assert registry.make("halfcheetah_hurdle").split.goal == 2
    # the skills see the arm and the puck, not the goal
    assert registry.make("pusher").split == registry.make("pusher").split.__class__(skill=10, goal=2)
    assert registry.make_skill_task("pusher", "down").split.goal == 0
    with pytest.raises(ValueError, match="known"):
        P.PusherPush("up")


# ---- HalfCheetah -----------------------------------------------------------------------------
def test_run_reward_by_hand(scene):
    s = scene("halfcheetah", "run")
    state = s.reset(jax.random.key(1))
    action = jnp.linspace(-0.9, 0.9, 6)
    nxt = s.step(state, action)
    vx = (float(nxt.pipeline_state.qpos[0]) - float(state.pipeline_state.qpos[0])) / 0.05
    np.testing.assert_allclose(nxt.metrics["reward_forward"], vx, rtol=1e-4, atol=1e-6)
    assert float(nxt.metrics["reward_rise"]) == 0.0 and float(nxt.metrics["reward_height"]) == 0.0
    np.testing.assert_allclose(nxt.metrics["reward_control"], -0.1 * float(jnp.sum(action**2)), rtol=1e-5)
    np.testing.assert_allclose(nxt.reward, vx - 0.1 * float(jnp.sum(action**2)), rtol=1e-4, atol=1e-5)
    np.testing.assert_allclose(nxt.obs, np.concatenate([nxt.pipeline_state.qpos[1:], nxt.pipeline_state.qvel]))


def test_jump_reward_by_hand(scene):
    s = scene("halfcheetah", "jump")
    state = s.reset(jax.random.key(2))
    qvel = np.zeros(9, np.float32)
    qvel[:2] = (1.0, 3.0)  # forward and up
    state = s.set(state, qvel=qvel)
    nxt = s.step(state, jnp.zeros(6))
    before, after = np.asarray(state.pipeline_state.qpos), np.asarray(nxt.pipeline_state.qpos)
    vx, vz = (after[:2] - before[:2]) / 0.05
    assert vz > 0.5
    m = nxt.metrics
    np.testing.assert_allclose(m["reward_rise"], vz, rtol=1e-4)
    np.testing.assert_allclose(m["reward_height"], 2.0 * m["clearance"], rtol=1e-5)
    np.testing.assert_allclose(m["reward_forward"], 0.1 * vx, rtol=1e-4, atol=1e-6)
    np.testing.assert_allclose(m["height"], 0.7 + after[1], rtol=1e-5)


def test_clearance_is_the_lowest_point_above_the_floor(scene):
    """Lifted by h with the joints straight, the cheetah's lowest capsule point rises by h."""
    s = scene("halfcheetah", "jump")
    state = s.reset(jax.random.key(3))
    ground = s.set(state, qpos=np.zeros(9, np.float32), qvel=np.zeros(9))
    lifted = s.set(state, qpos=np.array([0, 0.5, 0, 0, 0, 0, 0, 0, 0], np.float32), qvel=np.zeros(9))
    from mujoco import mjx
    low = float(s.env.clearance(mjx.kinematics(s.env.mjx_model, ground.pipeline_state)))
    high = float(s.env.clearance(mjx.kinematics(s.env.mjx_model, lifted.pipeline_state)))
    np.testing.assert_allclose(high - low, 0.5, atol=1e-4)
    settled = ground
    for _ in range(20):  # dropped from its pose 7.6 cm up, it comes to rest on the floor
        settled = s.step(settled, jnp.zeros(6))
    assert 0.05 < low < 0.1 and float(settled.metrics["clearance"]) < 0.01
    assert float(settled.metrics["upright"]) == 1.0
    on_back = s.set(state, qpos=np.array([0, 0.5, np.pi, 0, 0, 0, 0, 0, 0], np.float32), qvel=np.zeros(9))
    flipped = s.step(on_back, jnp.zeros(6))
    assert float(flipped.metrics["upright"]) == 0.0 and float(flipped.done) == 1.0


def _place(s, state, x, z=0.0):
    qpos = np.zeros(9, np.float32)
    qpos[0], qpos[1] = x, z
    return s.set(state, qpos=qpos, qvel=np.zeros(9))


def test_hurdle_counting_and_task_part(scene):
    s = scene("halfcheetah_hurdle")
    state = s.reset(jax.random.key(3))
    nxt = s.step(_place(s, state, 5.0), jnp.zeros(6))
    back_x = float(nxt.obs[17] - nxt.obs[18])
    assert 4.0 < back_x < 5.0  # the back foot is behind the torso's centre
    assert float(nxt.obs[17]) == 7.0  # the next bar ahead of the back foot
    assert float(nxt.metrics["hurdles_ahead"]) == 3.0  # 7, 11 and 15
    m = nxt.metrics
    torso = np.array([float(nxt.pipeline_state.qpos[0]), 0.7 + float(nxt.pipeline_state.qpos[1])])
    distance = np.linalg.norm(torso - np.array(C.GOAL))
    np.testing.assert_allclose(m["reward_distance"], -0.1 * distance, rtol=1e-4)
    np.testing.assert_allclose(m["reward_hurdles"], -3.0)
    assert float(m["collision"]) == 0.0 and float(m["success"]) == 0.0 and float(nxt.done) == 0.0
    # past the last counted bar: the next one is scenery, none is counted
    nxt = s.step(_place(s, state, 17.0), jnp.zeros(6))
    assert float(nxt.metrics["hurdles_ahead"]) == 0.0 and float(nxt.obs[17]) == 19.0


def test_hurdle_collision_is_detected(scene):
    s = scene("halfcheetah_hurdle")
    state = s.reset(jax.random.key(4))
    state = _place(s, state, 1.9, z=-0.2)  # low, the front foot just behind the bar at x = 3
    qvel = np.zeros(9, np.float32)
    qvel[0] = 4.0  # running into it
    state = s.set(state, qvel=qvel)
    hits = 0
    for _ in range(10):
        state = s.step(state, jnp.zeros(6))
        hits += float(state.metrics["collision"])
        if float(state.metrics["collision"]):
            np.testing.assert_allclose(state.metrics["reward_collision"], -2.0)
    assert hits > 0
    assert np.all(np.isfinite(np.asarray(state.pipeline_state.qpos)))


def test_goal_pays_and_ends_the_episode(scene):
    s = scene("halfcheetah_hurdle")
    state = s.reset(jax.random.key(5))
    nxt = s.step(_place(s, state, 12.0, z=-0.2), jnp.zeros(6))
    assert float(nxt.metrics["success"]) == 1.0 and float(nxt.done) == 1.0
    np.testing.assert_allclose(nxt.metrics["reward_goal"], 1000.0)


# ---- Pusher ------------------------------------------------------------------------------------
def test_pusher_reset_ranges_and_observation(scene):
    s = scene("pusher")
    states = [s.reset(jax.random.key(k)) for k in range(20)]
    pucks = np.array([np.asarray(st.pipeline_state.qpos[3:5]) for st in states])
    assert pucks[:, 0].min() >= 0.3 and pucks[:, 0].max() <= 1.0
    assert pucks[:, 1].min() >= -1.0 and pucks[:, 1].max() <= -0.4
    joints = np.array([np.asarray(st.pipeline_state.qpos[:3]) for st in states])
    assert np.abs(joints).max() <= 0.1
    obs = np.asarray(states[0].obs)
    np.testing.assert_allclose(obs[6:8], P.fingertip(states[0].pipeline_state.qpos), atol=1e-6)
    np.testing.assert_allclose(obs[8:10], pucks[0])
    np.testing.assert_allclose(obs[10:12], (-1.0, -1.0))


def test_fingertip_matches_mujoco(scene):
    s = scene("pusher")
    state = s.reset(jax.random.key(6))
    for action in ([0.5, -0.3, 0.8], [0.0, 1.0, -1.0], [0.0, 0.0, 0.0]):
        state = s.step(state, jnp.array(action))
        data = mjx.kinematics(s.env.mjx_model, state.pipeline_state)
        tip = np.asarray(data.geom_xpos[s.env.mj_model.geom("fingertip").id, :2])
        np.testing.assert_allclose(P.fingertip(state.pipeline_state.qpos), tip, atol=1e-5)
        np.testing.assert_allclose(state.obs[6:8], tip, atol=1e-5)


def test_pusher_reward_by_hand(scene):
    s = scene("pusher")
    state = s.reset(jax.random.key(7))
    action = jnp.array([0.5, -0.5, 0.2])
    nxt = s.step(state, action)
    qpos = np.asarray(nxt.pipeline_state.qpos)
    puck, tip = qpos[3:5], np.asarray(P.fingertip(nxt.pipeline_state.qpos))
    expected = -np.linalg.norm(puck - (-1, -1)) - 0.1 * np.linalg.norm(tip - puck) - 0.1 * float(jnp.sum(action**2))
    np.testing.assert_allclose(nxt.reward, expected, rtol=1e-5)
    # the skills measure the distance to their line only
    down = scene("pusher", "down")
    st = down.reset(jax.random.key(7))
    np.testing.assert_allclose(st.info["goal"], (float(st.pipeline_state.qpos[3]), -1.0))
    np.testing.assert_allclose(st.obs, s.reset(jax.random.key(7)).obs[:10])  # the task's without its goal
    nd = down.step(st, action)
    np.testing.assert_allclose(nd.metrics["distance"], abs(float(nd.pipeline_state.qpos[4]) + 1.0), rtol=1e-5)


def test_puck_moves_only_when_touched(scene):
    s = scene("pusher")
    state = s.reset(jax.random.key(8))
    start = np.asarray(state.pipeline_state.qpos[3:5])
    moved = state
    for _ in range(20):  # the arm swings up and away (+y): it never reaches the puck below it
        moved = s.step(moved, jnp.array([1.0, 0.0, 0.0]))
    np.testing.assert_allclose(moved.pipeline_state.qpos[3:5], start, atol=1e-6)
    assert float(moved.pipeline_state.qpos[0]) > 0.3
    # swinging down (-y) sweeps the arm through the puck's place: it is pushed
    pushed = state
    for _ in range(30):
        pushed = s.step(pushed, jnp.array([-1.0, 0.0, 0.0]))
    assert np.linalg.norm(np.asarray(pushed.pipeline_state.qpos[3:5]) - start) > 0.05


# ---- long rollouts -------------------------------------------------------------------------------
@pytest.mark.parametrize("family,skill", [("halfcheetah_hurdle", None), ("halfcheetah", "jump"), ("pusher", None)])
def test_random_rollout_of_1000_steps_stays_finite(scene, family, skill):
    s = scene(family, skill)
    key = jax.random.key(9)
    state = s.reset(key)
    actions = np.asarray(jax.random.uniform(key, (1000, s.env.action_size), minval=-1.0, maxval=1.0))
    for t in range(1000):
        state = s.step(state, actions[t])
        if t % 100 == 99 or float(state.done):
            leaves = (state.obs, state.reward, state.pipeline_state.qpos, state.pipeline_state.qvel)
            assert all(np.all(np.isfinite(np.asarray(x))) for x in leaves), (family, t)
            assert float(state.metrics["unstable"]) == 0.0 and float(state.metrics["invalid_action"]) == 0.0
        if float(state.done):  # the hurdle task ends at its goal, the cheetah's skills when it turns over
            if "success" in state.metrics:
                assert float(state.metrics["success"]) == 1.0
            else:
                assert float(state.metrics["upright"]) == 0.0
            state = s.reset(jax.random.fold_in(key, t))


@pytest.mark.parametrize("family,skill,size", [("halfcheetah_hurdle", None, 6), ("pusher", "left", 3)])
def test_bad_actions(scene, family, skill, size):
    s = scene(family, skill)
    state = s.reset(jax.random.key(10))
    with pytest.raises(ValueError, match=rf"expected \(\.\.\., {size}\)"):
        s.step(state, jnp.zeros(size + 1))
    nxt = s.step(state, jnp.full(size, jnp.nan))
    assert float(nxt.done) == 1.0 and float(nxt.metrics["invalid_action"]) == 1.0
    leaves = (nxt.obs, nxt.reward, nxt.pipeline_state.qpos, nxt.pipeline_state.qvel)
    assert all(np.all(np.isfinite(np.asarray(x))) for x in leaves)
