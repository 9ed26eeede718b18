"""The MJX point-mass scenes, brax's wrappers on them, our auto-reset wrapper and the registry."""

from __future__ import annotations

import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from brax.envs.wrappers import training as brax_training

from envs_mjx import pointmass as pm
from envs_mjx import registry
from envs_mjx.wrappers import _OWN, EpisodeAutoReset

DT, KV, N_FRAMES = 0.05, 10.0, 5


def expected_physics(qpos, qvel, ctrl):
    """Velocity actuators (force kv (ctrl - v), mass 1) under MuJoCo's semi-implicit Euler, 5 frames."""
    q, v, c = np.array(qpos, float), np.array(qvel, float), np.clip(np.array(ctrl, float), -1, 1)
    for _ in range(N_FRAMES):
        v = v + DT * KV * (c - v)
        q = q + DT * v
    return q, v


def set_state(state, qpos, qvel, physics_init):
    return state.replace(pipeline_state=physics_init(jnp.asarray(qpos), jnp.asarray(qvel)))


def test_reset_and_step_shapes(pointmass, pm_reset, pm_step):
    assert pointmass.observation_size == 6 and pointmass.action_size == 2
    assert (pointmass.split.skill, pointmass.split.goal) == (4, 2)
    assert pointmass.backend == "mjx" and math.isclose(pointmass.dt, DT * N_FRAMES)
    state = pm_reset(jax.random.key(0))
    assert state.obs.shape == (6,) and state.obs.dtype == jnp.float32
    assert state.reward.shape == () and state.done.shape == ()
    assert set(state.metrics) == {"distance", "success", "invalid_action"}
    assert set(state.info) == {"goal", "initial_distance"}
    np.testing.assert_allclose(state.obs[4:], state.info["goal"])
    np.testing.assert_allclose(state.obs[:2], state.pipeline_state.qpos)
    nxt = pm_step(state, jnp.array([0.5, -0.5]))
    assert nxt.obs.shape == (6,) and nxt.obs.dtype == jnp.float32
    for x in (nxt.reward, nxt.done, *nxt.metrics.values()):
        assert x.shape == () and x.dtype == jnp.float32
    np.testing.assert_array_equal(nxt.info["goal"], state.info["goal"])
    np.testing.assert_allclose(pointmass.split.goal_part(nxt.obs), state.info["goal"])


def test_reward_against_hand_computation(pm_reset, pm_step, pm_physics_init):
    state = pm_reset(jax.random.key(1))
    qpos, qvel, action = [0.3, -0.2], [0.1, 0.0], np.array([0.6, -0.4])
    state = set_state(state, qpos, qvel, pm_physics_init)
    nxt = pm_step(state, jnp.asarray(action))
    q, v = expected_physics(qpos, qvel, action)
    np.testing.assert_allclose(nxt.pipeline_state.qpos, q, atol=1e-5)
    np.testing.assert_allclose(nxt.pipeline_state.qvel, v, atol=1e-5)
    goal = np.asarray(state.info["goal"])
    distance = np.linalg.norm(q - goal)
    assert distance > 1.0
    reward = -0.1 * distance - 0.05 * np.sum(action**2)
    np.testing.assert_allclose(nxt.reward, reward, rtol=1e-5)
    np.testing.assert_allclose(nxt.metrics["distance"], distance, rtol=1e-5)
    assert float(nxt.done) == 0.0 and float(nxt.metrics["success"]) == 0.0
    np.testing.assert_allclose(nxt.obs, np.concatenate([q, v, goal]), atol=1e-5)


