"""Levenberg-Marquardt on the normal equations, with projection (report 4).

Minimises ``cost(x) = 0.5 * |r(x)|^2`` for a residual function
``fun(x) -> (r, J)`` (``r`` shape (m,), ``J`` shape (m, n)), or, with
``normal=True``, ``fun(x) -> (r, J^T J, J^T r)`` for residuals that can sum
those without forming ``J`` (the hand model's kernels do). Each iteration
solves Marquardt's damped normal equations::

    (J^T J + lambda * D) delta = -J^T r,      D = diag(J^T J)

(scaled so the damping is invariant to the units of each parameter), moves to
``x' = project(x + delta)`` and accepts the step when the cost decreases.
The damping follows Nielsen's rule: on acceptance ``lambda *= max(1/3,
1 - (2 rho - 1)^3)`` with ``rho`` the ratio of actual to predicted decrease,
on rejection ``lambda *= nu, nu *= 2``.

Stopping: a relative decrease below ``ftol`` predicted by the Newton
decrement, a small step, a small gradient, the iteration cap; optionally
(``noise_stop``) the cost's noise floor, where the quadratic model keeps
predicting gains that the residuals, not smooth at that scale, do not give.

Bounds enter only through ``project`` (e.g. clipping to min/max limits).
When the projection stops a coordinate from moving at all (it sits on a
bound and the step pushes outward), that coordinate is frozen and the step is
solved again without it, so the other coordinates get the best step that the
bound allows.

>>> res = levenberg_marquardt(fun, x0, project=lambda x: np.clip(x, lo, hi))
>>> res.x, res.cost, res.status
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable

import numpy as np
from numba import njit

#: Why the solver stopped.
STATUS_MESSAGES = {
    "ftol": "the relative decrease of the cost fell below ftol",
    "xtol": "the step fell below xtol",
    "gtol": "the gradient fell below gtol",
    "max_iter": "the iteration cap was reached",
    "stalled": "no step decreased the cost (damping exhausted)",
    "nonfinite": "the start, its residuals or their Jacobian are not finite (NaN or inf)",
}


@dataclass
class LMResult:
    """What :func:`levenberg_marquardt` found.

    Attributes
    ----------
    x : ndarray, shape (n,)
    cost : float
        ``0.5 * |r(x)|^2`` at ``x``.
    r : ndarray, shape (m,)
        Residuals at ``x``.
    n_iter : int
        Trial steps taken (each one linear solve and one evaluation).
    n_accepted : int
        Steps that decreased the cost.
    n_eval : int
        Calls of ``fun`` (the first at ``x0`` included).
    status : str
        One of :data:`STATUS_MESSAGES`; ``'nonfinite'`` when ``x0``, or the
        residuals or Jacobian at it, hold NaN or inf (``x`` is then the
        projected start, untouched). A trial step whose residuals or
        Jacobian are not finite is rejected like a step that does not
        decrease the cost.
    damping : float
        The final ``lambda``.
    """

    x: np.ndarray
    cost: float
    r: np.ndarray
    n_iter: int
    n_accepted: int
    n_eval: int
    status: str
    damping: float

    @property
    def message(self) -> str:
        return STATUS_MESSAGES[self.status]


@njit(cache=True, nogil=True)
def _cholesky_solve(M, b):
    """``M^-1 b`` for a symmetric positive definite ``M`` (n, n); ``ok`` False if it is not.

    The systems here are small (n <= ~30): a plain Cholesky costs microseconds,
    where a LAPACK call through SciPy's wrappers costs tens.
    """
    n = M.shape[0]
    L = np.zeros((n, n))
    for j in range(n):
        s = M[j, j]
        for k in range(j):
            s -= L[j, k] * L[j, k]
        if not s > 0.0:
            return np.zeros(n), False
        L[j, j] = np.sqrt(s)
        for i in range(j + 1, n):
            t = M[i, j]
            for k in range(j):
                t -= L[i, k] * L[j, k]
            L[i, j] = t / L[j, j]
    y = np.empty(n)
    for i in range(n):
        t = b[i]
        for k in range(i):
            t -= L[i, k] * y[k]
        y[i] = t / L[i, i]
    x = np.empty(n)
    for i in range(n - 1, -1, -1):
        t = y[i]
        for k in range(i + 1, n):
            t -= L[k, i] * x[k]
        x[i] = t / L[i, i]
    return x, True


@njit(cache=True, nogil=True)
def _damped_free(H, g, lam, diag_floor, free):
    """``(H + lam D) delta = -g`` over the ``free`` coordinates, by Cholesky.

    Returns ``(delta (n,), ok)``; ``ok`` False when the damped system is not
    positive definite (the caller falls back to least squares).
    """
    n = g.shape[0]
    idx = np.flatnonzero(free)
    k = idx.shape[0]
    delta = np.zeros(n)
    if k == 0:
        return delta, True
    M = np.empty((k, k))
    rhs = np.empty(k)
    for i in range(k):
        for j in range(k):
            M[i, j] = H[idx[i], idx[j]]
        M[i, i] += lam * max(H[idx[i], idx[i]], diag_floor)
        rhs[i] = -g[idx[i]]
    d, ok = _cholesky_solve(M, rhs)
    for i in range(k):
        if not np.isfinite(d[i]):
            ok = False
        delta[idx[i]] = d[i]
    return delta, ok


@njit(cache=True, nogil=True)
def _blocked(x_new, x, delta):
    """Coordinates the projection stopped dead (a step asked, none taken), and whether any."""
    n = x.shape[0]
    out = np.zeros(n, dtype=np.bool_)
    anyb = False
    for i in range(n):
        if x_new[i] == x[i] and delta[i] != 0.0:
            out[i] = True
            anyb = True
    return out, anyb


@njit(cache=True, nogil=True)
def _step_small(x_new, x, xtol):
    """``|x_new - x| < xtol (xtol + |x|)``, and the step."""
    n = x.shape[0]
    step = np.empty(n)
    s2 = 0.0
    x2 = 0.0
    for i in range(n):
        step[i] = x_new[i] - x[i]
        s2 += step[i] * step[i]
        x2 += x[i] * x[i]
    return step, s2 < (xtol * (xtol + np.sqrt(x2))) ** 2


@njit(cache=True, nogil=True)
def _decrease(H, g, step):
    """Decrease of the quadratic model along ``step``: ``-(g . s + s . H s / 2)``."""
    n = g.shape[0]
    q = 0.0
    lin = 0.0
    for i in range(n):
        lin += g[i] * step[i]
        hs = 0.0
        for j in range(n):
            hs += H[i, j] * step[j]
        q += step[i] * hs
    return -(lin + 0.5 * q)


def _all_finite(r, H, g) -> bool:
    """Whether residuals and the normal equations' sums are all finite."""
    return bool(np.isfinite(r).all() and np.isfinite(H).all() and np.isfinite(g).all())


