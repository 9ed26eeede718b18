"""Videos of a trained policy: ``composer video RUN`` writes ``RUN/video.gif``.

``write_video`` restores a run folder's newest checkpoint (``runner.load_run``), steps
deterministic evaluation episodes of one trial in one jitted program (a finished episode
stops there), then renders each kept control step on the host with MuJoCo's own renderer
from the recorded ``qpos``/``qvel``. Beside each picture a panel shows the step, the time,
the reward and, for a composite with weights, one bar per skill with its current weight.

Rendering is headless: MuJoCo's EGL backend by default (``MUJOCO_GL=egl``; Mesa's
llvmpipe on a machine without a GPU, NVIDIA's EGL on a GPU host), or OSMesa with
``MUJOCO_GL=osmesa``. Without one, ``RenderingUnavailable`` says which Debian packages to
install. The rest of the project does not need either.

Cameras (``view_for``): a fixed camera straight down over the point mass's four goals and
over the pusher's table, over the whole of each ant task (its start, goals, blocks and the
maze around them; the long side across the picture), and a side view that follows the
cheetah along x. Goals that the scene's model does not draw itself are drawn as green
discs of the success radius (with a pole and a ball for the ant), and the agent leaves a
trail.
"""

from __future__ import annotations

import dataclasses
import functools
import gc
import importlib
import math
import os
import pathlib
import sys
from typing import NamedTuple

import jax
import jax.numpy as jnp
import mujoco
import numpy as np
from PIL import Image, ImageDraw, ImageFont

from composer.types import act_evaluating, start_memory

EGL_PACKAGES = "libegl1 libegl-mesa0 libgl1-mesa-dri"
OSMESA_PACKAGES = "libosmesa6"
DEFAULT_WIDTH, DEFAULT_HEIGHT = 640, 360  # the whole frame, panel included
DEFAULT_FPS = 30
MAX_FPS = 50  # GIF delays are in 1/100 s and browsers slow down delays under 0.02 s
MAX_FRAMES = 400
MIN_SIZE = (320, 200)
END_HOLD_MS = 1000  # the last frame of each episode stays this long
TRAIL_PIXELS = 3.0
SKILL_COLOURS = ((31, 119, 180), (255, 127, 14), (44, 160, 44), (214, 39, 40), (148, 103, 189),
                 (140, 86, 75), (227, 119, 194), (127, 127, 127), (188, 189, 34), (23, 190, 207))
TRACK_COLOUR = (225, 225, 225)
PANEL_BACKGROUND = (255, 255, 255)
TEXT_COLOUR = (30, 30, 30)
GOAL_RGBA = (0.1, 0.8, 0.2)


class RenderingUnavailable(RuntimeError):
    """No OpenGL context for headless rendering could be made."""


# ---- the GL backend ---------------------------------------------------------------------------
def gl_backend() -> str:
    """The MUJOCO_GL backend rendering will use: ``egl`` unless the variable says otherwise.

    MuJoCo picks its GL backend when it is first imported (by the scenes, long before
    anything renders), from MUJOCO_GL, GLFW's windows when unset. This sets the default
    before any GL context is made and has mujoco pick again, so nothing about GL is
    attempted until a picture is asked for.
    """
    backend = os.environ.get("MUJOCO_GL", "").strip().lower()
    if not backend:
        os.environ["MUJOCO_GL"] = backend = "egl"
    try:
        from mujoco.rendering.classic import gl_context

        if getattr(gl_context, "_MUJOCO_GL", backend) != backend:
            importlib.reload(gl_context)  # mujoco's Renderer looks GLContext up in this module
    except Exception as err:  # noqa: BLE001 (a missing library shows up as any kind of error)
        raise RenderingUnavailable(_unavailable(backend, err)) from None
    return backend


def _unavailable(backend: str, err: BaseException) -> str:
    detail = " ".join(f"{type(err).__name__}: {err}".split())
    if len(detail) > 160:
        detail = detail[:157] + "..."
    return (f"no OpenGL context for headless rendering with MUJOCO_GL={backend} ({detail}); "
            f"for EGL: apt-get install {EGL_PACKAGES} (`make system-deps`; or an NVIDIA driver) and "
            f"MUJOCO_GL=egl; for OSMesa: apt-get install {OSMESA_PACKAGES} and MUJOCO_GL=osmesa")


def open_renderer(model: mujoco.MjModel, height: int, width: int, max_geom: int = 10000) -> mujoco.Renderer:
    """A ``mujoco.Renderer``, or ``RenderingUnavailable`` naming what to install. Close it."""
    backend = gl_backend()
    # A context that fails half-made complains again when it is collected (mujoco's OSMesa
    # context): the one line below says it all, so that is silenced while it goes.
    hook, sys.unraisablehook = sys.unraisablehook, lambda *_: None
    try:
        try:
            from mujoco.rendering.classic.renderer import Renderer

            return Renderer(model, height, width, max_geom=max_geom)
        except Exception as err:  # noqa: BLE001
            message = _unavailable(backend, err)
        gc.collect()
    finally:
        sys.unraisablehook = hook
    raise RenderingUnavailable(message)


def check_rendering() -> str:
    """Makes a tiny GL context once per backend; returns ``"<backend>: <GL renderer>"`` (e.g.
    ``egl: llvmpipe (LLVM 15.0.6, 256 bits)``), or raises RenderingUnavailable."""
    backend = gl_backend()
    return f"{backend}: {_gl_renderer(backend)}"


