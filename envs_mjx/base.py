"""The scene base: a brax ``Env`` driven by ``mujoco.mjx``.

Every scene here follows brax's environment interface (``reset(key) -> State``,
``step(state, action) -> State``, ``observation_size``, ``action_size``), so brax's
wrappers and trainers run on our scenes and our trainer runs on brax's. (brax's
``EpisodeWrapper`` sizes its counters from the key's shape, so under brax's wrappers reset
with raw ``jax.random.PRNGKey`` keys, not typed ``jax.random.key`` ones.) A scene also
declares how its observation splits into the part its skills see and the task's goal
part, ``s = [s_hat, g]``.
"""

from __future__ import annotations

import copy
import dataclasses
import hashlib
import pathlib

import jax
import jax.numpy as jnp
import mujoco
import numpy as np
from brax.envs.base import Env, State
from mujoco import mjx

ASSETS = pathlib.Path(__file__).parent / "assets"
# A physics state with any qpos or qvel entry beyond this is a solver divergence on its way to
# NaN, not motion: no body of these scenes moves 1,000 m/s or rad/s (the ant's largest qvel
# entry over 2.3M healthy Random Goal transitions, 29 trials: 31). One flat SAC trial of ten
# on Random Goal reached a torso 2.6e7 m up and joint speeds of 1.5e9 while every entry stayed
# finite; with those transitions in its replay its epoch's mean log-probability hit 117,885.
DIVERGED = 1e3


@dataclasses.dataclass(frozen=True)
class ObservationSplit:
    """Sizes of the two parts of an observation ``[skill state, goal]``."""

    skill: int
    goal: int

    @property
    def total(self) -> int:
        return self.skill + self.goal

    def skill_part(self, obs: jax.Array) -> jax.Array:
        return obs[..., : self.skill]

    def goal_part(self, obs: jax.Array) -> jax.Array:
        return obs[..., self.skill :]


def limit_geom_pairs(root, max_geom_pairs: int | None) -> None:
    """Sets MJX's ``max_geom_pairs`` numeric on an MJCF tree (``xml.etree`` root), in place.

    Per kind of pair (sphere-box, capsule-box, ...), MJX then narrow-phases only this many
    pairs, those whose bounding spheres are nearest. None leaves every pair in.
    """
    if max_geom_pairs is None:
        return
    import xml.etree.ElementTree as ET

    custom = ET.Element("custom")
    ET.SubElement(custom, "numeric", name="max_geom_pairs", data=str(max_geom_pairs))
    root.insert(list(root).index(root.find("default")), custom)


def load_model(xml_name: str) -> mujoco.MjModel:
    return mujoco.MjModel.from_xml_path(str(ASSETS / xml_name))


def model_digest(mj_model: mujoco.MjModel) -> str:
    """A digest of everything in ``mj_model`` (its binary save): equal digests, equal models."""
    buffer = np.zeros(mujoco.mj_sizeModel(mj_model), np.uint8)
    mujoco.mj_saveModel(mj_model, None, buffer)
    return hashlib.sha1(buffer.tobytes()).hexdigest()


def _jitted_physics(model: mjx.Model) -> tuple:
    return jax.jit(lambda d: mjx.step(model, d)), jax.jit(lambda d: mjx.forward(model, d))


# model digest -> (step, forward) over the first MJX model put from it, shared by every scene
# built from an equal model (MjxScene._physics)
_PHYSICS: dict[str, tuple] = {}


