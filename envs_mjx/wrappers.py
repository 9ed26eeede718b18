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