@functools.lru_cache(maxsize=None)
def _gl_renderer(backend: str) -> str:
    renderer = open_renderer(mujoco.MjModel.from_xml_string("<mujoco/>"), 8, 8)
    try:
        from OpenGL import GL

        name = GL.glGetString(GL.GL_RENDERER)
        return name.decode(errors="replace") if isinstance(name, bytes) else str(name)
    except Exception:  # noqa: BLE001 (the name is only a hint)
        return "unknown renderer"
    finally:
        renderer.close()


def software_gl() -> bool:
    """Whether OpenGL runs on the CPU (Mesa's llvmpipe or softpipe, OSMesa)."""
    name = check_rendering().lower()
    return name.startswith("osmesa") or any(s in name for s in ("llvmpipe", "softpipe", "swrast", "software"))


# ---- the episodes -------------------------------------------------------------------------------
class Recording(NamedTuple):
    """Deterministic episodes of one trial, episode-major, on the host.

    State ``t`` (0 to ``lengths[e]``) is the one reached after ``t`` steps; step ``t`` is
    taken from state ``t``. Past an episode's end everything stays as it ended.
    """

    qpos: np.ndarray  # (episodes, steps + 1, nq)
    qvel: np.ndarray  # (episodes, steps + 1, nv)
    lengths: np.ndarray  # (episodes,) steps taken before the episode ended (or hit the limit)
    reward: np.ndarray  # (episodes, steps): the reward of step t (0 past the end)
    weights: np.ndarray | None  # (episodes, steps, skills): the weights that chose step t's action
    goal: np.ndarray | None  # (episodes, goal dims), from the scene's info["goal"]
    metrics: dict  # name -> (episodes, steps + 1), the scene's metrics at each state
    dt: float  # seconds per step


def trial_scene(run, trial: int):
    """The scene trial ``trial`` of a restored run trains on (its task parameters applied)."""
    if not 0 <= trial < len(run.labels):
        raise ValueError(f"trial {trial} is out of range: the run has {len(run.labels)} trial(s) "
                         f"({', '.join(run.labels)})")
    if run.params:
        return run.env.with_task_params(jax.tree.map(lambda x: x[trial], run.params))
    return run.env


def rollout_program(env, learner, episode_length: int):
    """``(learner_state, reset_keys) -> (first states, steps)``: deterministic episodes in
    parallel, each frozen once it ends (as ``training.rollout_from``), recording what the
    pictures need."""

    def rollout(learner_state, keys):
        state = jax.vmap(env.reset)(keys)

        def step(carry, _):
            state, alive, memory = carry
            action, info, memory = act_evaluating(learner, learner_state, state.obs, memory)
            nxt = jax.vmap(env.step)(state, action)
            live = alive > 0
            nxt = jax.tree.map(lambda new, old: jnp.where(live.reshape(live.shape + (1,) * (new.ndim - 1)), new, old),
                               nxt, state)
            out = {"qpos": nxt.pipeline_state.qpos, "qvel": nxt.pipeline_state.qvel, "reward": nxt.reward * alive,
                   "alive": alive, "metrics": _scalar_metrics(nxt.metrics)}
            if "weights" in info:
                out["weights"] = info["weights"]
            return (nxt, alive * (1.0 - nxt.done), memory), out

        start = (state, jnp.ones(keys.shape[0]), start_memory(learner, keys.shape[0]))
        (_, _, _), steps = jax.lax.scan(step, start, None, length=episode_length)
        first = {"qpos": state.pipeline_state.qpos, "qvel": state.pipeline_state.qvel,
                 "metrics": _scalar_metrics(state.metrics)}
        if "goal" in state.info:
            first["goal"] = state.info["goal"]
        return first, steps

    return rollout


def _scalar_metrics(metrics: dict) -> dict:
    return {k: v for k, v in metrics.items() if getattr(v, "ndim", None) == 1}


def record(run, episodes: int = 1, trial: int = 0, seed: int = 0) -> Recording:
    """``episodes`` deterministic episodes of trial ``trial`` of a restored run (``runner.load_run``)."""
    if episodes < 1:
        raise ValueError(f"episodes must be at least 1, got {episodes}")
    env = trial_scene(run, trial)
    learner_state = jax.tree.map(lambda x: x[trial], run.train_state.learner)
    program = jax.jit(rollout_program(env, run.learner, run.trainer.episode_length))
    first, steps = jax.device_get(program(learner_state, jax.random.split(jax.random.key(seed), episodes)))
    both = lambda a, b: np.swapaxes(np.concatenate([np.asarray(a)[None], np.asarray(b)], axis=0), 0, 1)  # noqa: E731
    metrics = {k: both(first["metrics"][k], steps["metrics"][k]) for k in first["metrics"] if k in steps["metrics"]}
    weights = np.swapaxes(np.asarray(steps["weights"]), 0, 1) if "weights" in steps else None
    return Recording(
        qpos=both(first["qpos"], steps["qpos"]), qvel=both(first["qvel"], steps["qvel"]),
        lengths=np.asarray(steps["alive"]).sum(axis=0).round().astype(int),
        reward=np.swapaxes(np.asarray(steps["reward"]), 0, 1), weights=weights,
        goal=np.asarray(first["goal"]) if "goal" in first else None, metrics=metrics, dt=float(env.dt))


