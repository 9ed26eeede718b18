"""Trust Region Policy Optimization (Schulman et al. 2015), on-policy, beside the replay learners.

Each iteration collects a batch with the current stochastic policy from vectorised,
auto-resetting envs, estimates advantages, and takes one natural-gradient step of the
policy: the gradient g of the importance-sampled surrogate, the direction s ~ F^-1 g by
conjugate gradient on Fisher-vector products (Hessian-vector products of the mean KL, so F
is never formed), the step sqrt(2 delta / s^T F s) s that the quadratic model of the KL
allows, and a backtracking line search that accepts a step only if the surrogate improves
and the measured mean KL(pi_old || pi_new) <= delta, else keeps the old policy. A value
network is then fitted to the returns. ``make_train(env, TRPOConfig(...))`` gives pure
``init``/``iteration``/``evaluate``/``train`` functions to jit and vmap over seeds;
evaluation is ``composer.training.make_evaluation``'s, as for SAC, TD3 and HIRO.

Where this differs from the paper's single-path TRPO:

- the policy is a diagonal Gaussian (MLP mean, state-independent log-std) whose sample is
  clipped to the action range [-1, 1] when sent to the env, while the densities, the KL and
  the surrogate are those of the unclipped sample; the deterministic (evaluation) action is
  clip(mean);
- advantages are GAE(gamma, lambda) estimates (Schulman et al. 2016) from a learned value
  function, normalised over the batch, instead of Monte-Carlo returns with a baseline; a
  time-limit truncation bootstraps from V of the state it reached, a terminal does not;
- the value function is fitted by Adam on minibatches (the paper does not prescribe one);
- the Fisher matrix is damped (F + cg_damping I), and observations are normalised by
  running statistics kept in the state (both common practice);
- rollouts are fixed-length segments of many parallel envs that run through episode ends,
  not whole episodes, and evaluation runs deterministic episodes.
"""

from composer.trpo.learner import TRPOConfig, TRPOState, TRPOTrainer, check, make_train

__all__ = ["TRPOConfig", "make_train", "check", "TRPOState", "TRPOTrainer"]
