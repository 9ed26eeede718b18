"""TRPO's pieces as small pure functions (Schulman et al. 2015, "Trust Region Policy
Optimization"; advantages by GAE, Schulman et al. 2016).

- ``gae``: generalized advantage estimates and the value targets, time-major
- ``gaussian_log_prob``, ``gaussian_kl``, ``gaussian_entropy``: diagonal Gaussians
- ``surrogate``: the importance-sampled surrogate objective L(theta) of the paper's section 5
- ``fisher_vector_product``: v -> (H + damping I) v, H the Hessian of the mean KL at the
  old parameters (the Fisher information matrix there, paper Appendix C)
- ``conjugate_gradient``: approximately solves A x = b from matrix-vector products only
- ``natural_step``: the full step sqrt(2 delta / s^T A s) s with s = A^-1 g (Appendix C)
- ``line_search``: backtracking along that step until the surrogate improves and the mean
  KL stays within the bound, else the old parameters

Everything here takes and returns arrays (flat parameter vectors where it matters), so
each piece can be tested alone and jitted or vmapped by the caller.
"""

from __future__ import annotations

import math
from typing import Callable, NamedTuple

import jax
import jax.numpy as jnp

from composer.distributions import gaussian_log_prob as _per_dim_log_prob

_HALF_LOG_2PI_E = 0.5 * math.log(2.0 * math.pi * math.e)


# ---- advantages ------------------------------------------------------------------------------


def gae(rewards, values, next_values, terminals, dones, discount: float, lam: float):
    """Generalized advantage estimates and value targets over a time-major rollout.

    All arrays have shape (T, ...): ``rewards[t]`` the reward of step t, ``values[t]`` =
    V(s_t), ``next_values[t]`` = V(s'_t) of the observation that step t *reached* (before
    any auto-reset), ``terminals[t]`` = 1 where step t ended its episode in a true terminal
    state, ``dones[t]`` = 1 where step t ended its episode for any reason (terminal or time
    limit). So

        delta_t = r_t + discount * (1 - terminal_t) * V(s'_t) - V(s_t)
        A_t     = delta_t + discount * lam * (1 - done_t) * A_{t+1},   A_T = 0

    A time-limit truncation (done, not terminal) still bootstraps from V(s'_t), since the
    state it reached has a future the limit only cut off; a terminal does not. Either way
    the recursion stops at the episode's end: A_{t+1} belongs to the next episode. The last
    step of the rollout bootstraps through delta_{T-1} from V(s'_{T-1}).

    Returns ``(advantages, returns)`` with ``returns = advantages + values`` (the
    TD(lambda) targets the value function regresses to).
    """
    not_terminal = 1.0 - terminals
    not_done = 1.0 - dones
    deltas = rewards + discount * not_terminal * next_values - values

    def back(next_advantage, step):
        delta, go_on = step
        advantage = delta + discount * lam * go_on * next_advantage
        return advantage, advantage

    _, advantages = jax.lax.scan(back, jnp.zeros_like(deltas[0]), (deltas, not_done), reverse=True)
    return advantages, advantages + values


def normalize_advantages(advantages, eps: float = 1e-8):
    """Zero mean and unit standard deviation over the whole batch (common practice: it makes
    the surrogate's scale, and so the natural gradient's, independent of the reward's)."""
    return (advantages - jnp.mean(advantages)) / (jnp.std(advantages) + eps)


# ---- diagonal Gaussians ------------------------------------------------------------------------


def gaussian_log_prob(u, mean, log_std):
    """log N(u; mean, exp(log_std)^2), summed over the last (action) axis."""
    return jnp.sum(_per_dim_log_prob(u, mean, log_std), axis=-1)


def gaussian_kl(mean_p, log_std_p, mean_q, log_std_q):
    """KL(p || q) of diagonal Gaussians, summed over the last axis:
    sum_i log(s_q / s_p) + (s_p^2 + (m_p - m_q)^2) / (2 s_q^2) - 1/2."""
    var_p = jnp.exp(2.0 * log_std_p)
    var_q = jnp.exp(2.0 * log_std_q)
    per_dim = log_std_q - log_std_p + (var_p + (mean_p - mean_q) ** 2) / (2.0 * var_q) - 0.5
    return jnp.sum(per_dim, axis=-1)


def gaussian_entropy(log_std):
    """Differential entropy of a diagonal Gaussian, summed over the last axis."""
    return jnp.sum(log_std + _HALF_LOG_2PI_E, axis=-1)


# ---- the surrogate ----------------------------------------------------------------------------


def surrogate(log_prob, old_log_prob, advantages):
    """L(theta) = mean over samples of pi_theta(a|s) / pi_old(a|s) * A(s, a), the paper's
    sample estimate (section 5) of the local approximation to the policy's performance (single
    path: the sampling distribution q is pi_old). Maximised, not minimised."""
    return jnp.mean(jnp.exp(log_prob - old_log_prob) * advantages)


# ---- natural gradient --------------------------------------------------------------------------


def fisher_vector_product(mean_kl: Callable, params, damping: float) -> Callable:
    """``v -> (H + damping I) v`` with H the Hessian of ``mean_kl`` at ``params`` (flat).

    ``mean_kl(theta)`` is the mean KL(pi_old || pi_theta) over the batch's states with the
    old distributions held fixed; its Hessian at theta_old is the Fisher information matrix
    (its gradient there is zero), so H v is the Fisher-vector product of the paper's
    Appendix C, computed without forming H: the directional derivative of grad(mean_kl)
    along v (forward over reverse). ``damping`` (Tikhonov) keeps the conjugate gradient
    well-conditioned where the batch pins some directions weakly.
    """
    grad_kl = jax.grad(mean_kl)

    def product(v):
        return jax.jvp(grad_kl, (params,), (v,))[1] + damping * v

    return product