def frame_plan(lengths, dt: float, fps: float = DEFAULT_FPS, max_frames: int = MAX_FRAMES):
    """Which states become frames: ``(frames, stride, delay_ms)``, ``frames`` a list of
    (episode, state). Every ``stride``-th step of each episode and its last state, with the
    stride the smallest that plays at most ``fps`` frames per second of simulated time and
    keeps to ``max_frames`` frames (but two per episode at least); each frame lasts
    ``delay_ms``, so the video plays in real time."""
    fps = min(float(fps), MAX_FPS)
    if fps <= 0:
        raise ValueError(f"fps must be positive, got {fps}")
    lengths = [int(n) for n in lengths]
    count = lambda s: sum(-(-n // s) + 1 for n in lengths)  # noqa: E731
    stride = max(1, math.ceil(1.0 / (dt * fps) - 1e-9))
    while count(stride) > max_frames and stride < max(lengths + [1]):
        stride += 1
    frames = [(e, t) for e, n in enumerate(lengths) for t in [*range(0, n, stride), n]]
    return frames, stride, max(20, int(round(stride * dt * 100)) * 10)


# ---- cameras and markers ------------------------------------------------------------------------
@dataclasses.dataclass
class View:
    """A free camera, fixed or following a body, and what to draw into the scene."""

    azimuth: float
    elevation: float
    distance: float
    lookat: tuple[float, float, float]
    track: int | None = None  # follow this body along ``track_axes`` (``lookat`` is then an offset)
    track_axes: tuple[float, float, float] = (1.0, 1.0, 1.0)
    trail: int | None = None  # draw this body's path so far
    trail_z: float | None = None  # at this height (None: the body's own)
    trail_rgba: tuple[float, float, float, float] = (1.0, 0.85, 0.1, 0.9)
    metres_per_pixel: float = 0.01  # at the lookat point, for marker sizes
    floor: tuple[float, float, float, float] | None = None  # (x0, x1, y0, y1) of a floor to draw, z below
    floor_z: float = 0.0
    enlarge: dict = dataclasses.field(default_factory=dict)  # geom name -> radius drawn (tiny agents)
    backdrop_y: float | None = None  # a side view's sky: a wall at this y behind the scene

    def camera(self, data: mujoco.MjData) -> mujoco.MjvCamera:
        cam = mujoco.MjvCamera()
        cam.type = mujoco.mjtCamera.mjCAMERA_FREE
        cam.azimuth, cam.elevation, cam.distance = self.azimuth, self.elevation, self.distance
        lookat = np.asarray(self.lookat, float)
        if self.track is not None:
            axes = np.asarray(self.track_axes, float)
            lookat = axes * (data.xpos[self.track] + lookat) + (1.0 - axes) * lookat
        cam.lookat[:] = lookat
        return cam


def _overhead(region, aspect: float, fovy: float, z: float = 0.0, margin: float = 1.06, elevation: float = -90.0,
              **kwargs) -> View:
    """A camera looking down on ``region`` (x0, x1, y0, y1), its long side across the picture."""
    x0, x1, y0, y1 = region
    w, h = x1 - x0, y1 - y0
    tan = math.tan(math.radians(fovy) / 2)
    upright = max(h / 2, w / 2 / aspect)  # azimuth 90: +x right, +y up
    turned = max(w / 2, h / 2 / aspect)  # azimuth 180: +y right, +x down
    azimuth, half = (90.0, upright) if upright <= turned else (180.0, turned)
    half *= margin
    return View(azimuth, elevation, half / tan, ((x0 + x1) / 2, (y0 + y1) / 2, z),
                metres_per_pixel=2 * half, **kwargs)  # divided by the picture's height by view_for


def _ant_region(env) -> tuple[float, float, float, float]:
    """Everything an ant task's episode can involve: start, goals (with their success
    radius), the blocks and as far as they can slide, within the maze's walls."""
    pts = [np.array(env.start) - 3.0, np.array(env.start) + 3.0]
    reach = max(float(getattr(env, "success_radius", 1.0)), 1.0) + 1.0
    goals = []
    if hasattr(env, "goals"):
        goals += list(np.asarray(env.goals)[:, :2])
    for name in ("goal", "test_goal"):
        if hasattr(env, name):
            goals.append(np.asarray(getattr(env, name), float)[:2])
    for g in goals:
        pts += [g - reach, g + reach]
    if hasattr(env, "goal_radius"):
        r = float(env.goal_radius) + reach
        pts += [np.array(env.start) - r, np.array(env.start) + r]
    if hasattr(env, "train_goal_box"):
        lo, hi = (np.asarray(b, float) for b in env.train_goal_box)
        pts += [lo - 1.0, hi + 1.0]
    for block in env.layout.blocks:
        lo, hi = block.box.lower()[:2].astype(float), block.box.upper()[:2].astype(float)
        for axis, rng in zip(block.axes, block.ranges):
            if axis in "xy" and rng is not None:
                k = "xy".index(axis)
                lo[k] += rng[0]
                hi[k] += rng[1]
        pts += [lo, hi]
    pts = np.array(pts)
    lo, hi = pts.min(axis=0), pts.max(axis=0)
    boxes = env.layout.walls + env.layout.floors
    if boxes:  # no further than the walls' outside
        wlo = np.min([b.lower()[:2] for b in boxes], axis=0)
        whi = np.max([b.upper()[:2] for b in boxes], axis=0)
        lo, hi = np.maximum(lo, wlo), np.minimum(hi, whi)
    return float(lo[0]), float(hi[0]), float(lo[1]), float(hi[1])


def view_for(env, width: int, height: int) -> View:
    """The camera for a scene's picture of ``width`` x ``height`` pixels."""
    from envs_mjx import ant, cheetah, pointmass, pusher

    model = env.mj_model
    aspect, fovy = width / height, float(model.vis.global_.fovy)

    def body(name):
        return int(model.body(name).id)

    if isinstance(env, pointmass.PointMassMaze):  # the whole maze, walls included
        lo = np.min([b.lower()[:2] for b in env.walls], axis=0)
        hi = np.max([b.upper()[:2] for b in env.walls], axis=0)
        view = _overhead((lo[0], hi[0], lo[1], hi[1]), aspect, fovy, trail=body("mass"), trail_z=-0.05,
                         floor_z=-0.15, trail_rgba=(0.85, 0.35, 0.1, 0.9))
    elif isinstance(env, pointmass._PointMass):
        goals = np.asarray(getattr(env, "goals", [pointmass.DIAGONAL_GOALS[0]]))  # a skill task: as far
        r = float(np.abs(goals).max()) + pointmass.SUCCESS_RADIUS + 0.5
        view = _overhead((-r, r, -r, r), aspect, fovy, trail=body("mass"), trail_z=-0.05, floor_z=-0.15,
                         trail_rgba=(0.85, 0.35, 0.1, 0.9))
    elif isinstance(env, pusher._Pusher):
        view = _overhead((-1.7, 1.7, -1.7, 1.7), aspect, fovy, z=-0.1, trail=body("puck"), trail_z=-0.09,
                         trail_rgba=(0.2, 0.3, 0.9, 0.8))
    elif isinstance(env, cheetah._Cheetah):
        view = View(90.0, -18.0, 5.5, (0.8, 0.0, 0.45), track=body("torso"), track_axes=(1.0, 0.0, 0.0),
                    backdrop_y=float(model.geom("floor").size[1]) + 0.05)
        view.metres_per_pixel = 2 * view.distance * math.tan(math.radians(fovy) / 2)
    elif isinstance(env, ant._GoalTask):
        ground = float(env.ground)
        view = _overhead(_ant_region(env), aspect, fovy, z=ground, trail=body("torso"), trail_z=ground + 0.05)
    elif isinstance(env, ant._Ant):  # a skill task in free space: follow the ant
        view = View(90.0, -35.0, 7.0, (0.0, 0.0, 0.0), track=body("torso"), trail=body("torso"),
                    trail_z=float(env.ground) + 0.05)
        view.metres_per_pixel = 2 * view.distance * math.tan(math.radians(fovy) / 2)
    else:  # any other scene: follow its first body
        view = View(90.0, -30.0, 3.0 * float(model.stat.extent), (0.0, 0.0, 0.0), track=1)
        view.metres_per_pixel = 2 * view.distance * math.tan(math.radians(fovy) / 2)
    view.metres_per_pixel /= height
    if isinstance(env, pointmass._PointMass):  # a point: draw it at least 10 pixels across, on a floor
        view.enlarge = {"mass": max(float(model.geom("mass").size[0]), 5 * view.metres_per_pixel)}
        half = view.distance * 2.0
        view.floor = (-half, half, -half, half)
    return view


def _has_goal_drawn(model: mujoco.MjModel) -> bool:
    return any(mujoco.mj_name2id(model, kind, "goal") >= 0 for kind in (mujoco.mjtObj.mjOBJ_SITE,
                                                                         mujoco.mjtObj.mjOBJ_GEOM))


def goal_markers(env, goal, view: View) -> list[tuple]:
    """Geoms ``(type, size, pos, mat, rgba)`` that show the goal where the model has none."""
    from envs_mjx import ant, cheetah, pointmass

    if _has_goal_drawn(env.mj_model):
        return []
    eye = np.eye(3).ravel()
    px = view.metres_per_pixel
    disc = cyl = mujoco.mjtGeom.mjGEOM_CYLINDER
    ball = mujoco.mjtGeom.mjGEOM_SPHERE
    out = []
    if isinstance(env, pointmass.PointMassMaze):  # the episode's goal, as for the ant's tasks
        if goal is not None:
            g = np.asarray(goal, float)
            out.append((disc, (float(env.success_radius), 0.01, 0), (g[0], g[1], -0.12), eye, (*GOAL_RGBA, 0.55)))
            out.append((ball, (max(0.05, 3 * px),) * 3, (g[0], g[1], -0.1), eye, (*GOAL_RGBA, 1.0)))
    elif isinstance(env, pointmass._PointMass):
        goals = np.asarray(getattr(env, "goals", np.zeros((0, 2))))
        for g in goals:
            current = goal is not None and np.allclose(g, np.asarray(goal)[:2])
            out.append((disc, (pointmass.SUCCESS_RADIUS, 0.01, 0), (g[0], g[1], -0.12), eye,
                        (*GOAL_RGBA, 0.55 if current else 0.18)))
            out.append((ball, (max(0.05, 3 * px),) * 3, (g[0], g[1], -0.1), eye, (*GOAL_RGBA, 1.0 if current else 0.4)))
    elif isinstance(env, cheetah.CheetahHurdle):
        x, z = cheetah.GOAL
        facing = np.array([[1, 0, 0], [0, 0, 1], [0, -1, 0]], float).ravel()  # the disc faces the camera (y)
        out.append((disc, (cheetah.GOAL_RADIUS, 0.01, 0), (x, 0.0, z), facing, (*GOAL_RGBA, 0.35)))
        out.append((cyl, (0.03, 0.9, 0), (x, 0.3, 0.9), eye, (*GOAL_RGBA, 1.0)))
    elif isinstance(env, ant._GoalTask) and goal is not None:
        g, ground = np.asarray(goal, float), float(env.ground)
        out.append((disc, (float(env.success_radius), 0.01, 0), (g[0], g[1], ground + 0.03), eye, (*GOAL_RGBA, 0.35)))
        pole = max(0.05, 1.5 * px)
        height = max(1.5, 25 * px)
        out.append((cyl, (pole, height / 2, 0), (g[0], g[1], ground + height / 2), eye, (*GOAL_RGBA, 1.0)))
        out.append((ball, (max(0.2, 5 * px),) * 3, (g[0], g[1], ground + height), eye, (*GOAL_RGBA, 1.0)))
    return out


# ---- pictures -----------------------------------------------------------------------------------
class SceneRenderer:
    """Pictures of one scene from recorded physics states, through one GL context."""

    def __init__(self, env, width: int, height: int):
        self.env = env
        self.width, self.height = int(width), int(height)
        model = _copy_model(env.mj_model)  # the scene's own stays as it is
        self.view = view_for(env, self.width, self.height)
        vis = model.vis
        vis.global_.offwidth = max(vis.global_.offwidth, self.width)
        vis.global_.offheight = max(vis.global_.offheight, self.height)
        extent = max(float(model.stat.extent), 1e-3)
        vis.map.zfar = max(float(vis.map.zfar), 4.0 * self.view.distance / extent)
        vis.map.znear = min(float(vis.map.znear), 0.05 * self.view.distance / extent)
        if software_gl():  # on a CPU, 4096-pixel shadow maps and 4x multisampling cost 4x the time
            vis.quality.shadowsize = min(int(vis.quality.shadowsize), 1024)
            vis.quality.offsamples = 0
        if model.nlight:  # the scene lights itself: a dimmer headlight keeps lit faces from washing out
            vis.headlight.ambient[:] = (0.25, 0.25, 0.25)
            vis.headlight.diffuse[:] = (0.3, 0.3, 0.3)
            vis.headlight.specular[:] = (0.05, 0.05, 0.05)
            model.light_specular[:] = 0.05  # and cameras looking straight down see no glare
            model.light_diffuse[:] = np.minimum(model.light_diffuse, 0.7)
        else:  # the headlight is all the light there is
            vis.headlight.ambient[:] = (0.45, 0.45, 0.45)
            vis.headlight.diffuse[:] = (0.55, 0.55, 0.55)
            vis.headlight.specular[:] = (0.1, 0.1, 0.1)
        for name, radius in self.view.enlarge.items():
            model.geom(name).size[0] = radius
            model.geom(name).rgba[:] = (0.9, 0.35, 0.1, 1.0)
        self.model = model
        self.data = mujoco.MjData(model)
        self.renderer = open_renderer(model, self.height, self.width)

    def close(self) -> None:
        if self.renderer is not None:
            self.renderer.close()
            self.renderer = None

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    def render(self, qpos, qvel=None, goal=None, trail=None) -> np.ndarray:
        """The picture (height, width, 3) of the state ``qpos`` (``trail``: earlier body positions)."""
        data = self.data
        data.qpos[:] = qpos
        data.qvel[:] = 0.0 if qvel is None else qvel
        mujoco.mj_forward(self.model, data)
        self.renderer.update_scene(data, camera=self.view.camera(data))
        scene = self.renderer.scene
        for marker in self._extras(goal, trail):
            if scene.ngeom >= scene.maxgeom:
                break
            _add(scene, *marker)
        return self.renderer.render()

    def _extras(self, goal, trail):
        view = self.view
        eye = np.eye(3).ravel()
        if view.backdrop_y is not None:
            x = float(self.data.xpos[view.track, 0]) if view.track is not None else 0.0
            yield (mujoco.mjtGeom.mjGEOM_BOX, (4.0 * view.distance, 0.01, 3.0 * view.distance),
                   (x, view.backdrop_y, 0.0), eye, (0.6, 0.7, 0.82, 1.0), 0.4)
        if view.floor is not None:
            x0, x1, y0, y1 = view.floor
            yield (mujoco.mjtGeom.mjGEOM_BOX, ((x1 - x0) / 2, (y1 - y0) / 2, 0.005),
                   ((x0 + x1) / 2, (y0 + y1) / 2, view.floor_z), eye, (0.86, 0.88, 0.9, 1.0))
            z = view.floor_z + 0.006
            line = lambda k: (0.7, 0.72, 0.76, 1.0) if k else (0.5, 0.5, 0.55, 1.0)  # noqa: E731 (axes darker)
            for k in range(math.ceil(x0), math.floor(x1) + 1):  # a 1 m grid
                yield (mujoco.mjtGeom.mjGEOM_BOX, (0.01, (y1 - y0) / 2, 0.001), (k, (y0 + y1) / 2, z), eye, line(k))
            for k in range(math.ceil(y0), math.floor(y1) + 1):
                yield (mujoco.mjtGeom.mjGEOM_BOX, ((x1 - x0) / 2, 0.01, 0.001), ((x0 + x1) / 2, k, z), eye, line(k))
        yield from goal_markers(self.env, goal, view)
        if trail is not None and len(trail) > 1:
            pts = np.asarray(trail, float)
            if len(pts) > 300:
                pts = pts[np.linspace(0, len(pts) - 1, 300).round().astype(int)]
            if view.trail_z is not None:
                pts = np.column_stack([pts[:, :2], np.full(len(pts), view.trail_z)])
            for a, b in zip(pts[:-1], pts[1:]):
                if np.linalg.norm(b - a) > 1e-6:
                    yield ("line", TRAIL_PIXELS, a, b, view.trail_rgba)

    def trail_points(self, qpos_path) -> np.ndarray | None:
        """The trail body's positions along ``qpos_path`` (states, nq), by forward kinematics."""
        if self.view.trail is None:
            return None
        data = mujoco.MjData(self.model)
        out = np.empty((len(qpos_path), 3))
        for i, q in enumerate(qpos_path):
            data.qpos[:] = q
            mujoco.mj_kinematics(self.model, data)
            out[i] = data.xpos[self.view.trail]
        return out


def _copy_model(model: mujoco.MjModel) -> mujoco.MjModel:
    import copy

    return copy.deepcopy(model)


def _add(scene: mujoco.MjvScene, kind, size, pos, mat, rgba, emission: float = 0.0) -> None:
    geom = scene.geoms[scene.ngeom]
    if kind == "line":  # a GL line from pos to mat, size pixels wide (cheap: no shadow, one draw)
        mujoco.mjv_initGeom(geom, mujoco.mjtGeom.mjGEOM_LINE, np.zeros(3), np.zeros(3), np.eye(3).ravel(),
                            np.asarray(rgba, np.float32))
        mujoco.mjv_connector(geom, mujoco.mjtGeom.mjGEOM_LINE, float(size), np.asarray(pos, float),
                             np.asarray(mat, float))
    else:
        mujoco.mjv_initGeom(geom, int(kind), np.asarray(size, float), np.asarray(pos, float),
                            np.asarray(mat, float), np.asarray(rgba, np.float32))
    geom.category = mujoco.mjtCatBit.mjCAT_DECOR
    geom.specular, geom.shininess, geom.reflectance = 0.0, 0.0, 0.0  # flat colours: no banding in a GIF
    geom.emission = emission
    scene.ngeom += 1


def initial_qpos(env) -> np.ndarray:
    """A typical start state of a scene, without MJX: the ant standing at its start, the
    pusher's puck in the middle of its start box, the model's ``qpos0`` otherwise."""
    from envs_mjx import ant, pusher

    qpos = np.array(env.mj_model.qpos0, float)
    if isinstance(env, ant._Ant):
        qpos[:] = np.asarray(env._qpos0)
    elif isinstance(env, pusher._Pusher):
        qpos[3:5] = np.mean(pusher.PUCK_START, axis=0)
    return qpos


def default_goal(env):
    """One goal of the scene (for a picture of its start), or None."""
    for name in ("goals",):
        if hasattr(env, name):
            return np.asarray(getattr(env, name))[0]
    for name in ("test_goal", "goal"):
        if hasattr(env, name):
            return np.asarray(getattr(env, name), float)
    if hasattr(env, "goal_radius"):
        return np.array([float(env.goal_radius), 0.0])
    return None


def picture(env, qpos=None, goal=None, width: int = 480, height: int = 360) -> np.ndarray:
    """One picture of a scene (by default at its start, with one of its goals), no panel."""
    qpos = initial_qpos(env) if qpos is None else qpos
    with SceneRenderer(env, width, height) as r:
        return r.render(qpos, goal=default_goal(env) if goal is None else goal)


# ---- the panel ----------------------------------------------------------------------------------
def _font(size: int):
    try:
        return ImageFont.load_default(size=size)
    except (TypeError, OSError, ImportError):  # an old Pillow or one without FreeType
        return ImageFont.load_default()


@dataclasses.dataclass(frozen=True)
class PanelLayout:
    """Where the panel lies in a frame (``left``: its first column) and each skill's bar:
    ``bars[i]`` is the full-length track (x0, y0, x1, y1) in frame pixels; weight w fills
    ``round(w * (x1 - x0))`` columns of it from x0 in ``SKILL_COLOURS[i]``."""

    left: int
    width: int
    height: int
    font_size: int
    bars: tuple
    names: tuple


def panel_width(width: int) -> int:
    return int(min(320, max(170, round(0.32 * width))))


class Panel:
    def __init__(self, left: int, width: int, height: int, names=None, note: str = ""):
        self.font_size = max(9, min(16, round(height / 25)))
        self.font = _font(self.font_size)
        self.line = self.font_size + 5
        self.names = tuple(names) if names else ()
        self.note = note
        self.margin = max(6, self.font_size // 2)
        self.text_lines = 7  # title, trial, episode, step, reward, return, one metric
        top = self.margin + self.line * (self.text_lines + 0.5) + self.line  # + the bars' heading
        bars = []
        if self.names:
            probe = ImageDraw.Draw(Image.new("RGB", (1, 1)))
            label_w = max(probe.textlength(n, font=self.font) for n in self.names) + 6
            value_w = probe.textlength("0.00", font=self.font) + 6
            x0 = left + self.margin + int(math.ceil(label_w))
            x1 = left + width - self.margin - int(math.ceil(value_w))
            room = height - self.margin - top
            row = max(6, min(self.line + 4, int(room // len(self.names))))
            bar_h = max(4, row - 5)
            for i in range(len(self.names)):
                y0 = int(top + i * row)
                bars.append((x0, y0, x1, y0 + bar_h))
        self.layout = PanelLayout(left, width, height, self.font_size, tuple(bars), self.names)

    def draw(self, lines: list[tuple[str, tuple]], weights=None) -> Image.Image:
        layout = self.layout
        img = Image.new("RGB", (layout.width, layout.height), PANEL_BACKGROUND)
        draw = ImageDraw.Draw(img)
        y = self.margin
        room = layout.width - 2 * self.margin
        for text, colour in lines[: self.text_lines]:
            draw.text((self.margin, y), _fit(draw, text, self.font, room), fill=colour, font=self.font)
            y += self.line
        if self.names:
            heading_y = layout.bars[0][1] - self.line
            draw.text((self.margin, heading_y), "skill weights", fill=TEXT_COLOUR, font=self.font)
            top = None if weights is None else int(np.argmax(weights))
            for i, (name, (x0, y0, x1, y1)) in enumerate(zip(self.names, layout.bars)):
                x0, x1 = x0 - layout.left, x1 - layout.left
                colour = SKILL_COLOURS[i % len(SKILL_COLOURS)]
                ty = y0 + (y1 - y0) / 2
                draw.text((self.margin, ty), name, fill=colour if i == top else TEXT_COLOUR, font=self.font,
                          anchor="lm")
                draw.rectangle((x0, y0, x1 - 1, y1 - 1), fill=TRACK_COLOUR)
                if weights is not None:
                    w = float(np.clip(weights[i], 0.0, 1.0))
                    fill = int(round(w * (x1 - x0)))
                    if fill > 0:
                        draw.rectangle((x0, y0, x0 + fill - 1, y1 - 1), fill=colour)
                    draw.text((x1 + 4, ty), f"{w:.2f}", fill=TEXT_COLOUR, font=self.font, anchor="lm")
        elif self.note:
            draw.text((self.margin, y + self.line // 2), _fit(draw, self.note, self.font, room), fill=(90, 90, 90),
                      font=self.font)
        return img


def _fit(draw, text: str, font, room: float) -> str:
    """``text``, cut short with an ellipsis to fit ``room`` pixels."""
    if draw.textlength(text, font=font) <= room:
        return text
    while text and draw.textlength(text + "…", font=font) > room:
        text = text[:-1]
    return text + "…"


# ---- the video ------------------------------------------------------------------------------------
class Video(NamedTuple):
    path: pathlib.Path
    recording: Recording
    frames: list  # (episode, state) of each frame
    delays_ms: list  # how long each frame shows
    panel: PanelLayout
    scene_size: tuple  # (width, height) of the scene's picture, left of the panel


def render_video(run, out, episodes: int = 1, trial: int = 0, width: int = DEFAULT_WIDTH,
                 height: int = DEFAULT_HEIGHT, fps: float = DEFAULT_FPS, max_frames: int = MAX_FRAMES,
                 seed: int = 0, recording: Recording | None = None) -> Video:
    """Renders ``episodes`` deterministic episodes of a restored run's trial ``trial`` to
    ``out`` (an animated .gif, or .webp where Pillow has WebP)."""
    out = pathlib.Path(out)
    _check_format(out)
    if width < MIN_SIZE[0] or height < MIN_SIZE[1]:
        raise ValueError(f"the frame must be at least {MIN_SIZE[0]} x {MIN_SIZE[1]} pixels (the panel takes "
                         f"{panel_width(width)} of the width), got {width} x {height}")
    rec = recording if recording is not None else record(run, episodes, trial, seed)
    env = trial_scene(run, trial)
    pw = panel_width(width)
    scene_w = width - pw
    names = None
    note = "flat policy: no skills"
    if run.skill_set is not None:
        names = run.skill_set.names if rec.weights is not None else None
        note = f"{run.config.composite.architecture}: no skill weights"
    panel = Panel(scene_w, pw, height, names, note)
    frames, _, delay = frame_plan(rec.lengths, rec.dt, fps, max_frames)
    delays = [delay + (END_HOLD_MS if t == rec.lengths[e] else 0) for e, t in frames]
    images = []
    with SceneRenderer(env, scene_w, height) as scene:
        trails = {e: scene.trail_points(rec.qpos[e, : rec.lengths[e] + 1]) for e in range(len(rec.lengths))}
        for e, t in frames:
            goal = None if rec.goal is None else rec.goal[e]
            trail = None if trails[e] is None else trails[e][: t + 1]
            picture = scene.render(rec.qpos[e, t], rec.qvel[e, t], goal, trail)
            step = min(t, max(int(rec.lengths[e]) - 1, 0))
            weights = None if rec.weights is None or rec.lengths[e] == 0 else rec.weights[e, step]
            frame = Image.new("RGB", (width, height), PANEL_BACKGROUND)
            frame.paste(Image.fromarray(picture), (0, 0))
            frame.paste(panel.draw(_panel_lines(run, rec, trial, e, t), weights), (scene_w, 0))
            images.append(_encode(frame, out))  # a GIF's frames are kept at a byte a pixel
    _save_animation(images, delays, out)
    return Video(out, rec, frames, delays, panel.layout, (scene_w, height))


def _panel_lines(run, rec: Recording, trial: int, e: int, t: int) -> list:
    n = int(rec.lengths[e])
    ret = float(rec.reward[e, :t].sum())
    lines = [(run.config.env, TEXT_COLOUR),
             (f"{run.config.policy} · {run.labels[trial]} · epoch {run.epoch}", TEXT_COLOUR),
             (f"episode {e + 1}/{len(rec.lengths)}", TEXT_COLOUR),
             (f"step {t}/{n} · {t * rec.dt:.2f} s", TEXT_COLOUR),
             (f"reward {float(rec.reward[e, t - 1]):+.3f}" if t > 0 else "reward -", TEXT_COLOUR),
             (f"return {ret:+.2f}", TEXT_COLOUR)]
    metric = []
    if "distance" in rec.metrics:
        metric.append(f"distance {float(rec.metrics['distance'][e, t]):.2f}")
    if "success" in rec.metrics and float(rec.metrics["success"][e, t]) > 0:
        metric.append("goal reached")
    if metric:
        lines.append((" · ".join(metric), (20, 130, 40) if "goal reached" in metric else TEXT_COLOUR))
    return lines


def _check_format(out: pathlib.Path) -> None:
    suffix = out.suffix.lower()
    if suffix == ".gif":
        return
    if suffix == ".webp":
        from PIL import features

        if features.check("webp"):
            return
        raise ValueError(f"{out}: this Pillow has no WebP support; write a .gif")
    raise ValueError(f"{out}: videos are written as animated .gif (or .webp); no MP4 encoder is used")


def _encode(frame: Image.Image, out: pathlib.Path) -> Image.Image:
    """A GIF's frame in 256 colours of its own (the pictures' colours are flat: no dithering)."""
    if out.suffix.lower() == ".webp":
        return frame
    return frame.quantize(256, method=Image.Quantize.FASTOCTREE, dither=Image.Dither.NONE)


def _save_animation(images: list, delays: list, out: pathlib.Path) -> None:
    """Writes the frames to ``out`` in one rename, so a kill leaves no half-written video."""
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = out.with_name(out.name + ".tmp")
    if out.suffix.lower() == ".webp":
        images[0].save(tmp, format="WEBP", save_all=True, append_images=images[1:], duration=delays, loop=0,
                       quality=80)
    else:
        images[0].save(tmp, format="GIF", save_all=True, append_images=images[1:], duration=delays, loop=0,
                       disposal=1)
    os.replace(tmp, out)


def make_video(run_dir, out=None, episodes: int = 1, trial: int = 0, width: int = DEFAULT_WIDTH,
               height: int = DEFAULT_HEIGHT, fps: float = DEFAULT_FPS, max_frames: int = MAX_FRAMES,
               seed: int = 0, log=print) -> Video:
    """``write_video``, returning what was drawn: the recording, the frames and the panel's layout."""
    run_dir = pathlib.Path(run_dir)
    out = run_dir / "video.gif" if out is None else pathlib.Path(out)
    _check_format(out)
    check_rendering()  # before restoring and compiling anything
    from composer.runner import load_run

    run = load_run(run_dir, log)
    return render_video(run, out, episodes, trial, width, height, fps, max_frames, seed)


def write_video(run_dir, out=None, episodes: int = 1, trial: int = 0, width: int = DEFAULT_WIDTH,
                height: int = DEFAULT_HEIGHT, fps: float = DEFAULT_FPS, max_frames: int = MAX_FRAMES,
                seed: int = 0, log=print) -> pathlib.Path:
    """Writes ``episodes`` deterministic evaluation episodes of trial ``trial`` of the run in
    ``run_dir`` to ``out`` (default ``run_dir/video.gif``); returns its path. Only reads the
    run folder otherwise. ``width`` x ``height`` is the whole frame, the panel on the right
    included; ``seed`` draws the episodes' starts and goals."""
    return make_video(run_dir, out, episodes, trial, width, height, fps, max_frames, seed, log).path


# ---- command line -----------------------------------------------------------------------------------
def add_arguments(parser) -> None:
    """``composer video RUN [--out FILE] [--episodes N] [--trial I] [--width W] [--height H]``."""
    parser.add_argument("run", help="a run folder (with config.json and checkpoints)")
    parser.add_argument("--out", help="where to write the animation (default: RUN/video.gif; .gif or .webp)")
    parser.add_argument("--episodes", type=int, default=1, help="deterministic evaluation episodes, one after another")
    parser.add_argument("--trial", type=int, default=0, help="which trial (seed) of the run, from 0")
    parser.add_argument("--width", type=int, default=DEFAULT_WIDTH, help="frame width in pixels, panel included")
    parser.add_argument("--height", type=int, default=DEFAULT_HEIGHT, help="frame height in pixels")
    parser.add_argument("--fps", type=float, default=DEFAULT_FPS, help="at most this many frames per simulated second")
    parser.add_argument("--seed", type=int, default=0, help="seed of the episodes' starts and goals")


def command(args) -> int:
    """Writes the video and prints its path; no GL (exit 1) or a bad value (exit 2) is one
    line on stderr. A missing run folder or checkpoint raises, for the command line to report."""
    try:
        path = write_video(args.run, args.out, episodes=args.episodes, trial=args.trial, width=args.width,
                           height=args.height, fps=args.fps, seed=args.seed)
    except RenderingUnavailable as err:
        print(f"error: {err}", file=sys.stderr)
        return 1
    except ValueError as err:  # a trial out of range, an unknown format, a bad config
        print(f"error: {err}", file=sys.stderr)
        return 2
    print(path)
    return 0