def test_success_ends_the_episode(pm_reset, pm_step, pm_physics_init):
    state = pm_reset(jax.random.key(2))
    goal = np.asarray(state.info["goal"])
    state = set_state(state, goal - np.array([0.5, 0.0]), [0.0, 0.0], pm_physics_init)
    nxt = pm_step(state, jnp.zeros(2))
    distance = np.linalg.norm(np.asarray(nxt.pipeline_state.qpos) - goal)
    assert distance < pm.SUCCESS_RADIUS
    assert float(nxt.metrics["success"]) == 1.0 and float(nxt.done) == 1.0
    np.testing.assert_allclose(nxt.reward, -0.1 * distance + 1.0, rtol=1e-5)
    # just outside the radius: no success, the episode goes on
    state = set_state(state, goal - np.array([1.2, 0.0]), [0.0, 0.0], pm_physics_init)
    nxt = pm_step(state, jnp.zeros(2))
    assert float(nxt.metrics["success"]) == 0.0 and float(nxt.done) == 0.0


def test_goals_and_start_distribution(pointmass):
    states = jax.jit(jax.vmap(pointmass.reset))(jax.random.split(jax.random.key(3), 2000))
    goals = np.asarray(states.info["goal"])
    np.testing.assert_allclose(np.linalg.norm(goals, axis=1), 5.0, rtol=1e-6)
    distinct = np.unique(np.round(goals, 4), axis=0)
    d = 5.0 / math.sqrt(2.0)
    expected = np.array(sorted([(d, d), (-d, d), (-d, -d), (d, -d)]))
    np.testing.assert_allclose(distinct, np.round(expected, 4), atol=1e-4)
    counts = np.array([np.sum(np.all(np.isclose(goals, g, atol=1e-4), axis=1)) for g in expected])
    assert np.all(counts > 400), f"goals are drawn uniformly: {counts}"
    qpos = np.asarray(states.pipeline_state.qpos)
    np.testing.assert_allclose(qpos.var(axis=0), pm.START_VARIANCE, rtol=0.12)
    np.testing.assert_allclose(qpos.mean(axis=0), 0.0, atol=0.05)
    np.testing.assert_array_equal(states.pipeline_state.qvel, 0.0)
    np.testing.assert_allclose(states.info["initial_distance"], np.linalg.norm(qpos - goals, axis=1), rtol=1e-5)


def test_wrong_action_shape_raises_at_trace_time(pointmass, pm_reset):
    state = pm_reset(jax.random.key(4))
    with pytest.raises(ValueError, match=r"expected \(\.\.\., 2\)"):
        jax.eval_shape(pointmass.step, state, jnp.zeros(3))  # tracing only, nothing runs
    with pytest.raises(ValueError, match="shape"):
        jax.jit(pointmass.step)(state, jnp.zeros((2, 1)))


def test_nan_action_ends_episode_with_finite_state(pm_reset, pm_step):
    state = pm_reset(jax.random.key(5))
    for bad in ([jnp.nan, 0.0], [0.3, jnp.inf]):
        nxt = pm_step(state, jnp.array(bad))
        assert float(nxt.metrics["invalid_action"]) == 1.0
        assert float(nxt.done) == 1.0
        for x in (nxt.obs, nxt.reward, nxt.pipeline_state.qpos, nxt.pipeline_state.qvel):
            assert np.all(np.isfinite(x))
    ok = pm_step(state, jnp.array([0.3, 0.2]))
    assert float(ok.metrics["invalid_action"]) == 0.0 and float(ok.done) == 0.0


def test_skill_task_reward(skill_tasks):
    task = skill_tasks("up")
    env = task.env
    assert env.observation_size == 4 and env.split.goal == 0 and env.action_size == 2
    _, traj = task.rollout()
    direction = np.array(pm.DIRECTIONS["up"])
    along = traj["qvel"] @ direction
    expected = along - 0.1 * np.sum(traj["action"] ** 2, axis=-1)
    np.testing.assert_allclose(traj["reward"], expected, rtol=1e-5, atol=1e-6)
    np.testing.assert_allclose(traj["metrics"]["velocity_along"], along, rtol=1e-5, atol=1e-6)
    np.testing.assert_allclose(traj["metrics"]["velocity_across"], np.abs(traj["qvel"][:, 0]), rtol=1e-5, atol=1e-6)
    # drift: the net sideways displacement so far per second, not the mean sideways speed
    steps = np.arange(1, len(traj["qvel"]) + 1)
    np.testing.assert_allclose(traj["metrics"]["drift_across"], np.abs(np.cumsum(traj["qvel"][:, 0])) / steps,
                               rtol=1e-4, atol=1e-6)
    np.testing.assert_allclose(traj["next_obs"][:, 2:], traj["qvel"])
    assert np.all(traj["done"] == 0)


