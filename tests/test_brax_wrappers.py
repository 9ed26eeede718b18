"""Every scene and skill task under the wrappers brax's trainers put around an environment.

tests/test_brax_trainers.py runs brax's PPO and SAC end to end, on a few scenes (each pair
compiles its own MJX programs: all of them would take about 25 minutes on CI's two cores).
The failures brax's wrappers brought out so far were of the trace-time kind (the ant skill
tasks zeroed every entry of ``state.info``, the evaluator's dict of metrics included, and
crashed in ``zeros_like``), so here every scene and skill task is traced, not compiled,
through ``brax.envs.wrappers.training.wrap`` (episode limit, auto-reset, vmap) and the
``EvalWrapper`` that both trainers evaluate with: reset, then a step, shapes only.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import pytest
from brax.envs.wrappers import training as brax_wrappers

from envs_mjx import registry

ENVS = [(scene, None) for scene in registry.known_scenes()] + [
    (family, skill) for family, tasks in registry.SKILL_TASKS.items() for skill in tasks]


# make test keeps every scene of the paper's torque, one low-torque scene and each skill family's
# first task (the others differ in task parameters or gear only); make test-all traces all of them
IN_CI = {(s, None) for s in registry.known_scenes() if not s.endswith("_low_torque")} | {
    ("ant_push_low_torque", None)} | {(family, next(iter(tasks))) for family, tasks in registry.SKILL_TASKS.items()}


@pytest.mark.parametrize("scene,skill", [e if e in IN_CI else pytest.param(*e, marks=pytest.mark.slow) for e in ENVS],
                         ids=[s + (f"/{k}" if k else "") for s, k in ENVS])
def test_scene_traces_under_brax_training_wrappers(scene, skill):
    env = registry.make_skill_task(scene, skill) if skill else registry.make(scene)
    wrapped = brax_wrappers.EvalWrapper(brax_wrappers.wrap(env, episode_length=2, action_repeat=1))
    envs = 2
    state = jax.eval_shape(wrapped.reset, jax.random.split(jax.random.PRNGKey(0), envs))
    action = jax.ShapeDtypeStruct((envs, env.action_size), jnp.float32)
    after = jax.eval_shape(wrapped.step, state, action)
    assert after.obs.shape == (envs, env.observation_size) and after.reward.shape == (envs,)
    # the evaluator's own entry comes back with its structure intact
    assert jax.tree.structure(after.info["eval_metrics"]) == jax.tree.structure(state.info["eval_metrics"])
    assert set(after.metrics) == set(state.metrics)


def test_fresh_auto_reset_draws_new_goals_where_brax_keeps_the_first():
    from envs_mjx.wrappers import brax_training_wrap

    env, envs, length = registry.make("pointmass"), 6, 3
    keys = jax.random.split(jax.random.PRNGKey(0), envs)
    action = jnp.zeros((envs, env.action_size))
    ours, theirs = brax_training_wrap(env, episode_length=length), brax_wrappers.wrap(env, episode_length=length)
    step = jax.jit(ours.step)
    state = jax.jit(ours.reset)(keys)
    first_goal, first_obs = state.info["goal"], state.obs
    for t in range(length):
        state = step(state, action)
        assert float(jnp.max(state.info["steps"])) == t + 1  # counted up to the limit, then the episode ends
    # the limit ended every episode (a truncation, not a terminal); each env drew a new start and goal
    assert jnp.all(state.done == 1) and jnp.all(state.info["truncation"] == 1)
    # (starts are continuous, so every env's differs; goals are one of four, so some repeat)
    assert not jnp.any(jnp.all(jnp.isclose(state.obs[:, :2], first_obs[:, :2]), axis=-1))
    assert not jnp.all(state.info["goal"] == first_goal)
    # the fresh goal is the observation's, and the initial distance is the fresh start's
    split = env.split
    assert jnp.allclose(state.obs[:, split.skill:], state.info["goal"])
    assert jnp.allclose(state.info["initial_distance"],
                        jnp.linalg.norm(state.obs[:, :2] - state.info["goal"], axis=-1), atol=1e-5)
    # the next step starts the new episode's count
    assert jnp.all(step(state, action).info["steps"] == 1)
    # brax's own wrapper returns to the first reset
    theirs_state = jax.jit(theirs.reset)(keys)
    for _ in range(length):
        theirs_state = jax.jit(theirs.step)(theirs_state, action)
    assert jnp.allclose(theirs_state.info["goal"], first_goal) and jnp.allclose(theirs_state.obs, first_obs)
