"""The paper's metric on every composition scene: final distance over initial distance."""

from __future__ import annotations

import jax
import numpy as np
import pytest

from composer import config as C
from composer.policies import flat_policy
from composer.sac import make_learner
from composer.training import make_train
from envs_mjx import registry

SCENES = ("pusher", "halfcheetah_hurdle", "ant_random_goal", "ant_cross_maze", "pointmass")


@pytest.mark.parametrize("name", ["pusher", "halfcheetah_hurdle"])
def test_the_start_records_its_distance_to_the_target(name):
    scene = registry.make(name)
    state = jax.jit(scene.reset)(jax.random.key(0))
    assert float(state.info["initial_distance"]) > 0.1
    np.testing.assert_allclose(state.info["initial_distance"], state.metrics["distance"])
    after = jax.jit(scene.step)(state, jax.numpy.zeros(scene.action_size))
    np.testing.assert_allclose(after.info["initial_distance"], state.info["initial_distance"])  # kept


@pytest.mark.parametrize("name", SCENES)
def test_evaluation_reports_the_normalized_distance_and_success(name):
    scene = registry.make(name)
    learner = make_learner(flat_policy(scene.action_size, (4,)), scene.observation_size, scene.action_size,
                           C.SACConfig(hidden=(4,)))
    trainer = make_train(scene, learner, C.TrainConfig(num_envs=2, eval_episodes=2, episode_length=3,
                                                       cache_skill_outputs="off"), batch_size=2)
    out = jax.eval_shape(trainer.evaluate, jax.eval_shape(learner.init, jax.random.key(0)), jax.random.key(1))
    assert "eval_normalized_distance" in out and "eval_success" in out


@pytest.mark.parametrize("name", ["ant_cross_maze", "ant_random_goal", "pointmass"])
def test_the_drawn_path_is_where_the_agent_is(name):
    """The attention picture draws ``path_xy(obs)``: the torso's xy for the ant (not obs[:2],
    its height and a quaternion entry), the position for the point mass."""
    scene = registry.make(name)
    state = jax.jit(scene.reset)(jax.random.key(0))
    step = jax.jit(scene.step)
    for k in jax.random.split(jax.random.key(1), 12):
        state = step(state, jax.random.uniform(k, (scene.action_size,), minval=-1, maxval=1))
    np.testing.assert_allclose(scene.path_xy(state.obs), state.pipeline_state.qpos[:2], atol=1e-6)
    assert float(np.abs(state.pipeline_state.qpos[:2]).max()) > 1e-3  # it moved: the check can tell


def test_the_drawn_path_is_the_puck_for_the_pusher_and_the_side_view_for_the_hurdle():
    # the pusher's puck (qpos[3:5]; random arm motions leave it in place, so the check is that
    # it is not the fingertip), the cheetah's back foot x (forward kinematics) and torso height
    for name, where, other in (
            ("pusher", lambda s, data: data.qpos[3:5], lambda s, state: np.asarray(state.obs[6:8])),
            ("halfcheetah_hurdle", lambda s, data: np.array([s.back_foot_x(data), data.qpos[1]]),
             lambda s, state: start)):
        scene = registry.make(name)
        state = jax.jit(scene.reset)(jax.random.key(0))
        start = np.asarray(scene.path_xy(state.obs))
        step = jax.jit(scene.step)
        for k in jax.random.split(jax.random.key(1), 12):
            state = step(state, jax.random.uniform(k, (scene.action_size,), minval=-1, maxval=1))
        np.testing.assert_allclose(scene.path_xy(state.obs), where(scene, state.pipeline_state), atol=1e-5)
        assert float(np.abs(np.asarray(scene.path_xy(state.obs)) - other(scene, state)).max()) > 1e-3, name
