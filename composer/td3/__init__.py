"""TD3: ``networks`` (twin critics), ``losses`` (pure loss functions), ``learner``."""

from composer.td3.learner import TD3State, make_learner, noisy_action

__all__ = ["TD3State", "make_learner", "noisy_action"]
