"""The ant scenes: four free-space skill tasks and the five ant tasks of the paper.

All scenes share one ant (``assets/ant.xml``: MuJoCo's standard 8-joint ant, 0.02 s physics
steps) in two variants. The paper's ant has a torque limit of 150 and acts every physics
step, as the authors' released ant does; HIRO's low-torque ant has a limit of 30 and holds
each action for 5 physics steps (0.1 s), as HIRO's does. Actions are in [-1, 1] and scaled
by the torque limit. Episode limits are set in seconds, so both variants' episodes last
equally long (a skill task's 20 s are 1,000 steps of the paper's ant, 200 of HIRO's).

Observation ``[skill state, task part]``. The skill state (27 values) is the torso's height
above the scene's ground, its orientation quaternion, the 8 joint angles and the 14 joint
velocities: no xy position, so skills trained in free space see the same kind of input
anywhere in a maze. The task part is the torso position and the goal (and each block's
position in Push and Fall).

Rewards are unscaled; the paper's reward scale of 5 is SAC's ``reward_scale``. The
control term uses the normalised action (the released code's Σ(a/150)²), and the
contact term the external contact forces on the ant's bodies, clipped to [-1, 1].

* ``AntMove(direction)``: up +y, down -y, left -x, right +x. Pays the torso's velocity
  along the direction (not its speed in any direction) minus half its speed across it,
  plus a survive term (0.25 while the ant has not fallen: torso above 0.2 m and not upside
  down) and the paper's control and contact terms. The episode ends when the ant falls.
  The 150-torque ant's skills cap the paid velocity at 1.5 m/s, pay 0.1 to survive and end
  at a leap above 1 m (``AntMove.STANDARD_REWARD``); a tilt cost and an end at a tilt are
  task parameters too, off by default.
* ``AntRandomGoal``, ``AntCrossMaze``: the paper's SAC tasks, reward
  -0.3 d² + 0.05 alive - 0.01 ‖a‖² - 0.001 contact; the episode ends at the goal.
* ``AntMaze``, ``AntPush``, ``AntFall``: HIRO's layouts (cells of 8 m, the ant starting at
  the origin), reward -d (xy; xyz for Fall), success when d < 5, 500-step episodes. Their
  ``goals`` argument picks random training goals ('train', the default) or HIRO's fixed
  evaluation goal ('test'; Fall has only that one).
"""

from __future__ import annotations

import math

import jax
import jax.numpy as jnp
import numpy as np
from mujoco import mjx

from envs_mjx import ant_model
from envs_mjx.ant_model import Block, Box, Layout
from envs_mjx.base import DRIFT_INFO, MjxScene, ObservationSplit, State, along_and_across, goals_mode, net_drift

TORQUES = {"standard": 150.0, "low_torque": 30.0}
# Physics steps per action, by torque limit. Holding the 150-torque ant's action for HIRO's
# 0.1 s gives five times the impulse per decision the authors' ant had: under random actions
# it was thrown over in 100% of episodes, within 21 steps on average (the authors' ant, acting
# every 0.02 s: 42% within 200 steps; results/skills_ant_attempts.md), and SAC learnt only to
# leap and fall.
FRAMES = {TORQUES["standard"]: 1, TORQUES["low_torque"]: 5}
DIRECTIONS = {"up": (0.0, 1.0), "down": (0.0, -1.0), "left": (-1.0, 0.0), "right": (1.0, 0.0)}
SKILL_STATE_SIZE = 27
# A fall: the torso below this height above the ground, or upside down. Gym's ant also ends
# episodes above 1 m, but the 150-torque ant hops higher than that under random actions
# (measured: 92% of random-action episodes ended that way, after 10 steps on average),
# which left SAC no experience of surviving; a hop is not a fall.
FALL_HEIGHT = 0.2
START_HEIGHT = 0.75
# Hips straight, ankles mid-range (the joint ranges are 30..70 and -70..-30 degrees).
JOINT_START = np.deg2rad([0.0, 50.0, 0.0, -50.0, 0.0, -50.0, 0.0, 50.0])
RESET_NOISE = 0.1
N_ANT_Q, N_ANT_V = 15, 14


