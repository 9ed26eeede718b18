"""Scene names: the only place that maps a name to a scene class.

Each composition task belongs to a skill family: the free-space tasks its skills were
trained on. All ant tasks share the ant's four skills; the ``*_low_torque`` variants use
HIRO's 30-unit ant and its own skills. The point-mass maze (a cheap stand-in for HIRO's ant
maze) uses the point mass's skills.

``make(name)`` is the task as it trains; ``make_evaluation(name)`` as it is evaluated, which
differs for HIRO's scenes only: they train on random goals and are evaluated at one fixed far
goal. Names users type for HIRO's scenes (``antmaze``, ...) are aliases of the canonical ones.
"""

from __future__ import annotations

import functools
import inspect
from typing import Callable

from envs_mjx import ant, cheetah, pusher
from envs_mjx.base import MjxScene
from envs_mjx.pointmass import DIAGONAL_GOALS, PointMassMaze, PointMassMove, PointMassMultiGoal

_ANT_TASKS = {
    "ant_random_goal": ant.AntRandomGoal,
    "ant_cross_maze": ant.AntCrossMaze,
    "ant_maze": ant.AntMaze,
    "ant_push": ant.AntPush,
    "ant_fall": ant.AntFall,
}

# HIRO's scenes: they take goals='train' or 'test'.
_HIRO_TASKS = ("ant_maze", "ant_push", "ant_fall")

TASKS: dict[str, Callable[[], MjxScene]] = {
    "pointmass": PointMassMultiGoal,
    "pointmass_maze": PointMassMaze,
    "halfcheetah_hurdle": cheetah.CheetahHurdle,
    "pusher": pusher.Pusher,
}
# The tasks whose evaluation differs from their training; every other task is evaluated as it trains.
EVALUATION_TASKS: dict[str, Callable[[], MjxScene]] = {
    "pointmass_maze": functools.partial(PointMassMaze, goals="test"),
}
SKILL_FAMILY: dict[str, str] = {"pointmass": "pointmass", "pointmass_maze": "pointmass",
                                "halfcheetah_hurdle": "halfcheetah", "pusher": "pusher"}
for _name, _cls in _ANT_TASKS.items():
    for _suffix, _torque in (("", "standard"), ("_low_torque", "low_torque")):
        TASKS[_name + _suffix] = functools.partial(_cls, torque=ant.TORQUES[_torque])
        if _name in _HIRO_TASKS:
            EVALUATION_TASKS[_name + _suffix] = functools.partial(_cls, torque=ant.TORQUES[_torque], goals="test")
    SKILL_FAMILY[_name], SKILL_FAMILY[f"{_name}_low_torque"] = "ant", "ant_low_torque"

# Names users type, for the canonical names they mean: HIRO's names for its scenes, in lower
# case, are the scenes with the paper's 150-torque ant.
ALIASES: dict[str, str] = {"antmaze": "ant_maze", "antpush": "ant_push", "antfall": "ant_fall"}

SKILL_TASKS: dict[str, dict[str, Callable[[], MjxScene]]] = {
    "pointmass": {d: functools.partial(PointMassMove, d) for d in ("up", "down", "left", "right")},
    "ant": {d: functools.partial(ant.AntMove, d, torque=ant.TORQUES["standard"]) for d in ant.DIRECTIONS},
    "ant_low_torque": {d: functools.partial(ant.AntMove, d, torque=ant.TORQUES["low_torque"])
                       for d in ant.DIRECTIONS},
    "halfcheetah": {k: functools.partial(cheetah.CheetahSkill, k) for k in cheetah.CheetahSkill.WEIGHTS},
    "pusher": {d: functools.partial(pusher.PusherPush, d) for d in ("down", "left")},
}


class UnknownSceneError(ValueError):
    pass


def canonical(name: str) -> str:
    """The canonical name of a scene called ``name`` (``name`` itself unless it is an alias)."""
    return ALIASES.get(name, name)


def _task(name: str) -> str:
    """The canonical name of the task ``name``; UnknownSceneError, naming the known ones, if none."""
    if canonical(name) not in TASKS:
        aliases = ", ".join(f"{a} = {c}" for a, c in sorted(ALIASES.items()))
        raise UnknownSceneError(f"unknown scene {name!r}; known scenes: {', '.join(known_scenes())} "
                                f"(aliases: {aliases})")
    return canonical(name)


def scene_params(name: str) -> list[str]:
    """The parameters the task ``name`` takes (keywords of ``make``), e.g. Random Goal's
    ``distance_reward``; its torque and goals are fixed by its name."""
    factory = TASKS[_task(name)]
    fixed = set(factory.keywords) if isinstance(factory, functools.partial) else set()
    return [p for p in inspect.signature(factory).parameters if p not in fixed | {"torque", "goals"}]


def _construct(factory, name: str, params: dict) -> MjxScene:
    accepted = scene_params(name)
    unknown = sorted(set(params) - set(accepted))
    if unknown:
        takes = ", ".join(accepted) or "none"
        raise UnknownSceneError(f"scene {name!r} takes no parameter {', '.join(unknown)}; its parameters: {takes}")
    try:
        return factory(**params)
    except ValueError as err:  # a value the scene refuses, named by the scene
        raise UnknownSceneError(f"scene {name!r}: {err}") from None


def make(name: str, **params) -> MjxScene:
    """The composition task called ``name``, as it trains, with ``params`` (``scene_params``)."""
    return _construct(TASKS[_task(name)], name, params)


def make_evaluation(name: str, **params) -> MjxScene:
    """The composition task called ``name`` as it is evaluated: HIRO's scenes at their test goal."""
    name = _task(name)
    return _construct(EVALUATION_TASKS.get(name, TASKS[name]), name, params)


# The tasks whose goal is one of a fixed set (the scene's ``goals``), for reports that name them
# without building the scene's model.
FIXED_GOALS: dict[str, tuple] = {"pointmass": DIAGONAL_GOALS, "ant_cross_maze": ant.CROSS_MAZE_GOALS,
                                 "ant_cross_maze_low_torque": ant.CROSS_MAZE_GOALS}


def fixed_goals(name: str) -> tuple | None:
    """The task's fixed set of goals, one tuple each, where it has one; else None."""
    return FIXED_GOALS.get(_task(name))


def evaluated_as_trained(name: str) -> bool:
    """Whether the task ``name`` is evaluated as it trains (``make_evaluation`` is ``make``)."""
    return _task(name) not in EVALUATION_TASKS


def skill_family(name: str) -> str:
    """The skill family (a key of SKILL_TASKS) whose skills the task ``name`` composes."""
    if name in SKILL_TASKS:
        return name
    return SKILL_FAMILY[_task(name)]


def make_skill_task(scene: str, skill: str) -> MjxScene:
    tasks = SKILL_TASKS[skill_family(scene)]
    if skill not in tasks:
        raise UnknownSceneError(f"scene {scene!r} has no skill {skill!r}; its skills: {', '.join(tasks)}")
    return tasks[skill]()


def skill_names(scene: str) -> list[str]:
    return list(SKILL_TASKS[skill_family(scene)])


def known_scenes() -> list[str]:
    """The canonical task names (no aliases)."""
    return sorted(TASKS)


def known_skill_families() -> list[str]:
    return sorted(SKILL_TASKS)
