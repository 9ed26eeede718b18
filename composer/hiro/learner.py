"""HIRO with TD3 at both levels, as a ``Learner`` of the shared training loop (the paper's
Algorithm 2 when the low level is the composite).

Acting (through the loop's ``Memory``): every c steps the high level reads the whole
observation and proposes a goal, a displacement of the agent's position within ±range;
in between the goal is carried (g' = s + g - s'). The low level acts on [its skill state,
goal / range]. The replay keeps every step with the goal pursued and the steps since it
was set, so a c-step segment is c consecutive rows of one env's column.

The loop trains
- the low level (TD3) at every update, on uniformly drawn steps, rewarded -‖s + g - s'‖ and
  bootstrapping from the carried goal;
- the high level (TD3) once per ``hiro.high_update_period`` low-level steps (the loop's
  ``PeriodicUpdate``; HIRO's reference: once per 10), on drawn segments: from the segment's first observation, its goal
  relabelled (off-policy correction) with the candidate under which the current low level
  most likely repeats the segment's actions, 0.1 x the env's rewards summed over the
  segment, and the observation after its last step. A segment an episode's end cut short
  counts with its steps; one still being filled at the replay's head counts for nothing.
"""

from __future__ import annotations

import dataclasses
from typing import Any, NamedTuple

import jax
import jax.numpy as jnp

from composer import replay, td3
from composer.config import Config
from composer.hiro import goals as G
from composer.policies import Policy, flat_policy, smoothed_composite
from composer.td3.networks import deterministic_action
from composer.types import Learner, Memory, PeriodicUpdate, Transition


class HIROState(NamedTuple):
    low: Any  # TD3State of the low level
    high: Any  # TD3State of the high level


class GoalMemory(NamedTuple):
    goal: jax.Array  # (envs, d): the goal pursued now
    position: jax.Array  # (envs, d): where the agent was at the last step
    step: jax.Array  # (envs,): steps since the high level set the goal; 0: it sets one now
    # (envs, K): the composite's skill weights executed at the last step, with
    # hiro.weight_time_constant (zeros at an episode's start); (envs, 0) without
    weights: jax.Array


class HIROParts(NamedTuple):
    """The learner and the pieces it is made of, for tests and tools that look inside."""

    learner: Learner
    low: Learner  # TD3 of the low level
    high: Learner  # TD3 of the high level
    c: int  # steps per goal
    low_obs: Any  # (obs, goal, weights=None) -> the low level's observation
    low_transitions: Any  # replayed steps -> the low level's batch
    high_transitions: Any  # (low params, windows, written, key) -> (batch, weights, kept original)


def steps_per_goal(env, seconds: float) -> int:
    """c: the scene's steps in ``seconds`` (at least one)."""
    return max(1, round(seconds / env.dt))


def make_learner(env, low_policy: Policy, config: Config, axis_name: str | None = None) -> Learner:
    """HIRO over ``env`` with ``low_policy`` (flat or composite) as its low level."""
    return make_parts(env, low_policy, config, axis_name).learner