class _Ant(MjxScene):
    """Shared ant physics, observation and reward terms; subclasses add the task."""

    episode_seconds = 50.0
    survive_reward = 0.05
    control_cost = 0.01
    contact_cost = 0.001

    def __init__(self, layout: Layout, torque: float, task_size: int, start=(0.0, 0.0), ground: float = 0.0,
                 plane: bool = True, torso_floor: bool = True, n_frames: int | None = None):
        if torque <= 0:
            raise ValueError(f"torque limit must be positive, got {torque}")
        n_frames = FRAMES.get(float(torque), 1) if n_frames is None else int(n_frames)
        if n_frames < 1:
            raise ValueError(f"n_frames (physics steps per action) must be >= 1, got {n_frames}")
        self.torque = float(torque)
        self.layout = layout
        super().__init__(ant_model.build_model(layout, torque, plane, torso_floor), n_frames=n_frames,
                         split=ObservationSplit(skill=SKILL_STATE_SIZE, goal=task_size))
        self.episode_length = max(1, round(self.episode_seconds / self.dt))
        self.ground = float(ground)
        self.start = (float(start[0]), float(start[1]))
        qpos0 = np.array(self.mj_model.qpos0, dtype=np.float32)
        qpos0[:3] = (*self.start, self.ground + START_HEIGHT)
        qpos0[3:7] = (1.0, 0.0, 0.0, 0.0)
        qpos0[7:N_ANT_Q] = JOINT_START
        self._qpos0 = jnp.asarray(qpos0)
        # A block's position is its start plus its slide joints' displacements, read from
        # qpos like the ant's own position (geom/body positions lag one physics step).
        self._block_start = np.array([b.box.center for b in layout.blocks], np.float32).reshape(-1, 3)
        self._block_slides = np.zeros((len(layout.blocks), 3, self.mj_model.nq), np.float32)
        for i, b in enumerate(layout.blocks):
            for axis in b.axes:
                adr = self.mj_model.jnt_qposadr[self.mj_model.joint(f"{b.name}_{axis}").id]
                self._block_slides[i, "xyz".index(axis), adr] = 1.0
        # Bodies of the ant: the world is body 0, the ant's 13 bodies come next.
        self._ant_bodies = slice(1, 14)

    # ---- state ----------------------------------------------------------------------
    def _start(self, key: jax.Array) -> mjx.Data:
        kq, kv = jax.random.split(key)
        noise = jax.random.uniform(kq, (N_ANT_Q - 7,), minval=-RESET_NOISE, maxval=RESET_NOISE)
        qpos = self._qpos0.at[7:N_ANT_Q].add(noise)
        qvel = jnp.zeros(self.mj_model.nv).at[:N_ANT_V].set(RESET_NOISE * jax.random.normal(kv, (N_ANT_V,)))
        return self.physics_reset(qpos, qvel)

    def skill_state(self, data: mjx.Data) -> jax.Array:
        height = data.qpos[2:3] - self.ground
        return jnp.concatenate([height, data.qpos[3:N_ANT_Q], data.qvel[:N_ANT_V]])

    def block_positions(self, data: mjx.Data) -> jax.Array:
        return (self._block_start + self._block_slides @ data.qpos).reshape(-1)

    # ---- reward terms -----------------------------------------------------------------
    @staticmethod
    def upright(data: mjx.Data) -> jax.Array:
        """The world z of the torso's z axis: 1 level, 0 on its side, -1 upside down."""
        qx, qy = data.qpos[4], data.qpos[5]
        return 1.0 - 2.0 * (qx**2 + qy**2)

    def alive(self, data: mjx.Data) -> jax.Array:
        """1 while the ant has not fallen: the torso above FALL_HEIGHT and not upside down."""
        height = data.qpos[2] - self.ground
        return ((height > FALL_HEIGHT) & (self.upright(data) > 0.0)).astype(jnp.float32)

    def contact_forces(self, data: mjx.Data) -> jax.Array:
        """Σ of squared external contact wrenches on the ant's bodies, each clipped to [-1, 1]."""
        data = mjx.rne_postconstraint(self.mjx_model, data)
        return jnp.sum(jnp.clip(data._impl.cfrc_ext[self._ant_bodies], -1.0, 1.0) ** 2)