class CGResult(NamedTuple):
    x: jax.Array
    ax: jax.Array  # A x, accumulated from the products the iterations made (no extra product)
    residual: jax.Array  # squared norm of b - A x by the recursion, at exit
    iterations: jax.Array


def conjugate_gradient(matvec: Callable, b, iterations: int, residual_tol: float = 1e-10) -> CGResult:
    """Approximately solves ``A x = b`` for symmetric positive-definite A known only through
    ``matvec(v) = A v`` (Hestenes and Stiefel's method), from x = 0, for at most
    ``iterations`` steps; stops early once |r|^2 < ``residual_tol``. In exact arithmetic
    n steps solve an n-dimensional system; TRPO takes ~10 (paper Appendix C)."""

    def cond(carry):
        i, _, _, _, _, rr = carry
        return (i < iterations) & (rr >= residual_tol)

    def body(carry):
        i, x, ax, r, p, rr = carry
        ap = matvec(p)
        pap = jnp.vdot(p, ap)
        # (guards: a zero direction, e.g. b = 0, gives a zero step rather than 0/0)
        alpha = jnp.where(pap > 0, rr / jnp.where(pap > 0, pap, 1.0), 0.0)
        x = x + alpha * p
        ax = ax + alpha * ap
        r = r - alpha * ap
        rr_new = jnp.vdot(r, r)
        beta = jnp.where(rr > 0, rr_new / jnp.where(rr > 0, rr, 1.0), 0.0)
        return i + 1, x, ax, r, r + beta * p, rr_new

    zeros = jnp.zeros_like(b)
    start = (jnp.zeros((), jnp.int32), zeros, zeros, b, b, jnp.vdot(b, b))
    i, x, ax, _, _, rr = jax.lax.while_loop(cond, body, start)
    return CGResult(x, ax, rr, i)


class NaturalStep(NamedTuple):
    full_step: jax.Array  # beta * s
    expected_improvement: jax.Array  # g^T full_step: the linear model's gain of the surrogate
    quadratic_kl: jax.Array  # 0.5 * full_step^T A full_step, = max_kl where A s = g holds


def natural_step(gradient, direction, direction_product, max_kl: float) -> NaturalStep:
    """The largest step along ``direction`` s (~ A^-1 g) that the quadratic model of the KL,
    0.5 x^T A x, allows: beta = sqrt(2 max_kl / s^T A s) (paper Appendix C).
    ``direction_product`` is A s (``CGResult.ax``). A zero or non-positive curvature (a
    zero gradient) gives a zero step."""
    sas = jnp.vdot(direction, direction_product)
    beta = jnp.where(sas > 0, jnp.sqrt(2.0 * max_kl / jnp.where(sas > 0, sas, 1.0)), 0.0)
    full_step = beta * direction
    return NaturalStep(full_step, jnp.vdot(gradient, full_step), 0.5 * beta**2 * sas)


class LineSearchResult(NamedTuple):
    params: jax.Array  # the accepted parameters, or the old ones
    accepted: jax.Array  # bool
    improvement: jax.Array  # surrogate(params) - surrogate(old params); 0 when not accepted
    kl: jax.Array  # mean KL at params; 0 when not accepted
    fraction: jax.Array  # of the full step taken; 0 when not accepted
    tries: jax.Array  # candidates evaluated


def line_search(evaluate: Callable, params, full_step, max_kl: float, steps: int, shrink: float,
                base=None) -> LineSearchResult:
    """Backtracking line search along ``full_step`` from ``params`` (flat arrays).

    ``evaluate(theta) -> (surrogate, mean_kl)``. Tries theta = params + shrink^k full_step
    for k = 0 .. steps-1 and takes the first that improves the surrogate (strictly) and
    keeps the mean KL <= ``max_kl``, both finite; if none does, returns ``params`` itself,
    so the policy never moves to where the constraint or the objective says it should not
    (paper Appendix C: the quadratic model can be wrong, the line search checks the real
    KL and objective). ``base``: the surrogate at ``params`` if the caller has it already
    (from ``jax.value_and_grad``), else it is evaluated here."""
    if base is None:
        base, _ = evaluate(params)

    def cond(carry):
        k, accepted = carry[0], carry[1]
        return (k < steps) & (~accepted)

    def body(carry):
        k, _, _, _, _ = carry
        fraction = jnp.asarray(shrink, full_step.dtype) ** k
        value, kl = evaluate(params + fraction * full_step)
        improvement = value - base
        ok = (improvement > 0) & (kl <= max_kl) & jnp.isfinite(value) & jnp.isfinite(kl)
        return k + 1, ok, improvement, kl, fraction

    zero = jnp.zeros((), full_step.dtype)
    start = (jnp.zeros((), jnp.int32), jnp.zeros((), bool), zero, zero, zero)
    tries, accepted, improvement, kl, fraction = jax.lax.while_loop(cond, body, start)
    keep = lambda x: jnp.where(accepted, x, zero)  # noqa: E731
    new_params = jnp.where(accepted, params + fraction * full_step, params)
    return LineSearchResult(new_params, accepted, keep(improvement), keep(kl), keep(fraction), tries)