def make_parts(env, low_policy: Policy, config: Config, axis_name: str | None = None) -> HIROParts:
    h, cfg = config.hiro, config.td3
    c = steps_per_goal(env, h.high_level_seconds)
    # the off-policy correction scores every ``scored``-th step of a segment (1: every step)
    scored = 1 if h.correction_step_seconds is None else min(c, steps_per_goal(env, h.correction_step_seconds))
    skill = env.split.skill
    if h.goal_space == "full":  # the scene's full state, each dimension within its own limit
        position = env.goal_state
        bound = jnp.asarray((h.goal_range, h.goal_range) + tuple(env.goal_state_bounds[2:]), jnp.float32)
    else:  # the agent's xy
        position, bound = env.path_xy, jnp.full(2, h.goal_range, jnp.float32)
    dims = bound.shape[0]
    carried = 0  # skill weights the low level carries and sees (hiro.weight_time_constant)
    if h.weight_time_constant is not None:
        # the number of skills, from the shape of the composite's skill outputs
        carried = jax.eval_shape(low_policy.features, jnp.zeros((1, env.observation_size)))[0].shape[-2]
        low_policy = smoothed_composite(low_policy, carried, min(1.0, env.dt / h.weight_time_constant))

    def low_obs(obs, goal, weights=None):
        """What the low level sees: the skill state, the goal scaled to about [-1, 1] and,
        with carried weights, those executed at the step before."""
        obs = jnp.broadcast_to(obs, goal.shape[:-1] + obs.shape[-1:])
        parts = [obs[..., :skill], goal / bound]
        if carried:
            parts.append(jnp.broadcast_to(weights, goal.shape[:-1] + (carried,)))
        return jnp.concatenate(parts, axis=-1)

    low = td3.make_learner(low_policy, skill + dims + carried, env.action_size, cfg, axis_name)
    # The high level's actions are goals / range in [-1, 1]; its noises are set in xy goal
    # units and are the same fraction of every dimension's range.
    in_range = lambda goal_units, fraction: fraction if goal_units is None else goal_units / h.goal_range  # noqa: E731
    high_td3 = dataclasses.replace(cfg, exploration_noise=h.goal_noise / h.goal_range,
                                   target_noise=in_range(h.goal_target_noise, cfg.target_noise),
                                   target_noise_clip=in_range(h.goal_target_noise_clip, cfg.target_noise_clip))
    high = td3.make_learner(flat_policy(dims, cfg.hidden), env.observation_size, dims, high_td3, axis_name)

    def init(key):
        k_low, k_high = jax.random.split(key)
        return HIROState(low.init(k_low), high.init(k_high))

    def start(num_envs: int) -> GoalMemory:
        return GoalMemory(jnp.zeros((num_envs, dims)), jnp.zeros((num_envs, dims)), jnp.zeros(num_envs, jnp.int32),
                          jnp.zeros((num_envs, carried)))

    def next_goal(memory: GoalMemory, proposed, here):
        decide = (memory.step == 0)[:, None]
        return jnp.where(decide, proposed, G.carry_goal(memory.position, memory.goal, here))

    def act(state: HIROState, obs, memory: GoalMemory, keys, features=None):
        k_high, k_low = jnp.moveaxis(jax.vmap(jax.random.split)(keys), 1, 0)
        here = position(obs)
        goal = next_goal(memory, bound * high.act(state.high, obs, k_high), here)
        action, info = td3.noisy_action(low_policy, state.low.policy_params, low_obs(obs, goal, memory.weights), k_low,
                                        cfg.exploration_noise, features)
        weights = info["weights"] if carried else memory.weights
        extras = {"goal": goal, "step": memory.step}
        if carried:  # the weights before and after the step: the low level's observation at s and at s'
            extras.update(prior_weights=memory.weights, weights=weights)
        return action, GoalMemory(goal, here, (memory.step + 1) % c, weights), extras

    def act_deterministic(state: HIROState, obs, memory: GoalMemory):
        here = position(obs)
        goal = next_goal(memory, bound * high.act_deterministic(state.high, obs)[0], here)
        action, info = low.act_deterministic(state.low, low_obs(obs, goal, memory.weights))
        weights = info["weights"] if carried else memory.weights
        return action, {**info, "goal": goal}, GoalMemory(goal, here, (memory.step + 1) % c, weights)

    def sample_segments(buffer: replay.ReplayBuffer, key, batch_size: int) -> dict:
        """The high level's batch: the segments of uniformly drawn steps (each step's segment
        starts ``step`` rows before it), one row longer than c so that a segment's end can
        be told from the replay's head. (The low level learns from uniform steps.)"""
        row, env_column = replay.sample_slots(buffer, key, batch_size)
        start = (row - buffer.data.extras["step"][row, env_column]) % replay.rows(buffer)
        segment, written = replay.window(buffer, start, env_column, c + 1)
        return {"segment": segment, "written": written}

    def low_transitions(batch: Transition) -> Transition:
        here, there, goal = position(batch.obs), position(batch.next_obs), batch.extras["goal"]
        return Transition(
            obs=low_obs(batch.obs, goal, batch.extras.get("prior_weights")), action=batch.action,
            reward=G.intrinsic_reward(here, goal, there), discount=batch.discount,
            next_obs=low_obs(batch.next_obs, G.carry_goal(here, goal, there), batch.extras.get("weights")),
            obs_features=batch.obs_features, next_obs_features=batch.next_obs_features)

    def high_transitions(low_params, segment: Transition, written, key):
        """The high level's batch from replayed windows, its goals relabelled; with each
        segment's weight (1 usable, 0 not) and whether the original goal was kept."""
        inside, usable = G.segment_mask(segment.extras["step"], written, c)
        last = jnp.maximum(jnp.sum(inside, axis=1) - 1, 0)
        at_last = lambda x: jnp.take_along_axis(x, last.reshape((-1, 1) + (1,) * (x.ndim - 2)), axis=1)[:, 0]  # noqa: E731
        next_obs = at_last(segment.next_obs)
        # the steps the candidates are scored on: every ``scored``-th from the first
        obs, actions, inside_scored = segment.obs[:, :c:scored], segment.action[:, :c:scored], inside[:, ::scored]
        positions = position(obs)  # (B, scored steps, d)
        original = segment.extras["goal"][:, 0]
        keys = jax.random.split(key, original.shape[0])
        candidates = jax.vmap(lambda k, g, a: G.candidate_goals(k, g, a, h.correction_candidates, bound))(
            keys, original, position(next_obs) - positions[:, 0])  # (B, K, d)
        features = jax.tree.map(lambda x: x[:, :c:scored], segment.obs_features)
        if not jax.tree.leaves(features) and low_policy.features is not None:
            features = low_policy.features(obs)  # the skills once per step, not once per candidate
        per_candidate = lambda tree: jax.tree.map(  # noqa: E731
            lambda x: jnp.broadcast_to(x[:, None], (x.shape[0], candidates.shape[1]) + x.shape[1:]), tree)
        # carried weights: each step predicted from the weights it was taken after, as stored
        # (under another goal they would have drifted apart a little: an approximation)
        prior = segment.extras["prior_weights"][:, :c:scored] if carried else None
        if low_policy.context is None:
            predict = lambda pursued: deterministic_action(  # noqa: E731
                low_policy, low_params, low_obs(obs[:, None], pursued), per_candidate(features))
        else:
            # The composite's encoder (the BiLSTM over the skills and the attention's W_f, W_b
            # projections) does not read the goal: once per step (B x c rows) rather than once
            # per candidate (B x K x c: 64,000 rows at batch 128, K = 10, c = 50), with only
            # the decoder run per candidate. Any goal will do for the context; the stored one.
            cached = features if jax.tree.leaves(features) else None
            stored_goals = segment.extras["goal"][:, :c:scored]
            context = per_candidate(low_policy.context(low_params, low_obs(obs, stored_goals, prior), cached))
            predict = lambda pursued: deterministic_action(  # noqa: E731
                low_policy, low_params, low_obs(obs[:, None], pursued, None if prior is None else prior[:, None]),
                context=context)
        goal, best = G.choose_goal(candidates, positions, actions, inside_scored, predict)
        batch = Transition(obs=segment.obs[:, 0], action=jnp.clip(goal / bound, -1.0, 1.0),
                           reward=h.high_reward_scale * jnp.sum(inside * segment.reward[:, :c], axis=1),
                           discount=at_last(segment.discount), next_obs=next_obs)
        return batch, usable.astype(jnp.float32), best == 0

    def update(state: HIROState, batch: Transition, keys, count=None):
        """The low level's step, on uniformly replayed steps (``count``: the loop's, for TD3's delay)."""
        with jax.named_scope("low_level"):
            low_batch = low_transitions(batch)
            low_state, low_metrics = low.update(state.low, low_batch, keys, count=count)
        metrics = {**{f"low_{k}": v for k, v in low_metrics.items()}, "low_reward": jnp.mean(low_batch.reward)}
        return state._replace(low=low_state), metrics

    def update_high(state: HIROState, batch: dict, keys, count=None):
        """The high level's step, on replayed segments relabelled under the current low level;
        the loop runs it once per ``hiro.high_update_period`` low-level steps (``count``: its
        own index within the epoch, for TD3's delay: a real branch under vmap over trials)."""
        k_high, k_relabel = jnp.moveaxis(jax.vmap(jax.random.split)(keys), 1, 0)
        with jax.named_scope("high_level"):
            high_batch, usable, kept = high_transitions(state.low.policy_params, batch["segment"], batch["written"],
                                                        k_relabel[0])
            high_state, high_metrics = high.update(state.high, high_batch, k_high, usable, count=count)
        metrics = {**{f"high_{k}": v for k, v in high_metrics.items()},
                   "high_usable": jnp.mean(usable),
                   "relabel_kept_original": jnp.sum(usable * kept) / jnp.maximum(jnp.sum(usable), 1.0)}
        return state._replace(high=high_state), metrics

    learner = Learner(init=init, act=None, act_deterministic=None, update=update, features=low_policy.features,
                      memory=Memory(start, act, act_deterministic),
                      periodic=PeriodicUpdate(h.high_update_period, sample_segments, update_high))
    return HIROParts(learner, low, high, c, low_obs, low_transitions, high_transitions)