# ---- free-space skill tasks ---------------------------------------------------------------
class AntMove(_Ant):
    """Free space: move along one direction as fast as possible, with no goal in sight."""

    # The direction tells the four skills apart; the reward's weights are parameters too,
    # so a sweep over them trains in one vmapped program (experiments/skill_sweep.py).
    task_param_names = ("direction", "survive_reward", "control_cost", "drift_cost", "velocity_cap", "max_height",
                        "tilt_cost", "min_upright")
    episode_seconds = 20.0
    velocity_reward = 1.0
    drift_cost = 0.5
    # The velocity term pays at most this speed (m/s): past it, a faster gait that risks a
    # fall earns nothing more. inf: uncapped.
    velocity_cap = math.inf
    # Gym's ant also ends an episode when the torso rises above 1 m (a leap); inf: never.
    max_height = math.inf
    # The 150-torque ant's skills (attempt L) fall by rolling over, at any time of the
    # episode: a cost on the torso's tilt, tilt_cost·(1 - upright), and an end of the episode
    # once upright drops below min_upright (0: upside down, the fall itself) are there to
    # sweep against that. Like max_height, min_upright is a training rule: skills are
    # evaluated on falls (composer.skill_training.EVALUATION_PARAMS).
    tilt_cost = 0.0
    min_upright = 0.0
    # The skills' reward was not released. With the paper's survive term of 0.05 SAC (the
    # 150-torque ant at 0.1 s per action) learnt to leap forward and fall within a second; with
    # Gym's 1 it learnt to stand still (0.1-0.5 m/s after 110k env steps): 0.25 between.
    survive_reward = 0.25
    # The 150-torque ant acting every 0.02 s still learnt to leap and fall under that reward
    # (GPU, 248k env steps: up for 13-22% of its episodes). Two sweeps of the up skill
    # (results/skills_ant_attempts.md, I and J) chose a gait reward capped at 1.5 m/s, Gym's
    # leap limit of 1 m and a survive term of 0.1: up for 80% of its episodes at 1.3 m/s.
    # Its skills still rolled over (up 77-90% of the episode) acting with about 70 of the 150
    # torque; a control cost of 0.3 on sum(a^2), with a survive term of 0.5 so that a step
    # still pays more than a fall, kept its trials up longer in two sweeps and three family
    # runs (training evaluation 0.72-0.76 of the episode against 0.65-0.66, at 1.05-1.09 m/s
    # against 1.24; results/skills_ant_attempts.md, Q to T). Under survive 0.1 the same cost
    # made falling early pay (0.11-0.32 of the episode up, in sweep Q).
    STANDARD_REWARD = {"velocity_cap": 1.5, "max_height": 1.0, "survive_reward": 0.5, "control_cost": 0.3}

    def __init__(self, direction: str, torque: float = TORQUES["standard"], n_frames: int | None = None):
        if direction not in DIRECTIONS:
            raise ValueError(f"unknown direction {direction!r}; known: {sorted(DIRECTIONS)}")
        super().__init__(Layout(), torque, task_size=0, n_frames=n_frames)
        if self.torque == TORQUES["standard"]:
            for name, value in self.STANDARD_REWARD.items():
                setattr(self, name, value)
        self.direction_name = direction
        self.direction = jnp.array(DIRECTIONS[direction])
        self.name = f"ant_{direction}"

    def reset(self, rng: jax.Array) -> State:
        data = self._start(rng)
        zero = jnp.zeros(())
        metrics = {k: zero for k in ("velocity_along", "velocity_across", "drift_across", "alive", "reward_velocity",
                                     "reward_drift", "reward_survive", "reward_control", "reward_contact",
                                     "reward_tilt", "up_z", "invalid_action", "unstable")}
        return State(data, self.skill_state(data), zero, zero, metrics, {k: zero for k in DRIFT_INFO})

    def step(self, state: State, action: jax.Array) -> State:
        before = state.pipeline_state.qpos[:2]
        data, action, invalid, unstable = self.advance(state.pipeline_state, action)
        velocity = (data.qpos[:2] - before) / self.dt
        along, signed_across = along_and_across(velocity, self.direction)
        across = jnp.abs(signed_across)
        info, drift = net_drift(state.info, signed_across, self.dt)
        upright = self.upright(data)
        alive = self.alive(data) * (data.qpos[2] - self.ground < self.max_height) * (upright > self.min_upright)
        terms = {
            "reward_velocity": self.velocity_reward * jnp.minimum(along, self.velocity_cap),
            "reward_drift": -self.drift_cost * across,
            "reward_survive": self.survive_reward * alive,
            "reward_control": -self.control_cost * jnp.sum(action**2),
            "reward_contact": -self.contact_cost * self.contact_forces(data),
            "reward_tilt": -self.tilt_cost * (1.0 - upright),
        }
        reward = self.unless_unstable(sum(terms.values()), unstable)
        done = jnp.maximum(jnp.maximum(invalid, unstable), 1.0 - alive)
        # up_z is the torso's tilt (upright()), not the cheetah's 0/1 "upright" flag.
        metrics = {**state.metrics, **{k: self.unless_unstable(v, unstable) for k, v in terms.items()},
                   "velocity_along": self.unless_unstable(along, unstable),
                   "velocity_across": self.unless_unstable(across, unstable),
                   "drift_across": self.unless_unstable(drift, unstable),
                   "alive": self.unless_unstable(alive, unstable), "up_z": self.unless_unstable(upright, unstable),
                   "invalid_action": invalid, "unstable": unstable}
        obs = self.unless_unstable(self.skill_state(data), unstable)
        # Only the scene's own entries: under brax's wrappers info also holds theirs (step
        # counters, the evaluator's eval_metrics dict), which are not ours to zero.
        info = {**info, **{k: self.unless_unstable(info[k], unstable) for k in DRIFT_INFO}}
        return state.replace(pipeline_state=data, obs=obs, reward=reward, done=done, metrics=metrics, info=info)


