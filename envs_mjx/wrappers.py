"""Episode limit with auto-reset that draws a fresh start each time.

brax's ``AutoResetWrapper`` returns every finished episode to the state of its first
reset, so a scene's goal would never change within one env. Learners need new goals, so
this wrapper resets with a fresh key. It works on one env (vmap it) and keeps, in
``info``, what off-policy learners need: ``next_obs`` (the observation the step reached,
before any reset), ``truncation`` (1 where only the time limit ended the episode) and
``episode_return`` / ``episode_length`` of the episode that just ended.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
from brax.envs.base import Env, State, Wrapper


class EpisodeAutoReset(Wrapper):
    def __init__(self, env: Env, episode_length: int):
        super().__init__(env)
        self.episode_length = episode_length

    def reset(self, rng: jax.Array) -> State:
        key, reset_key = jax.random.split(rng)
        state = self.env.reset(reset_key)
        zero = jnp.zeros(())
        state.info.update(
            rng=key, steps=zero, truncation=zero, next_obs=state.obs, running_return=zero,
            episode_return=zero, episode_length=zero,
        )
        return state

    def step(self, state: State, action: jax.Array) -> State:
        info = state.info
        inner = self.env.step(state.replace(info={k: v for k, v in info.items() if k not in _OWN}), action)
        steps = info["steps"] + 1
        running = info["running_return"] + inner.reward
        timed_out = (steps >= self.episode_length).astype(jnp.float32)
        done = jnp.maximum(inner.done, timed_out)
        truncation = timed_out * (1.0 - inner.done)

        key, reset_key = jax.random.split(info["rng"])
        fresh = self.env.reset(reset_key)
        pick = lambda new, old: jnp.where(done > 0, new, old)  # noqa: E731
        pipeline_state = jax.tree.map(pick, fresh.pipeline_state, inner.pipeline_state)
        obs = pick(fresh.obs, inner.obs)
        env_info = jax.tree.map(pick, fresh.info, inner.info)
        env_info.update(
            rng=key,
            steps=pick(jnp.zeros(()), steps),
            truncation=truncation,
            next_obs=inner.obs,
            running_return=pick(jnp.zeros(()), running),
            episode_return=running,
            episode_length=steps,
        )
        return inner.replace(pipeline_state=pipeline_state, obs=obs, done=done, info=env_info)


_OWN = ("rng", "steps", "truncation", "next_obs", "running_return", "episode_return", "episode_length")


class FreshAutoReset(Wrapper):
    """brax's ``AutoResetWrapper`` for brax's own trainers, except that a finished episode
    starts from a fresh reset (a new start and goal) rather than the first one.

    It wraps a batched env under brax's ``EpisodeWrapper`` (``brax_training_wrap``) and keeps
    what brax's trainers read (``steps``, ``truncation``, ``episode_done``,
    ``episode_metrics``) as brax's wrapper does; the scene's own ``info`` (its goal, its
    initial distance) and its physics come from the fresh reset where an episode ended.
    """

    _KEPT = ("steps", "truncation", "episode_done", "episode_metrics", "reset_rng")

    def reset(self, rng: jax.Array) -> State:
        state = self.env.reset(rng)
        state.info["reset_rng"] = jax.vmap(lambda k: jax.random.fold_in(k, 1))(rng)
        return state

    def step(self, state: State, action: jax.Array) -> State:
        steps = jnp.where(state.done > 0, jnp.zeros_like(state.info["steps"]), state.info["steps"])
        state.info.update(steps=steps)
        state = self.env.step(state.replace(done=jnp.zeros_like(state.done)), action)
        split = jax.vmap(jax.random.split)(state.info["reset_rng"])
        fresh = self.env.reset(split[:, 1])
        done = state.done

        def pick(new, old):
            return jnp.where(done.reshape(done.shape + (1,) * (old.ndim - 1)) > 0, new, old)

        info = dict(state.info)
        for key, value in fresh.info.items():
            if key not in self._KEPT:
                info[key] = jax.tree.map(pick, value, state.info[key])
        info["reset_rng"] = split[:, 0]
        return state.replace(pipeline_state=jax.tree.map(pick, fresh.pipeline_state, state.pipeline_state),
                             obs=pick(fresh.obs, state.obs), info=info)


def brax_training_wrap(env: Env, episode_length: int = 1000, action_repeat: int = 1, randomization_fn=None):
    """brax's ``envs.training.wrap`` with ``FreshAutoReset``: pass as ``wrap_env_fn`` to brax's
    trainers so that their envs draw new goals after each episode."""
    from brax.envs.wrappers.training import EpisodeWrapper, VmapWrapper

    if randomization_fn is not None:
        raise ValueError("brax_training_wrap does not randomize the scene (randomization_fn must be None)")
    return FreshAutoReset(EpisodeWrapper(VmapWrapper(env), episode_length, action_repeat))
