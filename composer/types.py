"""Shared types: the transition stored in replay and the parameter pytrees."""

from __future__ import annotations

from typing import Any, NamedTuple

import jax
import jax.numpy as jnp

Params = Any
PRNGKey = jax.Array


class Transition(NamedTuple):
    """One environment step as replay stores it.

    ``discount`` is 0 where the episode terminated (no bootstrap) and 1 where it went on
    or was only cut by the time limit, so the learners never need the done flags.
    ``obs_features`` and ``next_obs_features`` are what the learner's ``features`` makes
    of ``obs`` and ``next_obs`` when the loop caches them (the composite's frozen skill
    outputs), ``()`` otherwise. ``extras`` is what a learner with a ``Memory`` said about
    the step while acting (HIRO: the goal it pursued and the steps since it was set).
    """

    obs: jax.Array
    action: jax.Array
    reward: jax.Array
    discount: jax.Array
    next_obs: jax.Array
    obs_features: Any = ()
    next_obs_features: Any = ()
    extras: Any = ()


class Memory(NamedTuple):
    """Per-env state a learner carries from step to step of an episode (HIRO's current goal).
    The loop keeps it beside the envs and puts a row back to ``init``'s where an episode ends.

    - ``init(num_envs) -> memory``: the state at an episode's start (leading axis: envs)
    - ``act(state, obs, memory, keys, features) -> (action, memory, extras)``: collecting;
      ``extras`` (one pytree row per env) is stored with the transition
    - ``act_deterministic(state, obs, memory) -> (action, info, memory)``: evaluation
    """

    init: Any
    act: Any
    act_deterministic: Any


class Learner(NamedTuple):
    """What the shared training loop needs of a learner (SAC now, TD3 and HIRO beside it).

    - ``init(key) -> state``
    - ``act(state, obs, keys, features=None) -> action``: exploratory actions while collecting,
      one key per row of ``obs`` (``features``: ``features(obs)``, when the loop has them)
    - ``act_deterministic(state, obs) -> (action, info)``: evaluation action
    - ``update(state, batch, keys, count=None) -> (state, metrics)``: one gradient step on a
      Transition batch, one key per transition; the loop passes ``count``, the update's index
      within the epoch, the same in every trial (so a branch on it skips work under vmap too,
      where one on the state's own counters runs both sides): TD3's delayed actor reads it
    - ``features``: ``None``, or ``obs -> pytree``, a parameter-free function of the
      observation that the updates need (the composite's skill outputs); the loop can store
      it in the replay at insert time so that no update recomputes it
    - ``memory``: ``None``, or a ``Memory`` (then the loop acts through it, not ``act``)
    - ``sample``: ``None`` (uniform transitions), or ``(buffer, key, batch_size) -> batch``:
      what ``update`` learns from
    - ``periodic``: ``None``, or a ``PeriodicUpdate``: a second update the loop runs after
      every ``period``-th of ``update``'s steps (HIRO's high level)
    """

    init: Any
    act: Any
    act_deterministic: Any
    update: Any
    features: Any = None
    memory: Any = None
    sample: Any = None
    periodic: Any = None


class PeriodicUpdate(NamedTuple):
    """An update the loop runs once per ``period`` of the learner's own gradient steps, on
    its own batch: ``sample(buffer, key, batch_size) -> batch``, then ``update(state, batch,
    keys, count) -> (state, metrics)`` on the state the step before it left, ``count`` being
    its own index within the epoch (0, 1, ...: as ``Learner.update``'s, for a delayed half
    such as TD3's). The steps are counted from each epoch's start (the loop's count, the same
    in every trial, so a skipped update costs nothing under vmap); the epoch's metrics average
    the updates that ran.
    HIRO trains its high level so, as its reference code does (once per 10 low-level steps)."""

    period: int
    sample: Any
    update: Any


def start_memory(learner: Learner, num_envs: int):
    """The memory of ``num_envs`` envs at their episodes' start (``()`` for a learner without)."""
    return () if learner.memory is None else learner.memory.init(num_envs)


def reset_memory(learner: Learner, memory, done: jax.Array):
    """``memory`` with the rows of the envs whose episode just ended (``done``) started afresh."""
    if learner.memory is None:
        return memory
    fresh = learner.memory.init(done.shape[0])
    return jax.tree.map(lambda f, m: jnp.where(done.reshape(done.shape + (1,) * (m.ndim - 1)) > 0, f, m),
                        fresh, memory)


def act_collecting(learner: Learner, state, obs, memory, keys, features=None):
    """``(action, memory, extras)``: the exploratory action, through the memory if the learner has one."""
    if learner.memory is None:
        return learner.act(state, obs, keys, features), memory, ()
    return learner.memory.act(state, obs, memory, keys, features)


def act_evaluating(learner: Learner, state, obs, memory):
    """``(action, info, memory)``: the deterministic action, through the memory if the learner has one."""
    if learner.memory is None:
        return (*learner.act_deterministic(state, obs), memory)
    return learner.memory.act_deterministic(state, obs, memory)
