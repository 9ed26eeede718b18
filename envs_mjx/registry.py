"""Scene names: the only place that maps a name to a scene class."""

from __future__ import annotations

from typing import Callable

from envs_mjx.base import MjxScene
from envs_mjx.pointmass import PointMassMove, PointMassMultiGoal

# Each composition task names the skill tasks its skills were trained on, in order.
TASKS: dict[str, Callable[[], MjxScene]] = {
    "pointmass": PointMassMultiGoal,
}
SKILL_TASKS: dict[str, dict[str, Callable[[], MjxScene]]] = {
    "pointmass": {d: (lambda d=d: PointMassMove(d)) for d in ("up", "down", "left", "right")},
}


class UnknownSceneError(ValueError):
    pass


def _check(name: str, known) -> None:
    if name not in known:
        raise UnknownSceneError(f"unknown scene {name!r}; known scenes: {', '.join(sorted(known))}")


def make(name: str) -> MjxScene:
    """The composition task called ``name``."""
    _check(name, TASKS)
    return TASKS[name]()


def make_skill_task(scene: str, skill: str) -> MjxScene:
    _check(scene, SKILL_TASKS)
    tasks = SKILL_TASKS[scene]
    if skill not in tasks:
        raise UnknownSceneError(f"scene {scene!r} has no skill {skill!r}; its skills: {', '.join(tasks)}")
    return tasks[skill]()


def skill_names(scene: str) -> list[str]:
    _check(scene, SKILL_TASKS)
    return list(SKILL_TASKS[scene])


def known_scenes() -> list[str]:
    return sorted(TASKS)
