"""The report's three kinds of constraints on the pose (report 3.4).

* :class:`MinMaxConstraint` -- the first kind: a fixed interval per parameter;
  a pose out of it is reprojected to the closest valid value (a clip).
* :class:`LinearCoupling` -- the second kind: some parameters set from others,
  as an affine map ``full = A @ free + b``. :meth:`LinearCoupling.dip_pip`
  gives the report's 26 -> 21 (DIP = 2/3 PIP on the four fingers, thumb
  IP = k * thumb MCP); :meth:`LinearCoupling.dip_pip_spread` adds the
  abduction coupling ``[A_index, A_middle, A_ring, A_little] = c * alpha``
  (21 -> 18).
* :class:`DependentLimits` -- the third kind: limits that depend on other
  parameters. :meth:`DependentLimits.abduction_vs_flexion` is the report's
  example: a finger's abduction range shrinks as its MCP flexion rises and is
  0 from 90 degrees on.

Constants
---------
``DIP_PIP_RATIO = 2/3``
    The report (3.4, Fig. 15) after Delamarre & Faugeras [2]; also Rijpkema &
    Girard (1991) and Lee & Kunii (1995).
``THUMB_IP_MCP_RATIO = 1/2``
    Thumb IP flexion = 1/2 * thumb MCP flexion. The report does not couple
    the thumb (it says 26 -> 21, i.e. five couplings, without naming the
    fifth); a thumb IP/MCP ratio of one half is the value commonly used in
    hand-tracking models with this reduction. Unlike 2/3 it is a modelling
    choice rather than a measured law, so it is a parameter everywhere
    (``thumb_ip_ratio``).
``SPREAD_COEFFS = (1.0, 0.0, -1.0, -1.5)``
    Default ``c`` of the abduction coupling: the fingers fan out about the
    middle finger (the anatomical reference axis of finger abduction, so its
    coefficient is 0); ``alpha`` is the index finger's abduction, the ring
    finger spreads as much the other way and the little finger 1.5 times as
    much (it has the largest abduction range). The report says ``c`` is
    peculiar to each person and measured before tracking; pass your own.
``ABD_FULL_DEG = 45, ABD_ZERO_DEG = 90``
    The dependent limits' law: scale ``s(f) = clip((90 - f) / (90 - 45), 0, 1)``
    of the MCP flexion ``f`` (degrees): the full abduction range up to 45
    degrees, shrinking linearly to 0 at 90 degrees (report 3.4: no abduction
    past 90 degrees of flexion).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numba import njit

from handtrack.model.hand import FINGERS

DIP_PIP_RATIO = 2.0 / 3.0
THUMB_IP_MCP_RATIO = 0.5
SPREAD_COEFFS = (1.0, 0.0, -1.0, -1.5)
ABD_FULL_DEG = 45.0
ABD_ZERO_DEG = 90.0

__all__ = [
    "ABD_FULL_DEG", "ABD_ZERO_DEG", "DIP_PIP_RATIO", "SPREAD_COEFFS", "THUMB_IP_MCP_RATIO",
    "DependentLimits", "LinearCoupling", "MinMaxConstraint",
]


class MinMaxConstraint:
    """Fixed per-parameter limits (report 3.4, first kind).

    Parameters
    ----------
    lower, upper : array_like, shape (P,)
        Limits (mm or radians); ``-inf`` / ``inf`` leave a side free.
    """

    def __init__(self, lower, upper):
        self.lower = np.array(lower, dtype=float).reshape(-1)
        self.upper = np.array(upper, dtype=float).reshape(-1)
        if self.lower.shape != self.upper.shape:
            raise ValueError("lower and upper must have the same length")
        if np.any(self.lower > self.upper):
            raise ValueError("lower must not exceed upper")

    @property
    def n_params(self) -> int:
        return self.lower.shape[0]

    def bounds(self, full=None) -> tuple[np.ndarray, np.ndarray]:
        """``(lower, upper)``, shape (P,) each (independent of ``full``)."""
        return self.lower, self.upper

    def project(self, full) -> np.ndarray:
        """The nearest valid value of ``full`` (shape (..., P)): a clip."""
        return np.clip(np.asarray(full, dtype=float), self.lower, self.upper)

    def satisfied(self, full, tol: float = 1e-12) -> bool:
        """True when every parameter is within its limits (to ``tol``)."""
        x = np.asarray(full, dtype=float)
        return bool(np.all(x >= self.lower - tol) and np.all(x <= self.upper + tol))


class LinearCoupling:
    """Parameters set from others: ``full = A @ free + b`` (report 3.4, second kind).

    Each full parameter may be driven by at most one free parameter (every row
    of ``A`` has at most one non-zero), which makes limits on the full
    parameters an interval on each free one (:meth:`implied_box`).

    Parameters
    ----------
    A : array_like, shape (P, F)
    b : array_like, shape (P,)
    full_names : sequence of str, length P
    free_names : sequence of str, length F
    """

    def __init__(self, A, b, full_names, free_names):
        self.A = np.array(A, dtype=float)
        self.b = np.array(b, dtype=float).reshape(-1)
        self.full_names = tuple(full_names)
        self.free_names = tuple(free_names)
        P, F = self.A.shape
        if self.b.shape != (P,) or len(self.full_names) != P or len(self.free_names) != F:
            raise ValueError("A, b and the names do not agree in size")
        if np.any(np.count_nonzero(self.A, axis=1) > 1):
            raise ValueError("each full parameter must be driven by at most one free one")
        if np.linalg.matrix_rank(self.A) != F:
            raise ValueError("A must have full column rank")
        self._pinv = np.linalg.pinv(self.A)
        self._nz = None
        self._identity = P == F and np.array_equal(self.A, np.eye(P)) and not self.b.any()

    @property
    def n_full(self) -> int:
        return self.A.shape[0]

    @property
    def n_free(self) -> int:
        return self.A.shape[1]

    def to_full(self, free) -> np.ndarray:
        """Full parameters of ``free``, shape (..., F) -> (..., P)."""
        return np.asarray(free, dtype=float) @ self.A.T + self.b

    def from_full(self, full) -> np.ndarray:
        """The free parameters whose full pose is closest (least squares), (..., P) -> (..., F)."""
        return (np.asarray(full, dtype=float) - self.b) @ self._pinv.T

    def implied_box(self, lower, upper) -> tuple[np.ndarray, np.ndarray]:
        """The box on the free parameters whose full images lie within ``[lower, upper]``.

        For free parameter ``i``, the intersection over the rows ``j`` it
        drives of ``{x : lower_j <= A_ji x + b_j <= upper_j}``. An empty
        intersection (inconsistent limits) collapses to its midpoint.

        Returns
        -------
        lo, hi : ndarray, shape (F,)
        """
        lower = np.asarray(lower, dtype=float)
        upper = np.asarray(upper, dtype=float)
        if self._identity:
            lo, hi = lower.copy(), upper.copy()
            bad = lo > hi
            if np.any(bad):
                lo[bad] = hi[bad] = 0.5 * (lo[bad] + hi[bad])
            return lo, hi
        F = self.n_free
        lo = np.full(F, -np.inf)
        hi = np.full(F, np.inf)
        if self._nz is None:  # vectorised, the pattern kept: this runs after every LM step
            rows, cols = np.nonzero(self.A)
            self._nz = (rows, cols, self.A[rows, cols], self.b[rows])
        rows, cols, a, b = self._nz
        with np.errstate(invalid="ignore"):
            u = (lower[rows] - b) / a
            v = (upper[rows] - b) / a
        neg = a < 0
        u[neg], v[neg] = v[neg], u[neg]
        np.maximum.at(lo, cols, u)
        np.minimum.at(hi, cols, v)
        bad = lo > hi
        if np.any(bad):
            mid = 0.5 * (lo[bad] + hi[bad])
            lo[bad] = mid
            hi[bad] = mid
        return lo, hi

    # -- the report's couplings -------------------------------------------
    @classmethod
    def identity(cls, names) -> "LinearCoupling":
        """No coupling: ``A = I``, ``b = 0``."""
        n = len(names)
        return cls(np.eye(n), np.zeros(n), names, names)

    @classmethod
    def dip_pip(cls, param_names=None, dip_ratio: float = DIP_PIP_RATIO,
                thumb_ip_ratio: float = THUMB_IP_MCP_RATIO) -> "LinearCoupling":
        """26 -> 21: ``F_dip = dip_ratio * F_pip``, ``thumb_ip = thumb_ip_ratio * thumb_mcp``.

        The free parameters are the full ones without the four ``*_dip_flex``
        and ``thumb_ip_flex``, in the full order.
        """
        from handtrack.model.skeleton import PARAM_NAMES

        names = tuple(PARAM_NAMES if param_names is None else param_names)
        idx = {n: i for i, n in enumerate(names)}
        driven = {f"{f}_dip_flex": (f"{f}_pip_flex", dip_ratio) for f in FINGERS}
        driven["thumb_ip_flex"] = ("thumb_mcp_flex", thumb_ip_ratio)
        free = [n for n in names if n not in driven]
        fidx = {n: i for i, n in enumerate(free)}
        A = np.zeros((len(names), len(free)))
        for n in free:
            A[idx[n], fidx[n]] = 1.0
        for n, (src, k) in driven.items():
            A[idx[n], fidx[src]] = k
        return cls(A, np.zeros(len(names)), names, free)

    @classmethod
    def dip_pip_spread(cls, param_names=None, spread_coeffs=SPREAD_COEFFS,
                       dip_ratio: float = DIP_PIP_RATIO,
                       thumb_ip_ratio: float = THUMB_IP_MCP_RATIO) -> "LinearCoupling":
        """26 -> 18: :meth:`dip_pip` and ``[A_index, A_middle, A_ring, A_little] = c * spread``.

        The four ``*_mcp_abd`` are replaced by one free parameter ``spread``
        (radians), appended last.
        """
        c = np.asarray(spread_coeffs, dtype=float).reshape(-1)
        if c.shape != (4,) or not np.any(c != 0):
            raise ValueError("spread_coeffs must be 4 numbers, not all 0")
        base = cls.dip_pip(param_names, dip_ratio, thumb_ip_ratio)
        abd = [f"{f}_mcp_abd" for f in FINGERS]
        keep = [i for i, n in enumerate(base.free_names) if n not in abd]
        free = [base.free_names[i] for i in keep] + ["spread"]
        A = np.zeros((base.n_full, len(free)))
        A[:, : len(keep)] = base.A[:, keep]
        full_idx = {n: i for i, n in enumerate(base.full_names)}
        for k, n in enumerate(abd):
            A[full_idx[n], -1] = c[k]
        return cls(A, base.b.copy(), base.full_names, free)


@dataclass(frozen=True)
class _Rule:
    target: int       # the limited parameter (abduction)
    driver: int       # the parameter the limits depend on (MCP flexion)
    lo: float         # the target's full range
    hi: float
    full_at: float    # driver value (rad) up to which the full range holds
    zero_at: float    # driver value (rad) from which the range is {0}


class DependentLimits:
    """Limits that depend on other parameters (report 3.4, third kind).

    Each rule limits a target parameter to ``[s lo, s hi]`` where the scale
    ``s = clip((zero_at - f) / (zero_at - full_at), 0, 1)`` falls linearly
    with the driver parameter ``f``: 1 up to ``full_at``, 0 from ``zero_at``.
    Apply it after the min/max constraint (the driver is then in its range).
    Projection keeps the driver and clips the target to its current range.

    Parameters
    ----------
    n_params : int
    rules : list of (target, driver, lo, hi, full_at, zero_at)
        Indices and radians; ``lo <= 0 <= hi`` so the range shrinks to 0.
    """

    def __init__(self, n_params: int, rules):
        self.n_params = int(n_params)
        self.rules = tuple(_Rule(int(t), int(d), float(lo), float(hi), float(a), float(z))
                           for t, d, lo, hi, a, z in rules)
        for r in self.rules:
            if not (r.lo <= 0.0 <= r.hi) or not (r.zero_at > r.full_at):
                raise ValueError("a dependent rule needs lo <= 0 <= hi and zero_at > full_at")
        targets = {r.target for r in self.rules}
        if targets & {r.driver for r in self.rules}:
            raise ValueError("a dependent limit's driver must not itself be limited")
        # the rules as arrays (bounds runs after every LM step)
        self._t = np.array([r.target for r in self.rules], dtype=np.int64)
        self._d = np.array([r.driver for r in self.rules], dtype=np.int64)
        self._lo = np.array([r.lo for r in self.rules])
        self._hi = np.array([r.hi for r in self.rules])
        self._zero = np.array([r.zero_at for r in self.rules])
        self._span = np.array([r.zero_at - r.full_at for r in self.rules])
        self._unique = len(targets) == len(self.rules)

    @classmethod
    def abduction_vs_flexion(cls, lower, upper, param_names=None,
                             full_deg: float = ABD_FULL_DEG,
                             zero_deg: float = ABD_ZERO_DEG) -> "DependentLimits":
        """The report's example: each finger's abduction range vs its MCP flexion.

        Parameters
        ----------
        lower, upper : array_like, shape (P,)
            The min/max limits; the abduction ranges ``[lower, upper]`` of
            ``F_mcp_abd`` are the full ranges (clipped to contain 0).
        full_deg, zero_deg : float
            Flexion (degrees) up to which the full range holds, and from
            which no abduction is possible (linear in between).
        """
        from handtrack.model.skeleton import PARAM_NAMES

        names = tuple(PARAM_NAMES if param_names is None else param_names)
        idx = {n: i for i, n in enumerate(names)}
        lower = np.asarray(lower, dtype=float)
        upper = np.asarray(upper, dtype=float)
        rules = []
        for f in FINGERS:
            t, d = idx[f"{f}_mcp_abd"], idx[f"{f}_mcp_flex"]
            rules.append((t, d, min(lower[t], 0.0), max(upper[t], 0.0),
                          np.radians(full_deg), np.radians(zero_deg)))
        return cls(len(names), rules)

    @property
    def rule_arrays(self) -> tuple:
        """The rules as arrays: targets, drivers (int), ranges lo, hi, ``zero_at``, spans.

        For compiled callers (:func:`project_free`); ``span = zero_at - full_at``.
        """
        return self._t, self._d, self._lo, self._hi, self._zero, self._span

    def scale(self, full) -> np.ndarray:
        """The range scale ``s`` of every rule at ``full``, shape (R,)."""
        full = np.asarray(full, dtype=float)
        return np.clip((self._zero - full[self._d]) / self._span, 0.0, 1.0)

    def bounds(self, full) -> tuple[np.ndarray, np.ndarray]:
        """Limits of every parameter at ``full`` (shape (P,)): ``+-inf`` where no rule."""
        lo = np.full(self.n_params, -np.inf)
        hi = np.full(self.n_params, np.inf)
        s = self.scale(full)
        if self._unique:
            lo[self._t] = s * self._lo
            hi[self._t] = s * self._hi
        else:  # several rules on one target: the tightest
            np.maximum.at(lo, self._t, s * self._lo)
            np.minimum.at(hi, self._t, s * self._hi)
        return lo, hi

    def project(self, full) -> np.ndarray:
        """``full`` (shape (P,)) with each target clipped to its current range."""
        lo, hi = self.bounds(full)
        return np.clip(np.asarray(full, dtype=float), lo, hi)

    def satisfied(self, full, tol: float = 1e-12) -> bool:
        lo, hi = self.bounds(full)
        x = np.asarray(full, dtype=float)
        return bool(np.all(x >= lo - tol) and np.all(x <= hi + tol))


@njit(cache=True, nogil=True)
def project_free(x, lo_free, hi_free, col, coef, b, mm_lo, mm_hi, t, d, rlo, rhi, zero, span):
    """:meth:`handtrack.model.variants.ModelVariant.project` in one compiled call.

    ``x`` (F,) free parameters; ``lo_free``/``hi_free`` their min/max box;
    the coupling as, per full parameter ``j``, its driving free parameter
    ``col[j]`` (-1: none) and coefficient ``coef[j]`` with offset ``b[j]``;
    ``mm_lo``/``mm_hi`` (P,) the min/max limits; the dependent rules as
    arrays (target ``t``, driver ``d``, range ``rlo``..``rhi``, ``zero`` and
    ``span = zero_at - full_at``). Clip to the box; then clip to the box the
    dependent limits at the clipped pose imply (intersected with min/max).
    """
    F = x.shape[0]
    P = b.shape[0]
    y = np.empty(F)
    for i in range(F):
        y[i] = min(max(x[i], lo_free[i]), hi_free[i])
    if t.shape[0] == 0:
        return y
    full = b.copy()
    for j in range(P):
        if col[j] >= 0:
            full[j] += coef[j] * y[col[j]]
    lo = mm_lo.copy()
    hi = mm_hi.copy()
    for k in range(t.shape[0]):
        sc = min(max((zero[k] - full[d[k]]) / span[k], 0.0), 1.0)
        lo[t[k]] = max(lo[t[k]], sc * rlo[k])
        hi[t[k]] = min(hi[t[k]], sc * rhi[k])
    flo = np.full(F, -np.inf)
    fhi = np.full(F, np.inf)
    for j in range(P):
        c = col[j]
        if c < 0:
            continue
        u = (lo[j] - b[j]) / coef[j]
        v = (hi[j] - b[j]) / coef[j]
        if coef[j] < 0.0:
            u, v = v, u
        flo[c] = max(flo[c], u)
        fhi[c] = min(fhi[c], v)
    for c in range(F):
        if flo[c] > fhi[c]:
            flo[c] = fhi[c] = 0.5 * (flo[c] + fhi[c])
        y[c] = min(max(y[c], flo[c]), fhi[c])
    return y
