"""
One trust-region routine for the policy (TRPO, paper §6.1) and the value function (paper §5, Eq. 26).

Both steps solve the same problem with a different model and a different constraint:

    maximise    f(x)          (the surrogate objective, or minus the value regression loss)
    subject to  c(x) <= eps   (mean KL(pi_old || pi), or mean (V - V_old)^2 / (2 sigma^2))

A quadratic model of the constraint at the current point, c(x0 + s) ~ 1/2 s^T H s, turns it into
``H s = g`` (g = grad f), solved by conjugate gradient from s = 0 with products ``H v`` only. The step
is scaled so that 1/2 s^T H s = eps, then a backtracking line search accepts the first point that
improves f *and* keeps c <= eps. Anything else (a non-positive curvature, a non-finite value, a search
that finds nothing) restores the parameters bit for bit and says why.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import torch as th
from torch import nn

__all__ = [
    "CGResult",
    "TrustRegionResult",
    "conjugate_gradient",
    "fisher_vector_product_fn",
    "flat_grad",
    "gauss_newton_product_fn",
    "trust_region_step",
]


@dataclass
class CGResult:
    """
    Outcome of :func:`conjugate_gradient`.

    :param x: the approximate solution of ``A x = b``
    :param residual_norm: ``||b - A x||`` at return
    :param iterations: number of products ``A p`` taken
    :param positive_curvature: False if a direction with ``p^T A p <= 0`` (or a non-finite one) was met
    """

    x: th.Tensor
    residual_norm: float
    iterations: int
    positive_curvature: bool


def conjugate_gradient(
    matvec: Callable[[th.Tensor], th.Tensor],
    b: th.Tensor,
    max_iter: int = 10,
    residual_tol: float = 1e-10,
) -> CGResult:
    """
    Solve ``A x = b`` for a symmetric positive-definite ``A`` known only through ``matvec``
    (Nocedal & Wright, Algorithm 5.2), starting from ``x0 = 0`` so that the first iterate is the
    steepest-ascent direction and no random number is drawn.

    Stops after ``max_iter`` products, when ``||r||^2 < residual_tol``, or at the first direction of
    non-positive curvature, which is reported (``positive_curvature=False``) instead of being used.

    :param matvec: ``v -> A v``
    :param b: right-hand side (flat vector)
    :param max_iter: maximum number of products with ``A``
    :param residual_tol: tolerance on the squared residual norm
    :return: the solution and its diagnostics
    """
    x = th.zeros_like(b)
    r = b.clone()
    p = b.clone()
    rr = th.dot(r, r)
    iterations = 0
    positive = True
    for _ in range(max_iter):
        if rr < residual_tol:
            break
        a_p = matvec(p)
        iterations += 1
        p_a_p = th.dot(p, a_p)
        if not th.isfinite(p_a_p) or p_a_p <= 0:
            positive = False
            break
        alpha = rr / p_a_p
        x += alpha * p
        r -= alpha * a_p
        rr_new = th.dot(r, r)
        p = r + (rr_new / rr) * p
        rr = rr_new
    return CGResult(x=x, residual_norm=float(th.sqrt(rr)), iterations=iterations, positive_curvature=positive)


def flat_grad(
    output: th.Tensor,
    parameters: Sequence[nn.Parameter],
    create_graph: bool = False,
    retain_graph: bool | None = None,
) -> th.Tensor:
    """
    Gradient of a scalar with respect to ``parameters``, flattened into one vector
    (zeros for parameters the output does not depend on).

    :param output: scalar tensor
    :param parameters: the parameters to differentiate with respect to
    :param create_graph: build the graph of the gradient (for second derivatives)
    :param retain_graph: keep the graph of ``output`` (default: ``create_graph``)
    :return: the flat gradient
    """
    grads = th.autograd.grad(output, list(parameters), create_graph=create_graph, retain_graph=retain_graph, allow_unused=True)
    return th.cat([(th.zeros_like(p) if g is None else g).reshape(-1) for g, p in zip(grads, parameters, strict=True)])


def fisher_vector_product_fn(
    mean_kl: th.Tensor, parameters: Sequence[nn.Parameter], damping: float
) -> Callable[[th.Tensor], th.Tensor]:
    """
    ``v -> (F + damping I) v`` with F the Hessian of the mean KL at the old policy, which is the average
    Fisher information matrix (paper §6.1): the product is the gradient of ``grad(KL) . v``.

    :param mean_kl: mean KL(π_old ‖ π_θ) over the batch, with its graph, evaluated at θ = θ_old
    :param parameters: the policy parameters
    :param damping: added multiple of the identity
    :return: the product function
    """
    grad_kl = flat_grad(mean_kl, parameters, create_graph=True)

    def product(vector: th.Tensor) -> th.Tensor:
        return flat_grad(th.dot(grad_kl, vector), parameters, retain_graph=True) + damping * vector

    return product


def gauss_newton_product_fn(
    values: th.Tensor, parameters: Sequence[nn.Parameter], sigma2: float, damping: float
) -> Callable[[th.Tensor], th.Tensor]:
    """
    ``v -> (JᵀJ / N + damping I) v / σ²`` with ``J = ∂V_φ(s_n)/∂φ`` (N × P): the Gauss–Newton matrix of the
    critic's constraint in Eq. 26, which is also its exact Hessian at φ_old. ``J v`` comes from the
    double-backward trick (``u -> Jᵀu`` is linear in ``u``, so its gradient with respect to ``u`` along
    ``v`` is ``J v``), ``Jᵀ(J v)`` from one more backward pass. No Jacobian is ever formed.

    :param values: V_φ(s_n) for the batch, shape (N,), with its graph
    :param parameters: the value-function parameters
    :param sigma2: σ² of Eq. 26
    :param damping: added multiple of the identity (inside the 1/σ² scaling)
    :return: the product function
    """
    n = values.shape[0]
    dummy = th.zeros_like(values, requires_grad=True)
    jt_dummy = flat_grad(th.dot(values, dummy), parameters, create_graph=True, retain_graph=True)

    def product(vector: th.Tensor) -> th.Tensor:
        (j_v,) = th.autograd.grad(th.dot(jt_dummy, vector), dummy, retain_graph=True)
        jt_j_v = flat_grad(th.dot(values, j_v.detach()), parameters, retain_graph=True)
        return (jt_j_v / n + damping * vector) / sigma2

    return product


@dataclass
class TrustRegionResult:
    """
    Outcome of one :func:`trust_region_step`.

    :param accepted: whether the parameters moved
    :param reason: why; :func:`trust_region_step` returns

        - ``"accepted"``: the line search found a point that improves f within the trust region;
        - ``"zero_gradient"``: the gradient of f is exactly zero, there is no direction to move in;
        - ``"non_positive_curvature"``: CG met a direction with ``pᵀHp <= 0`` (or ``sᵀHs <= 0``);
        - ``"non_finite"``: the CG direction or ``sᵀHs`` is NaN or infinite;
        - ``"line_search_failed"``: no point of the search both improved f and kept c <= eps;
        - ``"line_search_non_finite"``: the same, and at least one trial point gave a NaN or infinite f or c;
        - ``"line_search_error"``: f or c raised at a trial point (the exception is in ``detail``).

        ``GAETRPO``'s value step adds ``"sigma2_zero"`` (σ² of Eq. 26 is zero: the targets are fitted already, no
        step is taken), and its regression critics report ``"adam"`` or ``"lbfgs"`` (accepted, no trust region).
        On every rejection the parameters are bit-identical to what they were before the call.
    :param objective_before: f at the starting point
    :param objective_after: f at the returned point (equal to ``objective_before`` when rejected)
    :param constraint: c at the returned point (0 when rejected)
    :param line_search_steps: number of points the line search evaluated
    :param step_fraction: fraction of the full step that was accepted (0 when rejected)
    :param cg_residual: residual norm of the CG solve
    :param cg_iterations: number of CG products
    :param quadratic_constraint: 1/2 s^T H s of the full, scaled step (eps, unless capped by the objective's curvature)
    :param detail: for ``"line_search_error"``, the exception's type and message
    """

    accepted: bool
    reason: str
    objective_before: float
    objective_after: float
    constraint: float
    line_search_steps: int
    step_fraction: float
    cg_residual: float
    cg_iterations: int
    quadratic_constraint: float
    detail: str = ""


def _set_flat(parameters: Sequence[nn.Parameter], flat: th.Tensor) -> None:
    start = 0
    with th.no_grad():
        for param in parameters:
            n = param.numel()
            param.copy_(flat[start : start + n].view_as(param))
            start += n


def trust_region_step(
    parameters: Sequence[nn.Parameter],
    gradient: th.Tensor,
    matvec: Callable[[th.Tensor], th.Tensor],
    objective_fn: Callable[[], th.Tensor],
    constraint_fn: Callable[[], th.Tensor],
    max_constraint: float,
    objective_before: float,
    cg_max_steps: int = 15,
    line_search_shrinking_factor: float = 0.8,
    line_search_max_iter: int = 10,
    objective_curvature_scale: float | None = None,
) -> TrustRegionResult:
    """
    Take one trust-region step on ``parameters`` (in place).

    The search direction solves ``H s = g`` by conjugate gradient; the full step ``beta * s`` has
    ``beta = sqrt(2 eps / s^T H s)``, so that the quadratic model of the constraint equals ``eps``
    (TRPO, Appendix C; paper §5 for the critic). The line search tries ``shrink^k * beta * s`` for
    ``k = 0 .. max_iter - 1`` and accepts the first point with a finite objective above
    ``objective_before`` and a finite constraint ``<= eps``.

    :param parameters: the parameters that move (and only these)
    :param gradient: flat gradient of the objective at the current point
    :param matvec: ``v -> H v``, the curvature of the constraint (damping included)
    :param objective_fn: evaluates f at the current parameter values (called under ``no_grad``)
    :param constraint_fn: evaluates c at the current parameter values (called under ``no_grad``); at each trial
        point the line search calls ``objective_fn`` then ``constraint_fn``, with no change of the parameters in
        between, so that the two may share one forward pass
    :param max_constraint: eps, the trust-region size
    :param objective_before: f at the starting point
    :param cg_max_steps: maximum number of CG products
    :param line_search_shrinking_factor: step reduction factor of the backtracking line search
    :param line_search_max_iter: maximum number of line-search points
    :param objective_curvature_scale: if the objective is quadratic with Hessian ``-scale * H`` (the critic:
        ``scale = 2σ²``), the step is also capped at the maximiser of that quadratic along ``s``, so that with
        an inactive constraint the step lands on the unconstrained optimum instead of overshooting it;
        ``None`` (the policy, whose surrogate is linear to first order) takes the full constrained step
    :return: what happened; on rejection the parameters are bit-identical to the input
    """
    cg = conjugate_gradient(matvec, gradient, max_iter=cg_max_steps)
    if not bool(th.any(gradient != 0)):
        return _result(False, "zero_gradient", objective_before, cg)
    if not cg.positive_curvature:
        return _result(False, "non_positive_curvature", objective_before, cg)
    direction = cg.x
    problem, beta, s_h_s = _step_length(direction, gradient, matvec, max_constraint, objective_curvature_scale)
    if problem is not None:
        return _result(False, problem, objective_before, cg)
    quad = 0.5 * beta**2 * s_h_s
    reason, steps, fraction, objective, constraint, detail = _line_search(
        parameters,
        beta * direction,
        objective_fn,
        constraint_fn,
        max_constraint,
        objective_before,
        line_search_shrinking_factor,
        line_search_max_iter,
    )
    if reason != "accepted":
        result = _result(False, reason, objective_before, cg, steps=steps, quad=quad)
        result.detail = detail
        return result
    return _result(True, reason, objective_before, cg, steps, quad, objective, constraint, fraction)


def _step_length(
    direction: th.Tensor,
    gradient: th.Tensor,
    matvec: Callable[[th.Tensor], th.Tensor],
    max_constraint: float,
    objective_curvature_scale: float | None,
) -> tuple[str | None, float, float]:
    """
    The full step's length along the CG direction (see :func:`trust_region_step`).

    :return: (why there is no step, or None; beta; sᵀHs)
    """
    nan = float("nan")
    if not bool(th.isfinite(direction).all()):
        return "non_finite", nan, nan
    s_h_s = float(th.dot(direction, matvec(direction)))
    if s_h_s != s_h_s or s_h_s in (float("inf"), float("-inf")):
        return "non_finite", nan, nan
    if s_h_s <= 0.0:
        return "non_positive_curvature", nan, nan
    beta = (2.0 * max_constraint / s_h_s) ** 0.5
    if objective_curvature_scale is not None:
        # maximiser of g.(a s) - scale/2 a² sᵀHs along s
        beta = min(beta, float(th.dot(gradient, direction)) / (objective_curvature_scale * s_h_s))
    return None, beta, s_h_s


def _result(
    accepted: bool,
    reason: str,
    objective_before: float,
    cg: CGResult,
    steps: int = 0,
    quad: float = float("nan"),
    objective_after: float | None = None,
    constraint: float = 0.0,
    step_fraction: float = 0.0,
) -> TrustRegionResult:
    """A :class:`TrustRegionResult`; a rejected step keeps ``objective_before`` and reports no move."""
    return TrustRegionResult(
        accepted=accepted,
        reason=reason,
        objective_before=objective_before,
        objective_after=objective_before if objective_after is None else objective_after,
        constraint=constraint,
        line_search_steps=steps,
        step_fraction=step_fraction,
        cg_residual=cg.residual_norm,
        cg_iterations=cg.iterations,
        quadratic_constraint=quad,
    )


def _line_search(
    parameters: Sequence[nn.Parameter],
    full_step: th.Tensor,
    objective_fn: Callable[[], th.Tensor],
    constraint_fn: Callable[[], th.Tensor],
    max_constraint: float,
    objective_before: float,
    shrinking_factor: float,
    max_iter: int,
) -> tuple[str, int, float, float, float, str]:
    """
    Backtrack along ``full_step`` from the current point; leave the parameters at the first acceptable point, or
    restore them bit for bit (also when f or c raises, or on an interrupt).

    :return: (reason, points evaluated, step fraction, f, c, detail)
    """
    original = [param.detach().clone() for param in parameters]
    flat_original = th.cat([p.reshape(-1) for p in original])

    def restore() -> None:
        with th.no_grad():
            for param, value in zip(parameters, original, strict=True):
                param.copy_(value)

    fraction = 1.0
    non_finite = False
    k = 0
    try:
        with th.no_grad():
            for k in range(max_iter):
                _set_flat(parameters, flat_original + fraction * full_step)
                objective = float(objective_fn())
                constraint = float(constraint_fn())
                if not (math.isfinite(objective) and math.isfinite(constraint)):
                    non_finite = True  # a shorter step may still be fine: keep backtracking
                elif constraint <= max_constraint and objective > objective_before:
                    return "accepted", k + 1, fraction, objective, constraint, ""
                fraction *= shrinking_factor
    except Exception as error:  # e.g. a distribution refusing NaN parameters at a trial point
        restore()
        return "line_search_error", k + 1, 0.0, objective_before, 0.0, f"{type(error).__name__}: {error}"
    except BaseException:  # KeyboardInterrupt and the like: leave the network as it was, then let it through
        restore()
        raise
    # Nothing acceptable: put every parameter back exactly as it was.
    restore()
    return "line_search_non_finite" if non_finite else "line_search_failed", max_iter, 0.0, objective_before, 0.0, ""
