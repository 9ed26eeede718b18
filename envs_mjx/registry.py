"""Scene names: the only place that maps a name to a scene class.

Each composition task belongs to a skill family: the free-space tasks its skills were
trained on. All ant tasks share the ant's four skills; the ``*_low_torque`` variants use
HIRO's 30-unit ant and its own skills.
"""

from __future__ import annotations

import functools
from typing import Callable

from envs_mjx import ant, cheetah, pusher
from envs_mjx.base import MjxScene
from envs_mjx.pointmass import PointMassMove, PointMassMultiGoal

_ANT_TASKS = {
    "ant_random_goal": ant.AntRandomGoal,
    "ant_cross_maze": ant.AntCrossMaze,
    "ant_maze": ant.AntMaze,
    "ant_push": ant.AntPush,
    "ant_fall": ant.AntFall,
}

TASKS: dict[str, Callable[[], MjxScene]] = {
    "pointmass": PointMassMultiGoal,
    "halfcheetah_hurdle": cheetah.CheetahHurdle,
    "pusher": pusher.Pusher,
}
SKILL_FAMILY: dict[str, str] = {"pointmass": "pointmass", "halfcheetah_hurdle": "halfcheetah", "pusher": "pusher"}
for _name, _cls in _ANT_TASKS.items():
    TASKS[_name] = functools.partial(_cls, torque=ant.TORQUES["standard"])
    TASKS[f"{_name}_low_torque"] = functools.partial(_cls, torque=ant.TORQUES["low_torque"])
    SKILL_FAMILY[_name], SKILL_FAMILY[f"{_name}_low_torque"] = "ant", "ant_low_torque"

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


def _check(name: str, known, what: str = "scene") -> None:
    if name not in known:
        raise UnknownSceneError(f"unknown {what} {name!r}; known {what}s: {', '.join(sorted(known))}")


def make(name: str) -> MjxScene:
    """The composition task called ``name``."""
    _check(name, TASKS)
    return TASKS[name]()


def skill_family(name: str) -> str:
    """The skill family (a key of SKILL_TASKS) whose skills the task ``name`` composes."""
    if name in SKILL_TASKS:
        return name
    _check(name, TASKS)
    return SKILL_FAMILY[name]


def make_skill_task(scene: str, skill: str) -> MjxScene:
    tasks = SKILL_TASKS[skill_family(scene)]
    if skill not in tasks:
        raise UnknownSceneError(f"scene {scene!r} has no skill {skill!r}; its skills: {', '.join(tasks)}")
    return tasks[skill]()


def skill_names(scene: str) -> list[str]:
    return list(SKILL_TASKS[skill_family(scene)])


def known_scenes() -> list[str]:
    return sorted(TASKS)


def known_skill_families() -> list[str]:
    return sorted(SKILL_TASKS)