def test_skill_task_unknown_direction():
    with pytest.raises(ValueError, match="diagonal|known"):
        pm.PointMassMove("diagonal")


def test_brax_training_wrappers_run_our_scene(pointmass):
    """brax's Episode/Vmap/AutoReset wrappers, driven as brax drives them: with raw uint32 keys
    (brax's EpisodeWrapper sizes its counters by ``rng.shape[:-1]``, which assumes raw keys)."""
    env = brax_training.wrap(pointmass, episode_length=10)
    reset, step = jax.jit(env.reset), jax.jit(env.step)
    state = reset(jax.random.split(jax.random.PRNGKey(6), 3))
    assert state.obs.shape == (3, 6)
    first_obs = np.asarray(state.obs)
    action = jnp.tile(jnp.array([[1.0, 0.0]]), (3, 1))
    for t in range(10):
        state = step(state, action)
        assert state.obs.shape == (3, 6) and state.reward.shape == (3,)
        if t < 9:
            assert np.all(state.done == 0) and np.all(state.info["truncation"] == 0)
    # the time limit ended every episode, and brax's auto-reset returned to the first state
    np.testing.assert_array_equal(state.done, 1.0)
    np.testing.assert_array_equal(state.info["truncation"], 1.0)
    np.testing.assert_allclose(state.obs, first_obs)


@pytest.fixture(scope="module")
def auto_reset_run(pointmass):
    """4 envs, episodes of 5 steps, 40 steps of a constant push right (no goal is reached)."""
    length, steps = 5, 40
    wrapped = EpisodeAutoReset(pointmass, length)

    @jax.jit
    def run(key):
        state = jax.vmap(wrapped.reset)(jax.random.split(key, 4))

        def body(state, _):
            nxt = jax.vmap(wrapped.step)(state, jnp.tile(jnp.array([[1.0, 0.0]]), (4, 1)))
            return nxt, (state, nxt)

        return jax.lax.scan(body, state, None, length=steps)

    _, (before, after) = jax.device_get(run(jax.random.key(7)))
    return length, steps, before, after


