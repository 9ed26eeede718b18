"""Proximal Policy Optimization (Schulman et al. 2017), on-policy, beside TRPO.

Each iteration collects a batch with the current stochastic policy from vectorised,
auto-resetting envs, estimates advantages by GAE, and takes several epochs of minibatch
Adam steps on the clipped surrogate L^CLIP with a value loss and an entropy bonus.
``make_train(env, PPOConfig(...))`` gives pure ``init``/``iteration``/``evaluate``/``train``
functions to jit and vmap over seeds, so a table's ten seeds train in one program;
evaluation is ``composer.training.make_evaluation``'s, as for every learner. The rollout,
networks and normaliser are ``composer.onpolicy``'s, shared with TRPO.
"""

from composer.ppo.learner import PPOConfig, PPOState, PPOTrainer, check, make_train

__all__ = ["PPOConfig", "make_train", "check", "PPOState", "PPOTrainer"]
