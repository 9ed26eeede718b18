"""HalfCheetah: the run and jump skill tasks in free space, and HalfCheetah Hurdle.

One cheetah (``assets/half_cheetah.xml``: MuJoCo's standard planar model, 0.01 s physics
steps, 5 per control step) in every scene. The skill state (17 values) is Gym's: the
torso's height and pitch, the six joint angles and the nine velocities, no x position.
The hurdle task adds two values, the next hurdle's x and the back foot's distance to it.

* ``CheetahSkill("run")``: forward velocity minus 0.1·‖a‖². In both skill tasks turning
  over onto the back ends the episode.
* ``CheetahSkill("jump")``: upward velocity (when rising) plus twice the height of the
  cheetah's lowest point above the floor, a small forward term (0.1·v_x) and the same
  control cost.
* ``CheetahHurdle``: bars of half-size (0.05, 1, 0.03) centred 0.2 m up at x = 3, 7, 11,
  15 (and more behind, as scenery: they do not collide); goal at x = 12, radius 1. The
  paper's reward -0.1·d - (hurdles ahead of the back foot) + 1000·I(goal) + 0.3·|v_z| + v_x
  - 2·I(collision), where d is the torso's distance to the goal (12, 0.5) in its plane and a
  collision is any contact between the cheetah and a bar. Reaching the goal ends the episode.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET

import jax
import jax.numpy as jnp
import mujoco
import numpy as np
from mujoco import mjx

from envs_mjx.base import ASSETS, MjxScene, ObservationSplit, State, limit_geom_pairs

SKILL_STATE_SIZE = 17
RESET_NOISE = 0.1
CONTROL_COST = 0.1
START_HEIGHT = 0.7  # the torso body's height when rootz is 0
# Collide with the bars: everything but the thighs, which the shins and feet shield.
HURDLE_COLLIDERS = ("torso", "head", "bshin", "bfoot", "fshin", "ffoot", "bthigh", "fthigh")
HURDLE_HALF = (0.05, 1.0, 0.03)
HURDLE_HEIGHT = 0.2
HURDLES = (3.0, 7.0, 11.0, 15.0)  # the ones that collide and count
SCENERY_HURDLES = (-15.0, -13.0, -9.0, -5.0, -1.0, 19.0, 23.0, 27.0)
GOAL = (12.0, 0.5)  # x, and the torso height at the goal
GOAL_RADIUS = 1.0


def build_xml(hurdles=(), scenery=(), max_geom_pairs: int | None = None) -> str:
    root = ET.parse(ASSETS / "half_cheetah.xml").getroot()
    world, contact = root.find("worldbody"), root.find("contact")
    for i, x in enumerate(hurdles):
        ET.SubElement(world, "geom", name=f"hurdle_{i}", type="box", pos=f"{x:g} 0 {HURDLE_HEIGHT:g}",
                      size=" ".join(f"{h:g}" for h in HURDLE_HALF), rgba="0.9 0.3 0.3 1")
        for g in HURDLE_COLLIDERS:
            ET.SubElement(contact, "pair", geom1=g, geom2=f"hurdle_{i}", condim="3")
    for x in scenery:
        ET.SubElement(world, "geom", type="box", pos=f"{x:g} 0 {HURDLE_HEIGHT:g}",
                      size=" ".join(f"{h:g}" for h in HURDLE_HALF), rgba="0.9 0.3 0.3 0.5")
    limit_geom_pairs(root, max_geom_pairs)
    return ET.tostring(root, encoding="unicode")


class _Cheetah(MjxScene):
    episode_length = 200  # 10 s, as the released 1000 steps of 0.01 s

    def __init__(self, mj_model: mujoco.MjModel, task_size: int):
        super().__init__(mj_model, n_frames=5, split=ObservationSplit(skill=SKILL_STATE_SIZE, goal=task_size))
        self._foot_body = {name: mj_model.body(name).id for name in ("bfoot", "ffoot")}

    def _start(self, key):
        kq, kv = jax.random.split(key)
        nq, nv = self.mj_model.nq, self.mj_model.nv
        qpos = jax.random.uniform(kq, (nq,), minval=-RESET_NOISE, maxval=RESET_NOISE)
        qvel = RESET_NOISE * jax.random.normal(kv, (nv,))
        return self.physics_reset(qpos, qvel)

    @staticmethod
    def skill_state(data) -> jax.Array:
        return jnp.concatenate([data.qpos[1:], data.qvel])


class CheetahSkill(_Cheetah):
    """A free-space skill task; ``run`` and ``jump`` differ only in their reward weights.

    Reward: w_forward·v_x + w_rise·max(v_z, 0) + w_height·clearance - 0.1·‖a‖², where the
    clearance is the height of the cheetah's lowest point above the floor (0 while a foot
    is down). Rewarding the torso's height instead pays the cheetah for standing on its
    hind legs, which clears nothing; the clearance pays only for leaving the ground.
    """

    task_param_names = ("weights",)
    peak_metrics = ("clearance",)  # evaluations report each episode's highest clearance
    WEIGHTS = {"run": (1.0, 0.0, 0.0), "jump": (0.1, 1.0, 2.0)}  # forward, rise, height

    def __init__(self, skill: str):
        if skill not in self.WEIGHTS:
            raise ValueError(f"unknown cheetah skill {skill!r}; known: {sorted(self.WEIGHTS)}")
        super().__init__(mujoco.MjModel.from_xml_string(build_xml()), task_size=0)
        self.skill = skill
        self.name = f"halfcheetah_{skill}"
        self.weights = jnp.array(self.WEIGHTS[skill])
        m = self.mj_model
        self._body_geoms = np.array([g for g in range(m.ngeom) if m.geom_bodyid[g] > 0])
        if not np.all(m.geom_type[self._body_geoms] == mujoco.mjtGeom.mjGEOM_CAPSULE):
            raise ValueError("the clearance assumes the cheetah is made of capsules")

    def clearance(self, data: mjx.Data) -> jax.Array:
        """The lowest point of the cheetah's capsules above the floor (exact for capsules)."""
        g = self._body_geoms
        radius, half = self.mjx_model.geom_size[g, 0], self.mjx_model.geom_size[g, 1]
        axis_z = data.geom_xmat[g, 2, 2]  # a capsule's axis is its local z
        return jnp.maximum(jnp.min(data.geom_xpos[g, 2] - jnp.abs(axis_z) * half - radius), 0.0)

    def reset(self, rng: jax.Array) -> State:
        data = self._start(rng)
        zero = jnp.zeros(())
        metrics = {k: zero for k in ("reward_forward", "reward_rise", "reward_height", "reward_control",
                                     "velocity_x", "height", "clearance", "upright", "invalid_action", "unstable")}
        return State(data, self.skill_state(data), zero, zero, metrics, {})

    def step(self, state: State, action: jax.Array) -> State:
        before = state.pipeline_state.qpos
        data, action, invalid, unstable = self.advance(state.pipeline_state, action)
        velocity = (data.qpos[:2] - before[:2]) / self.dt  # x and z of the torso
        clearance = self.clearance(mjx.kinematics(self.mjx_model, data))
        w_forward, w_rise, w_height = self.weights[0], self.weights[1], self.weights[2]
        clean = lambda x: self.unless_unstable(x, unstable)  # noqa: E731
        terms = {k: clean(v) for k, v in {
            "reward_forward": w_forward * velocity[0],
            "reward_rise": w_rise * jnp.maximum(velocity[1], 0.0),
            "reward_height": w_height * clearance,
            "reward_control": -CONTROL_COST * jnp.sum(action**2),
        }.items()}
        metrics = {**state.metrics, **terms, "velocity_x": clean(velocity[0]),
                   "height": clean(START_HEIGHT + data.qpos[1]), "clearance": clean(clearance),
                   # feet down, not on its back: a cheetah that flips over can still "run"
                   "upright": clean((jnp.cos(data.qpos[2]) > 0.0).astype(jnp.float32)),
                   "invalid_action": invalid, "unstable": unstable}
        # Turning over ends the episode: without that, SAC's run skill learnt to flip onto its
        # back and slide forward at 11 m/s, a skill that can neither jump nor be composed.
        flipped = 1.0 - metrics["upright"]
        done = jnp.maximum(jnp.maximum(invalid, unstable), flipped)
        return state.replace(pipeline_state=data, obs=clean(self.skill_state(data)),
                             reward=sum(terms.values()), done=done, metrics=metrics)


