"""Shared types: the transition stored in replay and the parameter pytrees."""

from __future__ import annotations

from typing import Any, NamedTuple

import jax

Params = Any
PRNGKey = jax.Array


class Transition(NamedTuple):
    """One environment step as replay stores it.

    ``discount`` is 0 where the episode terminated (no bootstrap) and 1 where it went on
    or was only cut by the time limit, so the learners never need the done flags.
    ``obs_features`` and ``next_obs_features`` are what the learner's ``features`` makes
    of ``obs`` and ``next_obs`` when the loop caches them (the composite's frozen skill
    outputs), ``()`` otherwise.
    """

    obs: jax.Array
    action: jax.Array
    reward: jax.Array
    discount: jax.Array
    next_obs: jax.Array
    obs_features: Any = ()
    next_obs_features: Any = ()


class Learner(NamedTuple):
    """What the shared training loop needs of a learner (SAC now, TD3 and HIRO beside it).

    - ``init(key) -> state``
    - ``act(state, obs, keys, features=None) -> action``: exploratory actions while collecting,
      one key per row of ``obs`` (``features``: ``features(obs)``, when the loop has them)
    - ``act_deterministic(state, obs) -> (action, info)``: evaluation action
    - ``update(state, batch, keys) -> (state, metrics)``: one gradient step on a Transition
      batch, one key per transition
    - ``features``: ``None``, or ``obs -> pytree``, a parameter-free function of the
      observation that the updates need (the composite's skill outputs); the loop can store
      it in the replay at insert time so that no update recomputes it
    """

    init: Any
    act: Any
    act_deterministic: Any
    update: Any
    features: Any = None