# ---- goal tasks -------------------------------------------------------------------------------
class _GoalTask(_Ant):
    """Reach a goal; subclasses choose the layout, the goal distribution and the reward."""

    success_radius = 1.0
    goal_dims = 2  # xy, or xyz for Fall
    ends_at_goal = False
    # figures evaluation keeps per episode (per goal too, where the scene has a fixed set): an
    # episode that ends fallen is one the ant could not finish (a goal task goes on after a fall)
    episode_metrics = ("success", "fallen")

    def __init__(self, layout: Layout, torque: float, **kwargs):
        task_size = 2 * self.goal_dims + 3 * len(layout.blocks)
        super().__init__(layout, torque, task_size=task_size, **kwargs)

    def sample_goal(self, key: jax.Array) -> jax.Array:
        raise NotImplementedError

    def task_reward(self, data: mjx.Data, action: jax.Array, distance: jax.Array,
                    previous_distance: jax.Array) -> dict:
        """The reward's terms after a step that ended ``distance`` from the goal, having started
        ``previous_distance`` from it (equal at a reset)."""
        raise NotImplementedError

    def _position(self, data):
        return data.qpos[: self.goal_dims]

    def path_xy(self, obs):
        # the task part starts with the torso's position (see _obs); the skill part has none
        return obs[..., self.split.skill : self.split.skill + 2]

    # HIRO's full-state goal space: its ant's qpos[:15] (the torso's xyz, its orientation
    # quaternion, the 8 joint angles), each within HIRO's limits: xy ±10 (hiro.goal_range
    # sets those), height ±0.5, orientation ±1, joints alternately ±0.5 and ±0.3.
    goal_state_bounds = (10.0, 10.0, 0.5, 1.0, 1.0, 1.0, 1.0, 0.5, 0.3, 0.5, 0.3, 0.5, 0.3, 0.5, 0.3)

    def goal_state(self, obs):
        """HIRO's full-state goal coordinates of ``obs``: the torso's xy, then the skill state's
        height above the ground, quaternion and joint angles (its first 13 entries), 15 in all."""
        return jnp.concatenate([self.path_xy(obs), obs[..., : len(self.goal_state_bounds) - 2]], axis=-1)

    def _obs(self, data, goal):
        return jnp.concatenate([self.skill_state(data), self._position(data), goal, self.block_positions(data)])

    def block_path_xy(self, obs):
        """Each movable block's xy in ``obs`` (its last 3 entries per block), (..., blocks, 2)."""
        blocks = len(self.layout.blocks)
        tail = obs[..., obs.shape[-1] - 3 * blocks:]
        return tail.reshape(tail.shape[:-1] + (blocks, 3))[..., :2]

    def reset(self, rng: jax.Array) -> State:
        start_key, goal_key = jax.random.split(rng)
        data = self._start(start_key)
        goal = self.sample_goal(goal_key).astype(jnp.float32)
        distance = jnp.linalg.norm(self._position(data) - goal)
        zero = jnp.zeros(())
        terms = self.task_reward(data, jnp.zeros(self.action_size), distance, distance)
        metrics = {**{k: zero for k in terms}, "distance": distance, "success": zero, "invalid_action": zero,
                   "unstable": zero, "fallen": 1.0 - self.alive(data)}
        # info's distance is the state's own, the step's distance before it (progress rewards):
        # an auto-reset takes info, unlike metrics, from the fresh episode's reset
        info = {"goal": goal, "initial_distance": distance, "distance": distance}
        return State(data, self._obs(data, goal), zero, zero, metrics, info)

    def step(self, state: State, action: jax.Array) -> State:
        goal = state.info["goal"]
        data, action, invalid, unstable = self.advance(state.pipeline_state, action)
        distance = jnp.linalg.norm(self._position(data) - goal)
        success = (distance < self.success_radius).astype(jnp.float32)
        terms = {k: self.unless_unstable(v, unstable)
                 for k, v in self.task_reward(data, action, distance, state.info["distance"]).items()}
        reward = sum(terms.values())
        done = jnp.maximum(invalid, unstable)
        if self.ends_at_goal:
            done = jnp.maximum(done, success)
        # fallen: on its side, upside down or the torso down (a goal task goes on after a fall, so
        # an episode that ends fallen is one the ant could not finish; evaluation's eval_fallen)
        metrics = {**state.metrics, **terms, "distance": self.unless_unstable(distance, unstable), "success": success,
                   "invalid_action": invalid, "unstable": unstable, "fallen": 1.0 - self.alive(data)}
        obs = self.unless_unstable(self._obs(data, goal), unstable)
        info = {**state.info, "distance": self.unless_unstable(distance, unstable)}
        return state.replace(pipeline_state=data, obs=obs, reward=reward, done=done, metrics=metrics, info=info)