class CheetahHurdle(_Cheetah):
    """Run to x = 12 over the bars; the observation ends with the next bar's x and the back
    foot's distance to it."""

    name = "halfcheetah_hurdle"
    distance_cost, hurdle_cost, goal_bonus, vertical_reward, collision_cost = 0.1, 1.0, 1000.0, 0.3, 2.0

    def __init__(self):
        # The cheetah is shorter than the 4 m between bars: the 8 nearest bar pairs are all
        # that it can touch, so MJX narrow-phases only those.
        model = mujoco.MjModel.from_xml_string(build_xml(HURDLES, SCENERY_HURDLES, max_geom_pairs=8))
        super().__init__(model, task_size=2)
        self.hurdles = jnp.array(HURDLES + tuple(x for x in SCENERY_HURDLES if x > max(HURDLES)))
        self._counted = jnp.array(HURDLES)
        self._hurdle_geoms = np.array([model.geom(f"hurdle_{i}").id for i in range(len(HURDLES))])
        self._goal = jnp.array(GOAL)

    # pictures of a path draw it in the plane the cheetah runs in, with the counted bars
    path_axes = ("back foot x", "torso height")
    path_marks_x = HURDLES

    def path_xy(self, obs):
        # the observation has the torso's height first (qpos[1]; qpos[0], x, is left out) and
        # ends with the next bar's x and the back foot's distance to it
        return jnp.stack([obs[..., -2] - obs[..., -1], obs[..., 0]], axis=-1)

    def back_foot_x(self, data) -> jax.Array:
        """The back foot's x after the step (forward kinematics at the new qpos)."""
        return mjx.kinematics(self.mjx_model, data).xpos[self._foot_body["bfoot"], 0]

    def task_part(self, data, back_x):
        ahead = self.hurdles > back_x
        nxt = jnp.where(jnp.any(ahead), self.hurdles[jnp.argmax(ahead)], self.hurdles[-1])
        return jnp.stack([nxt, nxt - back_x])

    def collided(self, data) -> jax.Array:
        contact = data._impl.contact
        on_bar = jnp.isin(contact.geom, self._hurdle_geoms).any(axis=-1)
        return jnp.any(on_bar & (contact.dist < 0)).astype(jnp.float32)

    def _obs(self, data, back_x):
        return jnp.concatenate([self.skill_state(data), self.task_part(data, back_x)])

    def reset(self, rng: jax.Array) -> State:
        data = self._start(rng)
        back_x = self.back_foot_x(data)
        zero = jnp.zeros(())
        names = ("reward_distance", "reward_hurdles", "reward_goal", "reward_vertical", "reward_forward",
                 "reward_collision", "hurdles_ahead", "success", "collision", "invalid_action", "unstable")
        distance = self.goal_distance(data)
        metrics = {**{k: zero for k in names}, "distance": distance}
        # initial_distance: the paper's metric is the final distance over this (training.evaluate)
        return State(data, self._obs(data, back_x), zero, zero, metrics, {"initial_distance": distance})

    def goal_distance(self, data) -> jax.Array:
        """The torso's distance to the goal (12, 0.5) in the cheetah's plane."""
        torso = jnp.stack([data.qpos[0], START_HEIGHT + data.qpos[1]])
        return jnp.linalg.norm(torso - self._goal)

    def step(self, state: State, action: jax.Array) -> State:
        before = state.pipeline_state.qpos
        data, action, invalid, unstable = self.advance(state.pipeline_state, action)
        velocity = (data.qpos[:2] - before[:2]) / self.dt
        distance = self.goal_distance(data)
        success = (distance < GOAL_RADIUS).astype(jnp.float32)
        back_x = self.back_foot_x(data)
        ahead = jnp.sum(self._counted > back_x).astype(jnp.float32)
        collision = self.collided(data)
        terms = {
            "reward_distance": -self.distance_cost * distance,
            "reward_hurdles": -self.hurdle_cost * ahead,
            "reward_goal": self.goal_bonus * success,
            "reward_vertical": self.vertical_reward * jnp.abs(velocity[1]),
            "reward_forward": velocity[0],
            "reward_collision": -self.collision_cost * collision,
        }
        terms = {k: self.unless_unstable(v, unstable) for k, v in terms.items()}
        metrics = {**state.metrics, **terms, "distance": self.unless_unstable(distance, unstable),
                   "hurdles_ahead": ahead, "success": success, "collision": collision, "invalid_action": invalid,
                   "unstable": unstable}
        done = jnp.maximum(jnp.maximum(invalid, unstable), success)
        obs = self.unless_unstable(self._obs(data, back_x), unstable)
        return state.replace(pipeline_state=data, obs=obs, reward=sum(terms.values()), done=done, metrics=metrics)
