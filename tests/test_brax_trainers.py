"""brax's own trainers (``brax.training.agents.ppo.train`` and ``.sac.train``) on our scenes.

envs_mjx/base.py claims that brax's trainers run on our scenes through brax's Env API. Each
case here passes one of our scene objects as ``environment=`` and trains a few steps with
tiny networks, then checks what came back: the number of env steps trained is the number
asked for, every parameter and metric is finite, the evaluation reports the scene's own
metrics, and the trained policy acts on the scene's observations. (The ant skill tasks once
crashed under brax's wrappers: they zeroed every entry of ``state.info``, dicts included.)

Coverage: not every scene and skill task. Each (scene or task, trainer) pair compiles its
own MJX programs, since brax builds fresh training and evaluation programs on each call and
tasks of one class bake different constants in; measured cold on two shared CPU cores that
is 15-55 s a pair (the physics step alone compiles in 5-27 s per scene), about 45 minutes
for all 58 pairs, against this file's budget of about 3 minutes. So by default the file runs
``DEFAULT_CASES``: the ant skill task, where the crash was, with both trainers; the
point-mass scene (a goal in ``info``, as every goal task keeps) with PPO; and a point-mass
skill task (drift counters in ``info``, as the ant's) with SAC. ``COMPOSER_BRAX_TRAINERS=all``
runs every scene of ``registry.known_scenes()`` and every skill task of
``registry.SKILL_TASKS`` with both trainers instead.
"""

from __future__ import annotations

import functools
import os

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from brax.training.agents.ppo import networks as ppo_networks
from brax.training.agents.ppo import train as brax_ppo
from brax.training.agents.sac import networks as sac_networks
from brax.training.agents.sac import train as brax_sac

from envs_mjx import registry
from experiments.bench import _ensure_device_put_replicated

# Tiny settings: 2 envs, one hidden layer of 4 units, 2-step episodes (so auto-resets
# happen), one training epoch and one evaluation. Steps per epoch divide the step counts
# exactly, so a trainer that trained more or fewer steps than asked is caught.
EPISODE_LENGTH = 2
PPO_STEPS = 4  # one PPO training step: batch 2 x unroll 2 x 1 minibatch
SAC_STEPS = 4  # two SAC actor steps of 2 envs
PPO_KWARGS = dict(
    num_timesteps=PPO_STEPS, episode_length=EPISODE_LENGTH, num_envs=2, num_eval_envs=2, batch_size=2,
    num_minibatches=1, unroll_length=2, num_updates_per_batch=1, num_evals=1,
    network_factory=functools.partial(ppo_networks.make_ppo_networks, policy_hidden_layer_sizes=(4,),
                                      value_hidden_layer_sizes=(4,)),
)
# min_replay_size 0: no prefill program to compile; each training step collects before it learns.
SAC_KWARGS = dict(
    num_timesteps=SAC_STEPS, episode_length=EPISODE_LENGTH, num_envs=2, num_eval_envs=2, batch_size=2,
    min_replay_size=0, max_replay_size=8, grad_updates_per_step=1, num_evals=1,
    network_factory=functools.partial(sac_networks.make_sac_networks, hidden_layer_sizes=(4,)),
)
TRAINERS = {"ppo": (brax_ppo.train, PPO_KWARGS, PPO_STEPS), "sac": (brax_sac.train, SAC_KWARGS, SAC_STEPS)}

# (trainer, scene or skill family, skill or None)
ALL_CASES = [(t, s, None) for t in TRAINERS for s in registry.known_scenes()] + [
    (t, family, skill) for t in TRAINERS for family, tasks in registry.SKILL_TASKS.items() for skill in tasks
]
DEFAULT_CASES = [("ppo", "ant", "up"), ("sac", "ant", "up"), ("ppo", "pointmass", None), ("sac", "pointmass", "up")]
CASES = ALL_CASES if os.environ.get("COMPOSER_BRAX_TRAINERS") == "all" else DEFAULT_CASES
# make test-all only: make test keeps both trainers on the point mass (the ant's cases differ from
# those only in the scene, which test_brax_wrappers traces under brax's wrappers)
SLOW_CASES = {("ppo", "ant", "up"), ("sac", "ant", "up")}


@pytest.fixture(scope="module", autouse=True)
def brax_trainers_on_this_jax():
    # brax.training calls jax.device_put_replicated, which jax removed in 0.10: the bench's
    # replacement (one device) serves here too.
    _ensure_device_put_replicated()
    # Compile time is nearly all of this file's cost and the programs run a few steps:
    # XLA's cheaper compile (about 30% faster on the MJX step). Restored afterwards.
    before = jax.config.values["jax_disable_most_optimizations"]
    jax.config.update("jax_disable_most_optimizations", True)
    yield
    jax.config.update("jax_disable_most_optimizations", before)


def _finite(tree) -> bool:
    leaves = jax.tree.leaves(tree)
    return bool(leaves) and all(np.all(np.isfinite(np.asarray(x))) for x in leaves)


@pytest.mark.parametrize("trainer,scene,skill",
                         [pytest.param(*c, marks=pytest.mark.slow) if c in SLOW_CASES else c for c in CASES],
                         ids=[f"{t}-{s}" + (f"/{k}" if k else "") for t, s, k in CASES])
def test_brax_trainer_runs_on_scene(trainer, scene, skill):
    env = registry.make_skill_task(scene, skill) if skill else registry.make(scene)
    train, kwargs, steps = TRAINERS[trainer]
    progress = []
    make_policy, params, metrics = train(environment=env, progress_fn=lambda n, m: progress.append(n), **kwargs)
    assert progress == [steps]  # one evaluation, after exactly the env steps asked for
    assert _finite(params)
    assert metrics and _finite(metrics), {k: v for k, v in metrics.items() if not np.all(np.isfinite(v))}
    # brax's evaluation reports the scene's own metrics, summed over each episode
    own = jax.eval_shape(env.reset, jax.random.PRNGKey(0)).metrics
    assert {"eval/episode_reward", *(f"eval/episode_{k}" for k in own)} <= set(metrics)
    action, _ = make_policy(params, deterministic=True)(jnp.zeros(env.observation_size), jax.random.PRNGKey(0))
    assert action.shape == (env.action_size,) and np.all(np.abs(np.asarray(action)) <= 1.0)


def test_ant_skill_step_passes_foreign_info_through(scene):
    """brax's wrappers keep their own entries in ``state.info`` (a step counter, dicts of
    metrics); the scene's step must hand them back as they came. Traced, not compiled: the
    step's outputs for those entries must be its very inputs."""
    env = scene("ant", "up").env
    scalar = jax.ShapeDtypeStruct((), jnp.float32)
    state = jax.eval_shape(env.reset, jax.random.PRNGKey(0))
    state = state.replace(info={**state.info, "steps": scalar, "eval_metrics": {"episode_metrics": {"x": scalar}}})
    action = jax.ShapeDtypeStruct((env.action_size,), jnp.float32)
    closed, out = jax.make_jaxpr(env.step, return_shape=True)(state, action)

    def paths(tree):
        return [jax.tree_util.keystr(p) for p, _ in jax.tree_util.tree_flatten_with_path(tree)[0]]

    ins, outs = dict(zip(paths(state), closed.jaxpr.invars)), dict(zip(paths(out), closed.jaxpr.outvars))
    foreign = [".info['steps']", ".info['eval_metrics']['episode_metrics']['x']"]
    assert all(outs[p] is ins[p] for p in foreign), {p: (ins[p], outs[p]) for p in foreign}