class _PaperGoalTask(_GoalTask):
    """The paper's SAC ant tasks: squared distance, survive, control and contact terms."""

    episode_seconds = 20.0  # the released code's 1000 steps of 0.02 s
    distance_cost = 0.3
    ends_at_goal = True
    # The distance term. "squared": the paper's appendix, -0.3·d² every step (about -7.5 per
    # step at Random Goal's start, so SAC's values run to thousands); "progress": the authors'
    # released code, 0.3·(d before the step - d after it), zero for an ant standing still.
    DISTANCE_REWARDS = ("squared", "progress")

    def __init__(self, layout: Layout, torque: float, distance_reward: str = "squared", **kwargs):
        if distance_reward not in self.DISTANCE_REWARDS:
            raise ValueError(f"distance_reward {distance_reward!r} is not one of: {', '.join(self.DISTANCE_REWARDS)}")
        self.distance_reward = distance_reward
        super().__init__(layout, torque, **kwargs)

    def task_reward(self, data, action, distance, previous_distance):
        if self.distance_reward == "progress":
            distance_term = self.distance_cost * (previous_distance - distance)
        else:
            distance_term = -self.distance_cost * distance**2
        return {
            "reward_distance": distance_term,
            "reward_survive": self.survive_reward * self.alive(data),
            "reward_control": -self.control_cost * jnp.sum(action**2),
            "reward_contact": -self.contact_cost * self.contact_forces(data),
        }


class AntRandomGoal(_PaperGoalTask):
    """Goal uniform on the circle of radius 5 around the start; success within 0.25."""

    name = "ant_random_goal"
    goal_radius = 5.0
    success_radius = 0.25

    def __init__(self, torque: float = TORQUES["standard"], distance_reward: str = "squared"):
        super().__init__(Layout(), torque, distance_reward)

    def sample_goal(self, key):
        angle = jax.random.uniform(key, (), minval=0.0, maxval=2 * math.pi)
        return self.goal_radius * jnp.stack([jnp.cos(angle), jnp.sin(angle)])


