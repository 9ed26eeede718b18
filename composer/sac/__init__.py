"""Soft actor-critic: ``networks`` (critics), ``losses`` (pure loss functions), ``learner``."""

from composer.sac.learner import SACState, make_learner, target_entropy

__all__ = ["SACState", "make_learner", "target_entropy"]
