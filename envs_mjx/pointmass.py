"""Multi-goal point mass (paper section 5.3) and its four free-space skill tasks.

The mass moves in the plane under velocity actuators, so an action is a commanded
velocity, at most 1 per axis. It starts near the origin (variance 0.1). The multi-goal
task draws one of four goals on the diagonals at distance 5 per episode and pays a
position cost and an actuation cost; reaching within 1 of the goal pays a bonus and ends
the episode. The skill tasks (up +y, down -y, left -x, right +x) pay the velocity along
their direction and see no goal.

``PointMassMaze`` puts the same mass in HIRO's ⊃-shaped Ant Maze at a quarter of its scale
(cells of 2 m, walls it collides with), with HIRO's reward and goals: a stand-in for the ant
maze cheap enough for CPU tests of hierarchical agents, where the point-mass skills apply.
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET

import jax
import jax.numpy as jnp
import mujoco

from envs_mjx import ant, ant_model
from envs_mjx.ant_model import Box
from envs_mjx.base import (ASSETS, DRIFT_INFO, MjxScene, ObservationSplit, State, along_and_across, goals_mode,
                           load_model, net_drift)

START_VARIANCE = 0.1
GOAL_DISTANCE = 5.0
SUCCESS_RADIUS = 1.0
DIRECTIONS = {"up": (0.0, 1.0), "down": (0.0, -1.0), "left": (-1.0, 0.0), "right": (1.0, 0.0)}
_D = GOAL_DISTANCE / math.sqrt(2.0)
DIAGONAL_GOALS = ((_D, _D), (-_D, _D), (-_D, -_D), (_D, -_D))


class _PointMass(MjxScene):
    episode_length = 50

    def __init__(self, goal_size: int, n_frames: int = 5, mj_model: mujoco.MjModel | None = None):
        mj_model = load_model("pointmass.xml") if mj_model is None else mj_model
        super().__init__(mj_model, n_frames, ObservationSplit(skill=4, goal=goal_size))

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


# ---- HIRO's maze, for the point mass --------------------------------------------------------------
# HIRO's Ant Maze (ant.MAZE_ROWS, 8 m cells) at this scale: cells of 2 m. Its goals and success
# radius scale alike, so its test goal (0, 16) is (0, 4) here, the far end's centre. The mass
# acts every 0.25 s as in its skill tasks, so the point-mass skills meet the dynamics they were
# trained on. The corridor from the start to the far end is 12 m between cell centres, 12 s at
# the mass's top speed of 1 per axis (48 steps), so an episode of 100 steps (25 s) leaves a
# policy twice the time the corridor takes, and the high level of a HIRO agent acting every 10
# steps ten decisions.
MAZE_SCALE = 0.25
MAZE_CELL = MAZE_SCALE * ant.CELL
# The walls' height only matters to pictures: the mass moves in the plane z = 0.
MAZE_WALL_Z = (-0.15, 0.35)
# The skill tasks' start (variance 0.1 around the origin), clipped to a quarter cell so the mass
# never starts touching a wall.
MAZE_START_LIMIT = MAZE_CELL / 4


def _fmt(values) -> str:
    return " ".join(f"{float(v):.6g}" for v in values)


def maze_walls(rows: list[str], cell: float, z: tuple[float, float]) -> tuple[Box, ...]:
    """The walls of a grid maze whose outer ring is all wall, as few boxes: the ring's four
    sides (overlapping at the corners) and the inner wall cells merged by ``grid_boxes``.
    Each box is one sphere-box pair that MJX evaluates on every step."""
    if set(rows[0] + rows[-1] + "".join(r[0] + r[-1] for r in rows)) != {"1"}:
        raise ValueError("maze_walls needs a grid whose outer ring is all wall")
    oi, oj = ant_model.find_cell(rows, "r")
    n, m = len(rows), len(rows[0])
    x0, x1 = cell * (-oj - 0.5), cell * (m - 1 - oj + 0.5)
    y0, y1 = cell * (-oi - 0.5), cell * (n - 1 - oi + 0.5)
    zc, zh = (z[0] + z[1]) / 2, (z[1] - z[0]) / 2
    ring = (
        Box(((x0 + x1) / 2, y0 + cell / 2, zc), ((x1 - x0) / 2, cell / 2, zh)),
        Box(((x0 + x1) / 2, y1 - cell / 2, zc), ((x1 - x0) / 2, cell / 2, zh)),
        Box((x0 + cell / 2, (y0 + y1) / 2, zc), (cell / 2, (y1 - y0) / 2, zh)),
        Box((x1 - cell / 2, (y0 + y1) / 2, zc), (cell / 2, (y1 - y0) / 2, zh)),
    )
    inner = ant_model.grid_boxes([r[1:-1] for r in rows[1:-1]], cell, (oi - 1, oj - 1), z)
    return ring + inner


def maze_model(walls: tuple[Box, ...]) -> mujoco.MjModel:
    """The point mass of ``assets/pointmass.xml`` among ``walls``, one frictionless contact pair
    per wall: a wall stops the mass and lets it slide along."""
    root = ET.parse(ASSETS / "pointmass.xml").getroot()
    # Contacts add constraint rows. Newton's method solves the mass's problem of two dofs in a
    # step or two: against 100 iterations, positions differed by 1 mm at most over 400 steps
    # of random actions held for 10 steps each, along and into the walls.
    root.find("option").attrib.update(solver="Newton", iterations="2", ls_iterations="4")
    world, contact = root.find("worldbody"), ET.SubElement(root, "contact")
    for i, box in enumerate(walls):
        ET.SubElement(world, "geom", name=f"wall_{i}", type="box", pos=_fmt(box.center), size=_fmt(box.half),
                      rgba="0.55 0.55 0.6 1", contype="0", conaffinity="0")
        ET.SubElement(contact, "pair", geom1="mass", geom2=f"wall_{i}", condim="1")
    return mujoco.MjModel.from_xml_string(ET.tostring(root, encoding="unicode"))


class PointMassMaze(_PointMass):
    """The point mass in HIRO's Ant Maze at a quarter scale (cells of 2 m), with HIRO's task:
    reward -distance to the goal, success within 1.25 (HIRO's 5 for 8 m cells), episodes that
    end only at their time limit (100 steps of 0.25 s). Observation ``[qpos, qvel, goal]``: the
    point-mass skills' state, then the goal.

    ``goals='train'`` draws goals uniformly in [-1, 5]², the box spanning the maze's free cells
    (HIRO's [-4, 20]²); ``goals='test'`` always uses (0, 4), the far end (HIRO's (0, 16))."""

    name = "pointmass_maze"
    episode_length = 100
    cell = MAZE_CELL
    success_radius = MAZE_SCALE * ant.AntMaze.success_radius
    test_goal = tuple(MAZE_SCALE * g for g in ant.AntMaze.test_goal)
    train_goal_box = tuple(tuple(MAZE_SCALE * v for v in corner) for corner in ant.AntMaze.train_goal_box)

    def __init__(self, goals: str = "train"):
        self.goals_mode = goals_mode(goals)
        self.walls = maze_walls(ant.MAZE_ROWS, self.cell, MAZE_WALL_Z)
        super().__init__(goal_size=2, mj_model=maze_model(self.walls))

    def _start(self, key: jax.Array):
        qpos = math.sqrt(START_VARIANCE) * jax.random.normal(key, (2,))
        # No forward pass (see physics_reset): auto-reset wrappers build a start on every step,
        # and here a forward pass would run the wall contacts once more each time.
        return self.physics_reset(jnp.clip(qpos, -MAZE_START_LIMIT, MAZE_START_LIMIT), jnp.zeros(2))

    def sample_goal(self, key: jax.Array) -> jax.Array:
        if self.goals_mode == "test":
            return jnp.array(self.test_goal, dtype=jnp.float32)
        lo, hi = self.train_goal_box
        return jax.random.uniform(key, (2,), minval=jnp.array(lo), maxval=jnp.array(hi))

    def _obs(self, data, goal):
        return jnp.concatenate([self.skill_state(data), goal])

    def path_xy(self, obs):
        return obs[..., :2]  # the skill state starts with the position

    def reset(self, rng: jax.Array) -> State:
        start_key, goal_key = jax.random.split(rng)
        data = self._start(start_key)
        goal = self.sample_goal(goal_key)
        distance = jnp.linalg.norm(data.qpos - goal)
        zero = jnp.zeros(())
        metrics = {"distance": distance, "success": zero, "invalid_action": zero}
        info = {"goal": goal, "initial_distance": distance}
        return State(data, self._obs(data, goal), zero, zero, metrics, info)

    def step(self, state: State, action: jax.Array) -> State:
        action, invalid = self.check_action(action)
        goal = state.info["goal"]
        data = self.physics_step(state.pipeline_state, action)
        distance = jnp.linalg.norm(data.qpos - goal)
        success = (distance < self.success_radius).astype(jnp.float32)
        # No early end at the goal (HIRO's): only a non-finite action ends an episode before
        # its time limit, as in every scene.
        metrics = {**state.metrics, "distance": distance, "success": success, "invalid_action": invalid}
        return state.replace(pipeline_state=data, obs=self._obs(data, goal), reward=-distance, done=invalid,
                             metrics=metrics)
