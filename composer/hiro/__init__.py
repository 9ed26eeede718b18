"""HIRO (Nachum et al. 2018): ``goals`` (goal transition, intrinsic reward, off-policy
correction as pure functions), ``learner`` (two TD3 levels in the shared loop)."""

from composer.hiro.learner import GoalMemory, HIROParts, HIROState, make_learner, make_parts, steps_per_goal

__all__ = ["GoalMemory", "HIROParts", "HIROState", "make_learner", "make_parts", "steps_per_goal"]
