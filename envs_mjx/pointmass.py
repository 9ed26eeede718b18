"""Multi-goal point mass (paper section 5.3) and its four free-space skill tasks.

The mass moves in the plane under velocity actuators, so an action is a commanded
velocity, at most 1 per axis. It starts near the origin (variance 0.1). The multi-goal
task draws one of four goals on the diagonals at distance 5 per episode and pays a
position cost and an actuation cost; reaching within 1 of the goal pays a bonus and ends
the episode. The skill tasks (up +y, down -y, left -x, right +x) pay the velocity along
their direction and see no goal.
"""

from __future__ import annotations

import math

import jax
import jax.numpy as jnp

from envs_mjx.base import DRIFT_INFO, MjxScene, ObservationSplit, State, along_and_across, load_model, net_drift

START_VARIANCE = 0.1
GOAL_DISTANCE = 5.0
SUCCESS_RADIUS = 1.0
DIRECTIONS = {"up": (0.0, 1.0), "down": (0.0, -1.0), "left": (-1.0, 0.0), "right": (1.0, 0.0)}
_D = GOAL_DISTANCE / math.sqrt(2.0)
DIAGONAL_GOALS = ((_D, _D), (-_D, _D), (-_D, -_D), (_D, -_D))


class _PointMass(MjxScene):
    episode_length = 50

    def __init__(self, goal_size: int, n_frames: int = 5):
        super().__init__(load_model("pointmass.xml"), n_frames, ObservationSplit(skill=4, goal=goal_size))

    def _start(self, key: jax.Array):
        qpos = math.sqrt(START_VARIANCE) * jax.random.normal(key, (2,))
        return self.physics_init(qpos, jnp.zeros(2))

    @staticmethod
    def skill_state(data) -> jax.Array:
        return jnp.concatenate([data.qpos, data.qvel])


class PointMassMove(_PointMass):
    """Free-space skill task: move along one direction as fast as possible."""

    task_param_names = ("direction",)
    actuation_cost = 0.1

    def __init__(self, direction: str):
        if direction not in DIRECTIONS:
            raise ValueError(f"unknown direction {direction!r}; known: {sorted(DIRECTIONS)}")
        super().__init__(goal_size=0)
        self.direction_name = direction
        self.direction = jnp.array(DIRECTIONS[direction])
        self.name = f"pointmass_{direction}"

    def reset(self, rng: jax.Array) -> State:
        data = self._start(rng)
        zero = jnp.zeros(())
        metrics = {"velocity_along": zero, "velocity_across": zero, "drift_across": zero, "invalid_action": zero}
        return State(data, self.skill_state(data), zero, zero, metrics, {k: zero for k in DRIFT_INFO})

    def step(self, state: State, action: jax.Array) -> State:
        action, invalid = self.check_action(action)
        data = self.physics_step(state.pipeline_state, action)
        velocity = data.qvel
        along, signed_across = along_and_across(velocity, self.direction)
        info, drift = net_drift(state.info, signed_across, self.dt)
        reward = along - self.actuation_cost * jnp.sum(action**2)
        # Update in place: brax's wrappers may have added their own entries.
        metrics = {**state.metrics, "velocity_along": along, "velocity_across": jnp.abs(signed_across),
                   "drift_across": drift, "invalid_action": invalid}
        return state.replace(
            pipeline_state=data, obs=self.skill_state(data), reward=reward, done=invalid, metrics=metrics, info=info
        )


class PointMassMultiGoal(_PointMass):
    """The composition task: reach the commanded diagonal goal, given as the goal part."""

    name = "pointmass"
    position_cost = 0.1
    actuation_cost = 0.05
    success_bonus = 1.0

    def __init__(self, goals=DIAGONAL_GOALS):
        super().__init__(goal_size=2)
        self.goals = jnp.array(goals, dtype=jnp.float32)

    def reset(self, rng: jax.Array) -> State:
        start_key, goal_key = jax.random.split(rng)
        data = self._start(start_key)
        goal = self.goals[jax.random.randint(goal_key, (), 0, self.goals.shape[0])]
        distance = jnp.linalg.norm(data.qpos - goal)
        zero = jnp.zeros(())
        metrics = {"distance": distance, "success": zero, "invalid_action": zero}
        info = {"goal": goal, "initial_distance": distance}
        return State(data, self._obs(data, goal), zero, zero, metrics, info)

    def _obs(self, data, goal):
        return jnp.concatenate([self.skill_state(data), goal])

    def path_xy(self, obs):
        return obs[..., :2]  # the skill state starts with the position

    def step(self, state: State, action: jax.Array) -> State:
        action, invalid = self.check_action(action)
        goal = state.info["goal"]
        data = self.physics_step(state.pipeline_state, action)
        distance = jnp.linalg.norm(data.qpos - goal)
        success = (distance < SUCCESS_RADIUS).astype(jnp.float32)
        reward = (
            -self.position_cost * distance
            - self.actuation_cost * jnp.sum(action**2)
            + self.success_bonus * success
        )
        done = jnp.maximum(success, invalid)
        metrics = {**state.metrics, "distance": distance, "success": success, "invalid_action": invalid}
        return state.replace(
            pipeline_state=data, obs=self._obs(data, goal), reward=reward, done=done, metrics=metrics
        )
