"""The paper's 2-D pusher: push the puck down, push it left, and push it to the bottom left.

Observation: the three joint angles, their velocities, the fingertip's xy and the puck's xy
(10, the skill state), then in the composition task the goal's xy (12). The skills do not
see a goal: push-left's line is x = -1 and push-down's y = -1 wherever the puck starts, so
the skill state says all they need. (They once saw a goal, (puck x at the start, -1) for
push down, and the composition task's (-1, -1) then lay outside what push down had seen: it
did not move the puck at all; results/oracle_weights.md.) The task's goal is (-1, -1).

Reward -‖puck - goal‖ - 0.1·‖fingertip - puck‖ - 0.1·‖a‖² (the paper's coefficients, the
action normalised); the skills measure the puck's distance to their line only. Episodes of
150 steps (7.5 s); the puck starts at x in [0.3, 1.0], y in [-1.0, -0.4], the joints within
±0.1 of the arm pointing along +x.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp

from envs_mjx.base import MjxScene, ObservationSplit, State, load_model

LINKS = (0.6, 0.6, 0.4)
PUCK_START = ((0.3, -1.0), (1.0, -0.4))
JOINT_NOISE = 0.1
TASK_GOAL = (-1.0, -1.0)
LINES = {"left": 0, "down": 1}  # the axis each skill pushes along, to the line at -1
SUCCESS_RADIUS = 0.1


def fingertip(qpos: jax.Array) -> jax.Array:
    """The fingertip's xy from the joint angles (planar forward kinematics)."""
    angles = jnp.cumsum(qpos[:3])
    lengths = jnp.array(LINKS)
    return jnp.stack([jnp.sum(lengths * jnp.cos(angles)), jnp.sum(lengths * jnp.sin(angles))])


SKILL_STATE_SIZE = 10


class _Pusher(MjxScene):
    episode_length = 150
    goal_cost, arm_cost, control_cost = 1.0, 0.1, 0.1
    goal_size = 0  # how much of the goal the observation ends with: 2 in the composition task

    def __init__(self):
        super().__init__(load_model("pusher2d.xml"), n_frames=5,
                         split=ObservationSplit(skill=SKILL_STATE_SIZE, goal=self.goal_size))

    def goal_for(self, puck: jax.Array) -> jax.Array:
        raise NotImplementedError

    def goal_distance(self, puck, goal) -> jax.Array:
        raise NotImplementedError

    def path_xy(self, obs):
        # the pictures follow the puck, what the task moves: the skill state ends with it
        return obs[..., 8:10]

    def _obs(self, data, goal):
        state = [data.qpos[:3], data.qvel[:3], fingertip(data.qpos), data.qpos[3:5]]
        return jnp.concatenate(state + ([goal] if self.goal_size else []))

    def reset(self, rng: jax.Array) -> State:
        kj, kp = jax.random.split(rng)
        joints = jax.random.uniform(kj, (3,), minval=-JOINT_NOISE, maxval=JOINT_NOISE)
        puck = jax.random.uniform(kp, (2,), minval=jnp.array(PUCK_START[0]), maxval=jnp.array(PUCK_START[1]))
        data = self.physics_reset(jnp.concatenate([joints, puck]), jnp.zeros(self.mj_model.nv))
        goal = self.goal_for(puck)
        zero = jnp.zeros(())
        distance = self.goal_distance(puck, goal)
        metrics = {k: zero for k in ("reward_goal", "reward_arm", "reward_control", "success",
                                     "puck_x", "puck_y", "invalid_action", "unstable")}
        metrics["distance"] = distance
        # initial_distance: the paper's metric is the final distance over this (training.evaluate)
        return State(data, self._obs(data, goal), zero, zero, metrics, {"goal": goal, "initial_distance": distance})

    def step(self, state: State, action: jax.Array) -> State:
        data, action, invalid, unstable = self.advance(state.pipeline_state, action)
        goal = state.info["goal"]
        puck = data.qpos[3:5]
        distance = self.goal_distance(puck, goal)
        terms = {
            "reward_goal": -self.goal_cost * distance,
            "reward_arm": -self.arm_cost * jnp.linalg.norm(fingertip(data.qpos) - puck),
            "reward_control": -self.control_cost * jnp.sum(action**2),
        }
        clean = lambda x: self.unless_unstable(x, unstable)  # noqa: E731
        terms = {k: clean(v) for k, v in terms.items()}
        metrics = {**state.metrics, **terms, "distance": clean(distance),
                   "success": (distance < SUCCESS_RADIUS).astype(jnp.float32), "puck_x": clean(puck[0]),
                   "puck_y": clean(puck[1]), "invalid_action": invalid, "unstable": unstable}
        return state.replace(pipeline_state=data, obs=clean(self._obs(data, goal)), reward=sum(terms.values()),
                             done=jnp.maximum(invalid, unstable), metrics=metrics)


class PusherPush(_Pusher):
    """Skill task: push the puck to the line x = -1 (left) or y = -1 (down).

    The line is a one-hot mask over (x, y), a task parameter: both skills train in one
    vmapped program.
    """

    task_param_names = ("line",)

    def __init__(self, direction: str):
        if direction not in LINES:
            raise ValueError(f"unknown direction {direction!r}; known: {sorted(LINES)}")
        super().__init__()
        self.direction_name = direction
        self.axis = LINES[direction]
        self.line = jnp.eye(2)[self.axis]
        self.name = f"pusher_{direction}"

    def goal_for(self, puck):
        return puck * (1.0 - self.line) - self.line

    def goal_distance(self, puck, goal):
        return jnp.abs(jnp.dot(puck - goal, self.line))


class Pusher(_Pusher):
    """The composition task: push the puck to the bottom left, (-1, -1)."""

    name = "pusher"
    goal_size = 2

    def goal_for(self, puck):
        return jnp.array(TASK_GOAL)

    def goal_distance(self, puck, goal):
        return jnp.linalg.norm(puck - goal)