class MjxScene(Env):
    """Base of every scene: owns the MJX model and the physics step.

    Subclasses build observations, rewards and resets; ``physics_step`` applies one
    control for ``n_frames`` physics steps.
    """

    name: str = "scene"
    # Names of the array attributes that tell one task of a family from another (a skill's
    # direction, a reward's weights). Tasks of a family differ only in these, so their
    # trials can train in one vmapped program (see ``with_task_params``).
    task_param_names: tuple[str, ...] = ()

    def __init__(self, mj_model: mujoco.MjModel, n_frames: int, split: ObservationSplit):
        self.mj_model = mj_model
        self.mjx_model = mjx.put_model(mj_model)
        self._physics_key = (model_digest(mj_model), self.mjx_model)
        self.n_frames = n_frames
        self.split = split

    @property
    def task_params(self) -> dict:
        return {k: jnp.asarray(getattr(self, k)) for k in self.task_param_names}

    def with_task_params(self, params: dict) -> "MjxScene":
        """A copy of this scene with other task parameters, which may be traced arrays."""
        unknown = set(params) - set(self.task_param_names)
        if unknown:
            raise ValueError(f"{self.name}: unknown task parameters {sorted(unknown)}; "
                             f"it has {list(self.task_param_names)}")
        clone = copy.copy(self)
        for k, v in params.items():
            setattr(clone, k, v)
        return clone

    # ---- brax Env interface -------------------------------------------------------
    @property
    def observation_size(self) -> int:
        return self.split.total

    @property
    def action_size(self) -> int:
        return int(self.mj_model.nu)

    @property
    def backend(self) -> str:
        return "mjx"

    @property
    def dt(self) -> float:
        return float(self.mj_model.opt.timestep) * self.n_frames

    # ---- physics --------------------------------------------------------------------
    def _physics(self) -> tuple:
        """(step, forward): ``mjx.step`` and ``mjx.forward`` over this scene's model, each behind
        one ``jax.jit``. A program that steps the scene at several call sites (training's step
        and evaluation's, a vmap inside a vmap) then traces MJX once per process and input shape
        instead of at every site, and the cached trace serves later programs and other scenes
        built from the same model (a skill family's tasks, a run's training and evaluation
        scenes): three vmapped ant_push steps traced in 5.9 s against 12.0 s on the CPU, a fourth
        in 0.05 s against 2.5 s. XLA inlines the nested call, so the compiled program is the same
        (bit-identical output on the CPU). A model set after construction gets its own pair."""
        digest, built = self._physics_key
        if self.mjx_model is built:
            if digest not in _PHYSICS:
                _PHYSICS[digest] = _jitted_physics(built)
            return _PHYSICS[digest]
        own = self.__dict__.get("_own_physics")
        if own is None or own[0] is not self.mjx_model:
            own = self._own_physics = (self.mjx_model, _jitted_physics(self.mjx_model))
        return own[1]

    def physics_init(self, qpos: jax.Array, qvel: jax.Array) -> mjx.Data:
        return self._physics()[1](self.physics_reset(qpos, qvel))

    def physics_reset(self, qpos: jax.Array, qvel: jax.Array) -> mjx.Data:
        """A start state without a forward pass, for resets inside training loops.

        ``mjx.step`` recomputes every derived quantity from ``qpos`` and ``qvel`` before it
        integrates, so the next step is exactly that of ``physics_init``; only the derived
        fields (body positions, contacts) read as zeros until then. Auto-reset wrappers
        compute a fresh start on every step, so skipping the forward pass saves one
        physics frame's cost per step.
        """
        data = mjx.make_data(self.mjx_model)
        return data.replace(qpos=qpos, qvel=qvel, ctrl=jnp.zeros(self.mj_model.nu))

    def physics_step(self, data: mjx.Data, ctrl: jax.Array) -> mjx.Data:
        data = data.replace(ctrl=ctrl)
        step = self._physics()[0]

        def frame(d, _):
            return step(d), None

        data, _ = jax.lax.scan(frame, data, None, length=self.n_frames)
        return data

    def advance(self, data: mjx.Data, action: jax.Array) -> tuple[mjx.Data, jax.Array, jax.Array, jax.Array]:
        """One control step, guarded: returns (data, action, invalid, unstable).

        ``invalid`` flags a non-finite action (applied as zeros, see ``check_action``) and
        ``unstable`` a physics state that went non-finite or diverged (an entry of qpos or
        qvel beyond ``DIVERGED``); scenes end the episode on either and pass outputs through
        ``unless_unstable``, so no NaN or diverged value reaches an observation or a reward.
        """
        action, invalid = self.check_action(action)
        data = self.physics_step(data, action)
        # |NaN| <= DIVERGED is false, so one comparison also catches the non-finite states
        sane = jnp.all(jnp.abs(data.qpos) <= DIVERGED) & jnp.all(jnp.abs(data.qvel) <= DIVERGED)
        return data, action, invalid, 1.0 - sane.astype(jnp.float32)

    def path_xy(self, obs: jax.Array) -> jax.Array:
        """Where in the plane an observation puts the agent (..., 2): what pictures draw as its path."""
        raise NotImplementedError(f"{type(self).__name__} does not say where its observations put the agent")

    @staticmethod
    def unless_unstable(x: jax.Array, unstable: jax.Array) -> jax.Array:
        return jnp.where(unstable > 0, jnp.zeros_like(x), x)

    def check_action(self, action: jax.Array) -> tuple[jax.Array, jax.Array]:
        """Refuses a wrongly shaped action at trace time; turns non-finite entries into a flag.

        Returns the action with non-finite entries zeroed and a float flag that is 1 where
        the action was invalid, so a scene can end the episode instead of letting NaNs into
        the physics state.
        """
        if action.shape[-1:] != (self.action_size,):
            raise ValueError(
                f"{self.name}: action has shape {tuple(action.shape)}, expected (..., {self.action_size})"
            )
        finite = jnp.all(jnp.isfinite(action), axis=-1)
        safe = jnp.where(finite[..., None], action, 0.0)
        return safe, 1.0 - finite.astype(jnp.float32)


def along_and_across(velocity: jax.Array, direction: jax.Array) -> tuple[jax.Array, jax.Array]:
    """A planar velocity's component along a unit direction, and its signed component across
    it (positive to the direction's right), as the skill tasks' rewards and drift use them."""
    return jnp.dot(velocity, direction), velocity[0] * direction[1] - velocity[1] * direction[0]


def net_drift(info: dict, across: jax.Array, dt: float) -> tuple[dict, jax.Array]:
    """Tracks a skill task's net drift: |signed displacement across its direction| / time.

    ``across`` is this step's signed velocity across the direction. A gait sways from side to
    side, so the mean of |velocity across| counts sway as drift; the net displacement over
    the episode does not. Returns the updated info and the drift so far (m/s).
    """
    displacement = info["across_displacement"] + across * dt
    elapsed = info["elapsed"] + dt
    return {**info, "across_displacement": displacement, "elapsed": elapsed}, jnp.abs(displacement) / elapsed


DRIFT_INFO = ("across_displacement", "elapsed")

# HIRO's goal tasks train on random goals and are evaluated at one fixed far goal.
GOAL_MODES = ("train", "test")


def goals_mode(goals: str) -> str:
    """Checks a goal task's ``goals`` argument: 'train' (its training goals) or 'test' (its evaluation goal)."""
    if goals not in GOAL_MODES:
        raise ValueError(f"goals must be 'train' or 'test', got {goals!r}")
    return goals


__all__ = ["MjxScene", "ObservationSplit", "State", "load_model", "ASSETS"]