def test_auto_reset_truncates_at_episode_length(auto_reset_run):
    length, steps, before, after = auto_reset_run
    t = np.arange(1, steps + 1)
    boundary = (t % length == 0).astype(np.float32)
    np.testing.assert_array_equal(after.done, np.tile(boundary[:, None], (1, 4)))
    np.testing.assert_array_equal(after.info["truncation"], after.done)  # only the time limit ended them
    np.testing.assert_array_equal(after.info["steps"][:, 0], np.where(boundary > 0, 0, t % length))
    ends = boundary > 0
    np.testing.assert_array_equal(after.info["episode_length"][ends], length)
    # the finished episode's return is the sum of its rewards
    rewards = after.reward.reshape(steps // length, length, 4)
    np.testing.assert_allclose(after.info["episode_return"][ends], rewards.sum(axis=1), rtol=1e-5)


def test_auto_reset_next_obs_is_pre_reset_observation(auto_reset_run, pm_step):
    length, steps, before, after = auto_reset_run
    # where no reset happened, next_obs is the new observation
    cont = after.done == 0
    np.testing.assert_array_equal(after.info["next_obs"][cont], after.obs[cont])
    # at a reset, next_obs is the observation the step reached; obs is the fresh start
    t, env = length - 1, 0
    pre = jax.tree.map(lambda x: x[t, env], before)
    raw = pm_step(pre.replace(info={k: v for k, v in pre.info.items() if k not in _OWN}), jnp.array([1.0, 0.0]))
    np.testing.assert_allclose(after.info["next_obs"][t, env], raw.obs, rtol=1e-6, atol=1e-6)
    assert np.abs(after.obs[t, env, :2]).max() < 1.5  # fresh start near the origin...
    assert after.info["next_obs"][t, env, 0] > before.obs[t, env, 0]  # ...the reached state went on right
    assert not np.allclose(after.obs[t, env], after.info["next_obs"][t, env])
    np.testing.assert_array_equal(after.obs[t, env, 2:4], 0.0)  # the fresh start is at rest


def test_auto_reset_redraws_goals(auto_reset_run):
    _, _, _, after = auto_reset_run
    goals = np.asarray(after.info["goal"])  # (steps, envs, 2)
    for env in range(goals.shape[1]):
        seen = np.unique(np.round(goals[:, env], 4), axis=0)
        assert len(seen) > 1, f"env {env} saw only goal {seen} over 8 episodes"
    np.testing.assert_allclose(after.obs[..., 4:], goals)


def test_registry():
    assert "pointmass" in registry.known_scenes()
    assert registry.skill_names("pointmass") == ["up", "down", "left", "right"]
    with pytest.raises(registry.UnknownSceneError, match="known scenes: ant_cross_maze, .*pointmass"):
        registry.make("nope")
    with pytest.raises(registry.UnknownSceneError, match="pointmass"):
        registry.make_skill_task("nope", "up")
    with pytest.raises(registry.UnknownSceneError, match="up, down, left, right"):
        registry.make_skill_task("pointmass", "jump")
    assert isinstance(registry.make("pointmass"), pm.PointMassMultiGoal)
    assert registry.make_skill_task("pointmass", "left").direction_name == "left"


def test_scenes_of_one_model_share_one_traced_physics_step(monkeypatch):
    """MjxScene._physics: scenes built from equal models step through the same jitted mjx.step,
    traced once per input shape however many programs and call sites use it; a scene given
    another model after construction steps with its own. Stepping through it is mjx.step."""
    from mujoco import mjx

    first, second = registry.make_skill_task("pointmass", "up"), registry.make_skill_task("pointmass", "left")
    assert first._physics() is second._physics()
    other = registry.make("pointmass_maze")
    assert other._physics()[0] is not first._physics()[0]

    step = first._physics()[0]
    state = first.reset(jax.random.key(0))
    ctrl = jnp.asarray([0.7, -0.4])
    traces = []
    mjx_step = mjx.step
    monkeypatch.setattr(mjx, "step", lambda m, d: traces.append(1) or mjx_step(m, d))
    jax.clear_caches()  # the jitted step's body runs (traces) again from here
    programs = [jax.jit(lambda s: first.physics_step(s, ctrl)),
                jax.jit(jax.vmap(lambda s: second.physics_step(s, ctrl))),
                jax.jit(lambda s: first.physics_step(first.physics_step(s, ctrl), ctrl))]
    data = state.pipeline_state
    out = programs[0](data)
    programs[1](jax.tree.map(lambda x: x[None], data))
    programs[2](data)
    # one trace of mjx.step for the unbatched state: three programs, four call sites, two scenes
    # (vmap batches the traced step)
    assert len(traces) == 1

    def plain(d):
        d = d.replace(ctrl=ctrl)
        for _ in range(first.n_frames):
            d = mjx_step(first.mjx_model, d)
        return d

    expected = jax.jit(plain)(data)
    np.testing.assert_array_equal(np.asarray(out.qpos), np.asarray(expected.qpos))
    np.testing.assert_array_equal(np.asarray(out.qvel), np.asarray(expected.qvel))

    replaced = registry.make_skill_task("pointmass", "up")
    replaced.mjx_model = mjx.put_model(replaced.mj_model)
    assert replaced._physics()[0] is not step and replaced._physics() is replaced._physics()
