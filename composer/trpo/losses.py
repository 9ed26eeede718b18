"""TRPO's pieces as small pure functions (Schulman et al. 2015, "Trust Region Policy
Optimization"; advantages by GAE, Schulman et al. 2016).

- ``surrogate``: the importance-sampled surrogate objective L(theta) of the paper's section 5
- ``fisher_vector_product``: v -> (H + damping I) v, H the Hessian of the mean KL at the
  old parameters (the Fisher information matrix there, paper Appendix C)
- ``conjugate_gradient``: approximately solves A x = b from matrix-vector products only
- ``natural_step``: the full step sqrt(2 delta / s^T A s) s with s = A^-1 g (Appendix C)
- ``line_search``: backtracking along that step until the surrogate improves and the mean
  KL stays within the bound, else the old parameters

Advantages (``gae``) are ``composer.onpolicy``'s and the diagonal Gaussians' densities, KL
and entropy ``composer.distributions``', shared with PPO. Everything here takes and returns
arrays (flat parameter vectors where it matters), so each piece can be tested alone and
jitted or vmapped by the caller.
"""

from __future__ import annotations

from typing import Callable, NamedTuple

import jax
import jax.numpy as jnp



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