# The released cross maze: walls of 6 x 1 x 2 m, the west arm starting at the origin.
_H, _V = (3.0, 0.5, 1.0), (0.5, 3.0, 1.0)
CROSS_MAZE_WALLS = tuple(
    Box((x, y, 1.0), half)
    for (x, y), half in [((1, 2.5), _H), ((1, -2.5), _H), ((-2, 0), _V), ((3.5, 5), _V), ((3.5, -5), _V),
                         ((6, 7.5), _H), ((6, -7.5), _H), ((8.5, 5), _V), ((8.5, -5), _V), ((11, 2.5), _H),
                         ((11, -2.5), _H), ((13.5, 0), _V)]
)
CROSS_MAZE_GOALS = ((6.0, -6.0), (6.0, 6.0), (12.0, 0.0))


class AntCrossMaze(_PaperGoalTask):
    """Plus-shaped corridor centred at (6, 0); one of three goals at the arms' ends."""

    name = "ant_cross_maze"
    success_radius = 1.0

    def __init__(self, torque: float = TORQUES["standard"], distance_reward: str = "squared"):
        # Twelve equal walls: nearest-bounding-sphere pruning is sound here, and 15 pairs
        # (three walls per collider) cover every wall the ant can touch at once.
        super().__init__(Layout(walls=CROSS_MAZE_WALLS, max_geom_pairs=15), torque, distance_reward)
        self.goals = jnp.array(CROSS_MAZE_GOALS, dtype=jnp.float32)

    def sample_goal(self, key):
        return self.goals[jax.random.randint(key, (), 0, self.goals.shape[0])]


# ---- HIRO's scenes ------------------------------------------------------------------------------
CELL = 8.0
WALL_HEIGHT = 4.0
MAZE_ROWS = ["11111", "1r001", "11101", "10001", "11111"]
PUSH_ROWS = ["11111", "10r11", "10B01", "11011", "11111"]
FALL_ROWS = ["1111", "1r01", "10B1", "1CC1", "1001", "1111"]
# Walls are single 8 m cells, equal boxes, so MJX's nearest-bounding-sphere pruning is
# sound; 15 pairs (three walls per collider) cover every wall the ant can touch at once.
HIRO_MAX_GEOM_PAIRS = 15
# Blocks are a little smaller than a cell so they slide between walls.
BLOCK_HALF = 0.49 * CELL
# HIRO's blocks weigh 0.0002 (Push) and 0.001 (Fall), 1/4500 of the ant. Under MJX's single
# solver iteration a block that light is squeezed past its joint limits when the ant pushes
# it (measured: 0.6 m past, with 20 N); at 0.01, still 1/90 of the ant, it stops within 2 cm.
BLOCK_MASS = 0.01


def _cell_center(rows, char):
    (i, j), (oi, oj) = ant_model.find_cell(rows, char), ant_model.find_cell(rows, "r")
    return CELL * (j - oj), CELL * (i - oi)


class _HiroTask(_GoalTask):
    """HIRO's reward, -distance to the goal; success when it is under 5; no early end.

    ``goals='train'`` draws each episode's goal uniformly in ``train_goal_box`` (where a scene
    has one) and ``goals='test'`` always uses ``test_goal``, the goal HIRO evaluates at."""

    episode_seconds = 50.0  # HIRO's 500 steps of 0.1 s
    success_radius = 5.0
    test_goal: tuple

    def __init__(self, layout: Layout, torque: float, goals: str = "train", **kwargs):
        self.goals_mode = goals_mode(goals)
        super().__init__(layout, torque, **kwargs)

    def task_reward(self, data, action, distance, previous_distance):
        return {"reward_distance": -distance}

    def sample_goal(self, key):
        if self.goals_mode == "test":
            return jnp.array(self.test_goal)
        lo, hi = self.train_goal_box
        return jax.random.uniform(key, (len(lo),), minval=jnp.array(lo), maxval=jnp.array(hi))