def _solve(H, g, lam, diag_floor, free):
    """Solve ``(H + lam D) delta = -g`` over the ``free`` coordinates (D = diag H, floored)."""
    delta, ok = _damped_free(H, g, float(lam), float(diag_floor), free)
    if ok:
        return delta
    idx = np.flatnonzero(free)
    Hf = H[np.ix_(idx, idx)]
    M = Hf + np.diag(lam * np.maximum(np.diagonal(Hf), diag_floor))
    delta = np.zeros(g.shape[0])
    delta[idx] = np.linalg.lstsq(M, -g[idx], rcond=None)[0]
    return delta


def levenberg_marquardt(
    fun: Callable[[np.ndarray], tuple[np.ndarray, np.ndarray]],
    x0,
    *,
    project: Callable[[np.ndarray], np.ndarray] | None = None,
    max_iter: int = 100,
    ftol: float = 1e-8,
    xtol: float = 1e-8,
    gtol: float = 1e-10,
    damping0: float = 1e-3,
    max_damping: float = 1e12,
    predicted_stop: bool = True,
    normal: bool = False,
    noise_stop: bool = False,
    noise_pred: float = 5.0,
    noise_lam: float = 1e-2,
) -> LMResult:
    """Minimise ``0.5 |r(x)|^2`` by Levenberg-Marquardt with projection.

    Parameters
    ----------
    fun : callable
        ``fun(x) -> (r, J)``: residuals, shape (m,), and their Jacobian,
        shape (m, n).
    x0 : array_like, shape (n,)
        Start; it is projected first.
    project : callable, optional
        ``project(x) -> x``: maps a point onto the feasible set (e.g. clips
        to bounds); applied after every step. Identity when None.
    max_iter : int
        Cap on the number of trial steps (linear solves + evaluations).
    ftol : float
        Stop when an accepted step decreases the cost by less than
        ``ftol * cost`` (see ``predicted_stop``).
    xtol : float
        Stop when ``|step| < xtol * (xtol + |x|)``.
    gtol : float
        Stop when ``max |J^T r|`` over the coordinates free to move is below
        ``gtol``.
    damping0 : float
        Initial ``lambda`` (relative to ``diag(J^T J)``).
    max_damping : float
        Give up (status ``'stalled'``) when ``lambda`` exceeds this.
    predicted_stop : bool
        Decide ``ftol`` on the prediction instead: stop (status ``'ftol'``),
        without evaluating ``fun`` again, when after an accepted step even the
        undamped Gauss-Newton step predicts a decrease below ``ftol * cost``
        (the Newton decrement over the coordinates free to move). It saves the
        evaluation that would only confirm convergence, and does not stop
        after a short damped step that decreased the cost little far from the
        minimum.
    noise_stop : bool
        Also stop (status ``'ftol'``) at the cost's noise floor, where the
        quadratic model no longer predicts what a step gains: after an
        accepted step that decreased the cost by less than ``ftol * cost``
        and either by less than half the predicted decrease or while nearly
        undamped (``lambda <= noise_lam``: Gauss-Newton itself gains no more),
        or after a rejected step whose predicted decrease was below
        ``noise_pred * ftol * cost``.
        For residuals that are not smooth at that scale (nearest points,
        closest ellipsoids switching), where the last steps would only
        trade noise.
    noise_pred, noise_lam : float
        See ``noise_stop``.
    normal : bool
        ``fun(x)`` returns ``(r, H, g)`` with ``H = J^T J`` (n, n) and
        ``g = J^T r`` (n,) instead of ``(r, J)``: the solver uses nothing
        else of ``J``, and a residual function can often form these sums
        without the (m, n) Jacobian.

    Returns
    -------
    LMResult
    """
    proj = project if project is not None else (lambda v: v)
    if normal:
        call = fun
    else:
        def call(v):
            r_, J_ = fun(v)
            return r_, J_.T @ J_, J_.T @ r_
    x = np.array(proj(np.asarray(x0, dtype=np.float64).copy()), dtype=np.float64)
    if not np.isfinite(x).all():
        return LMResult(x=x, cost=math.nan, r=np.zeros(0), n_iter=0, n_accepted=0, n_eval=0,
                        status="nonfinite", damping=float(damping0))
    r, H, g = call(x)
    n_eval = 1
    cost = 0.5 * float(r @ r)
    lam = float(damping0)
    if not _all_finite(r, H, g):
        # nothing to step from: say so rather than fail in the solve or "stall" on NaN
        return LMResult(x=x, cost=cost, r=r, n_iter=0, n_accepted=0, n_eval=1,
                        status="nonfinite", damping=lam)
    nu = 2.0
    n_iter = 0
    n_acc = 0
    need_system = True
    status = "max_iter"
    all_free = np.ones(x.shape[0], dtype=bool)
    while True:
        if n_iter >= max_iter:
            status = "max_iter"
            break
        if need_system:
            diag_floor = 1e-12 * max(float(np.max(np.diagonal(H), initial=0.0)), 1e-300)
            need_system = False
        free = all_free
        delta = _solve(H, g, lam, diag_floor, free)
        x_new = np.asarray(proj(x + delta), dtype=np.float64)
        # freeze coordinates the projection stopped dead, then solve again
        blocked, any_blocked = _blocked(x_new, x, delta)
        if any_blocked:
            free = ~blocked
            delta = _solve(H, g, lam, diag_floor, free)
            x_new = np.asarray(proj(x + delta), dtype=np.float64)
        if free.any() and np.max(np.abs(g[free] if free is not all_free else g)) < gtol:
            status = "gtol"
            break
        if predicted_stop and n_acc > 0 and _decrease(H, g, delta) < ftol * cost:
            # Newton decrement: what an undamped step could still gain at best (at least
            # what the damped step gains, so only worth solving for when that is small)
            d0 = _solve(H, g, 1e-9, diag_floor, free)
            if _decrease(H, g, d0) < ftol * cost:
                status = "ftol"
                break
        step, small = _step_small(x_new, x, float(xtol))
        if small:
            status = "xtol"
            break
        n_iter += 1
        r_new, H_new, g_new = call(x_new)
        n_eval += 1
        cost_new = 0.5 * float(r_new @ r_new)
        # predicted decrease of the quadratic model along the taken step
        pred = _decrease(H, g, step)
        actual = cost - cost_new
        lam_step = lam
        # a trial point whose residuals or Jacobian are not finite is rejected like one
        # that does not decrease the cost: the damping shortens the next step
        if np.isfinite(cost_new) and actual > 0.0 and _all_finite(r_new, H_new, g_new):
            rho = actual / pred if pred > 0.0 else 0.0
            x, r, H, g, cost_old, cost = x_new, r_new, H_new, g_new, cost, cost_new
            n_acc += 1
            need_system = True
            lam *= max(1.0 / 3.0, 1.0 - (2.0 * rho - 1.0) ** 3)
            nu = 2.0
            # a short (damped) step can decrease the cost little far from the minimum:
            # with predicted_stop the Newton decrement decides, at the next iteration
            if not predicted_stop and actual < ftol * cost_old:
                status = "ftol"
                break
            if noise_stop and actual < ftol * cost_old and (rho < 0.5 or lam_step <= noise_lam):
                status = "ftol"
                break
        else:
            if noise_stop and pred < noise_pred * ftol * cost:
                status = "ftol"
                break
            lam *= nu
            nu *= 2.0
            if lam > max_damping:
                status = "stalled"
                break
    return LMResult(x=x, cost=cost, r=r, n_iter=n_iter, n_accepted=n_acc, n_eval=n_eval,
                    status=status, damping=lam)
