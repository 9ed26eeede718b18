"""HIRO's goal arithmetic, as small pure functions of arrays (positions are the goal space's
coordinates of a state: the agent's xy by default).

A goal g is a displacement wanted from where the agent is. Between the high level's
decisions it is carried so that it keeps pointing at the same place: g' = s + g - s'. The
low level is paid for getting there: r = -‖s + g - s'‖.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp


def carry_goal(position: jax.Array, goal: jax.Array, next_position: jax.Array) -> jax.Array:
    """g' = s + g - s': the goal after a step from ``position`` to ``next_position``."""
    return position + goal - next_position


def intrinsic_reward(position: jax.Array, goal: jax.Array, next_position: jax.Array) -> jax.Array:
    """The low level's reward, -‖s + g - s'‖ over the last axis."""
    return -jnp.linalg.norm(position + goal - next_position, axis=-1)


def goals_along(first_goal: jax.Array, positions: jax.Array) -> jax.Array:
    """The goals a segment's steps would have pursued had it started with ``first_goal``:
    carrying g' = s + g - s' from step 0 telescopes to g_j = s_0 + g_0 - s_j.
    ``first_goal`` (..., d), ``positions`` (..., c, d) -> (..., c, d)."""
    return positions[..., :1, :] + first_goal[..., None, :] - positions


def candidate_goals(key: jax.Array, original: jax.Array, achieved: jax.Array, count: int, goal_range: float,
                    spread: float = 0.5) -> jax.Array:
    """HIRO's relabelling candidates (count, d): the goal the high level gave, the
    displacement achieved, and ``count - 2`` draws from N(achieved, (spread·range)²), the
    last two kinds clipped to ±range. With ``count`` 1 only the original."""
    if count == 1:
        return original[None]
    draws = achieved + spread * goal_range * jax.random.normal(key, (count - 2,) + achieved.shape)
    others = jnp.clip(jnp.concatenate([achieved[None], draws]), -goal_range, goal_range)
    return jnp.concatenate([original[None], others])


def action_log_likelihood(actions: jax.Array, predicted: jax.Array, valid: jax.Array) -> jax.Array:
    """How likely the low level repeats a segment's ``actions`` (c, A) given its deterministic
    ``predicted`` actions (..., c, A), up to constants: -½ Σ_j valid_j ‖a_j - μ_j‖² (a
    Gaussian of one std around μ, as HIRO's correction scores its candidates)."""
    return -0.5 * jnp.sum(valid[..., None] * (actions - predicted) ** 2, axis=(-2, -1))


def segment_mask(steps: jax.Array, written: jax.Array, c: int) -> tuple[jax.Array, jax.Array]:
    """Which of a replayed window's first c rows belong to the segment starting at row 0, and
    whether that segment is usable. ``steps`` (B, c + 1): each row's steps since its goal was
    set; ``written`` (B, c + 1): the row was written after row 0 (``replay.window``).

    The segment's rows are those that continue it (step j at row j, no gap); it is usable
    when whole (c rows) or cut short by its episode's end: the next row was written and
    starts afresh. A segment reaching the replay's newest row is still being filled: unusable.
    Returns (inside (B, c) bool, usable (B,) bool)."""
    follows = written & (steps == jnp.arange(c + 1))
    inside = jnp.cumprod(follows[:, :c], axis=1).astype(bool)
    length = jnp.sum(inside, axis=1)
    after = jnp.take_along_axis(written, length[:, None], axis=1)[:, 0]
    return inside, (length == c) | ((length > 0) & after)


def choose_goal(candidates: jax.Array, positions: jax.Array, actions: jax.Array, inside: jax.Array,
                predict) -> tuple[jax.Array, jax.Array]:
    """HIRO's off-policy correction: for each segment, the candidate first goal under which
    the low level most likely takes the stored ``actions``. ``candidates`` (B, K, d),
    ``positions`` (B, c, d), ``actions`` (B, c, A), ``inside`` (B, c); ``predict(goals)`` maps
    the goals each step would pursue, (B, K, c, d), to the low level's deterministic actions
    (B, K, c, A). Returns (goal (B, d), the chosen candidate's index (B,))."""
    predicted = predict(goals_along(candidates, positions[:, None]))
    score = action_log_likelihood(actions[:, None], predicted, inside[:, None])
    best = jnp.argmax(score, axis=1)
    return jnp.take_along_axis(candidates, best[:, None, None], axis=1)[:, 0], best