class AntMaze(_HiroTask):
    """The ⊃-shaped maze. Training goals are uniform in [-4, 20]² (HIRO's training
    distribution); the test goal is (0, 16), the far end."""

    name = "ant_maze"
    test_goal = (0.0, 16.0)
    train_goal_box = ((-4.0, -4.0), (20.0, 20.0))

    def __init__(self, torque: float = TORQUES["standard"], goals: str = "train"):
        walls = ant_model.grid_boxes(MAZE_ROWS, CELL, ant_model.find_cell(MAZE_ROWS, "r"), (0.0, WALL_HEIGHT),
                                     merge=False)
        super().__init__(Layout(walls=walls, max_geom_pairs=HIRO_MAX_GEOM_PAIRS), torque, goals)


class AntPush(_HiroTask):
    """A light block at (0, 8) blocks the way; the ant must push it aside to reach (0, 19),
    the test goal. Training goals are uniform in [-12, 12] x [-4, 20]."""

    name = "ant_push"
    test_goal = (0.0, 19.0)
    # The box spanning the layout's free cells (their centres run over x in [-8, 8] and
    # y in [0, 16], plus half a cell), as Maze's [-4, 20]² spans Maze's: goals anywhere the
    # ant or the block can be, the test goal included. Goals that fall inside a wall cell
    # cannot be reached, as with Maze's box.
    train_goal_box = ((-12.0, -4.0), (12.0, 20.0))
    block_mass = BLOCK_MASS

    def __init__(self, torque: float = TORQUES["standard"], goals: str = "train"):
        origin = ant_model.find_cell(PUSH_ROWS, "r")
        walls = ant_model.grid_boxes(PUSH_ROWS, CELL, origin, (0.0, WALL_HEIGHT), merge=False)
        bx, by = _cell_center(PUSH_ROWS, "B")
        # The outer walls stop the block exactly where its joints' limits of one cell each way
        # do, so only the three inner wall boxes need contacts with it, and those by its four
        # corner spheres (wall_corners), not by costly box-box pairs.
        block = Block("block", Box((bx, by, WALL_HEIGHT / 2), (BLOCK_HALF, BLOCK_HALF, WALL_HEIGHT / 2)),
                      axes=("x", "y"), ranges=((-CELL, CELL), (-CELL, CELL)), mass=self.block_mass,
                      damping=5 * self.block_mass, wall_corners=True)
        # The corners' 12 sphere-box pairs share a kind with the ant's: 12 more keeps every pair
        # the ant's colliders kept before among the nearest.
        layout = Layout(walls=walls, blocks=(block,), max_geom_pairs=HIRO_MAX_GEOM_PAIRS + 12)
        super().__init__(layout, torque, goals)


class AntFall(_HiroTask):
    """The floor is raised 4 m with a chasm across [-4, 12] x [12, 20]; the block at (8, 8)
    must be pushed into the chasm (it slides in y and drops) to bridge it to (0, 27, 4.5).
    HIRO trains Fall at its test goal too, so both goal modes use that one goal."""

    name = "ant_fall"
    test_goal = (0.0, 27.0, 4.5)
    goal_dims = 3
    block_mass = BLOCK_MASS

    def __init__(self, torque: float = TORQUES["standard"], goals: str = "train"):
        origin = ant_model.find_cell(FALL_ROWS, "r")
        # Walls stand from the chasm's bottom up to 4 m above the raised floor.
        walls = ant_model.grid_boxes(FALL_ROWS, CELL, origin, (0.0, 2 * WALL_HEIGHT), merge=False)
        floors = ant_model.grid_boxes(FALL_ROWS, CELL, origin, (0.0, WALL_HEIGHT), keep="0rB")
        bx, by = _cell_center(FALL_ROWS, "B")
        block = Block("block", Box((bx, by, 1.5 * WALL_HEIGHT), (BLOCK_HALF, BLOCK_HALF, WALL_HEIGHT / 2)),
                      axes=("y", "z"), ranges=((0.0, CELL), (-WALL_HEIGHT, 0.0)),
                      mass=self.block_mass, damping=5 * self.block_mass)
        # The raised floors (10 pairs) and the block (5) share a kind of pair: 15 keeps them all.
        super().__init__(Layout(walls=walls, floors=floors, blocks=(block,), max_geom_pairs=HIRO_MAX_GEOM_PAIRS),
                         torque, goals, ground=WALL_HEIGHT)

    def sample_goal(self, key):
        return jnp.array(self.test_goal)
