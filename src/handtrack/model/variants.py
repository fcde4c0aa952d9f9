"""The model variants the tracker fits: 26, 21, 18 DOF on the full hand, 9 and 6 simplified.

A variant is a hand model plus the free parameters the fitter moves, tied to
the model's own parameters by ``full = A @ free + b`` (report 3.4-3.5):

====  ===========================  ======================================
name  model                        free parameters
====  ===========================  ======================================
'26'  full (16 ellipsoids)         all 26 (``A = I``)
'21'  full                         DIP = 2/3 PIP, thumb IP = k thumb MCP
'18'  full                         also ``[A_i, A_m, A_r, A_l] = c * spread``
'9'   glove (3 ellipsoids)         its 9 (``A = I``)
'6'   single ellipsoid             its 6 (``A = I``)
====  ===========================  ======================================

>>> from handtrack.io.hand_file import default_hand
>>> v = make_variant("21", default_hand())
>>> free = v.project(v.from_full(v.model.zero_pose(translation=(0, 0, 400))))
>>> d, grad, jac = v.distance_and_jacobian(points, free)   # doctest: +SKIP
>>> jac.shape                                                # doctest: +SKIP
(N, 21)

:func:`glove_to_full` and :func:`single_to_full` give the full 26-parameter
pose a simplified model's pose stands for (the tracker initialises
6 -> 9 -> 26 with them).
"""

from __future__ import annotations

import numpy as np

from handtrack.model.constraints import (
    ABD_FULL_DEG,
    ABD_ZERO_DEG,
    DIP_PIP_RATIO,
    SPREAD_COEFFS,
    THUMB_IP_MCP_RATIO,
    DependentLimits,
    LinearCoupling,
    MinMaxConstraint,
    project_free,
)
from handtrack.model.hand import FINGERS, HandMeasurements
from handtrack.model.hand_model import HandModel
from handtrack.model.skeleton import DEFAULT_BLEND_MM, PARAM_INDEX, PARAM_NAMES

VARIANT_NAMES = ("26", "21", "18", "9", "6")

__all__ = ["VARIANT_NAMES", "ModelVariant", "glove_to_full", "make_variant", "single_to_full"]


class ModelVariant:
    """A hand model with its free parameters and constraints.

    Parameters
    ----------
    name : str
        One of :data:`VARIANT_NAMES`.
    model : HandModel
    coupling : LinearCoupling
        ``full = A @ free + b`` from the free parameters to the model's
        ``model.n_params`` parameters.
    minmax : MinMaxConstraint, optional
        Limits of the model's parameters; default ``model.lower/upper``.
    dependent : DependentLimits, optional
        Limits depending on other parameters, applied after ``minmax``.

    Attributes
    ----------
    name, model, coupling, minmax, dependent
    A : ndarray, shape (P, n_free)
    b : ndarray, shape (P,)
    lower_free, upper_free : ndarray, shape (n_free,)
        The box on the free parameters implied by the min/max limits of the
        full parameters they drive (``+-inf`` where free).
    """

    def __init__(self, name: str, model: HandModel, coupling: LinearCoupling,
                 minmax: MinMaxConstraint | None = None,
                 dependent: DependentLimits | None = None):
        if coupling.n_full != model.n_params:
            raise ValueError(f"coupling drives {coupling.n_full} parameters, the model has "
                             f"{model.n_params}")
        self.name = str(name)
        self.model = model
        self.coupling = coupling
        self.minmax = minmax if minmax is not None else MinMaxConstraint(model.lower,
                                                                         model.upper)
        self.dependent = dependent
        self.lower_free, self.upper_free = coupling.implied_box(self.minmax.lower,
                                                                self.minmax.upper)
        self._project_args = None

    def __repr__(self) -> str:
        return f"ModelVariant({self.name!r}, n_free={self.n_free})"

    # -- description ---------------------------------------------------------
    @property
    def n_free(self) -> int:
        return self.coupling.n_free

    @property
    def free_names(self) -> tuple:
        return self.coupling.free_names

    @property
    def A(self) -> np.ndarray:
        return self.coupling.A

    @property
    def b(self) -> np.ndarray:
        return self.coupling.b

    def zero_free(self, translation=(0.0, 0.0, 0.0), rotvec=(0.0, 0.0, 0.0)) -> np.ndarray:
        """Free parameters of the flat open hand at a global pose, shape (n_free,)."""
        return self.from_full(self.model.zero_pose(translation, rotvec))

    # -- maps --------------------------------------------------------------
    def to_full(self, free) -> np.ndarray:
        """The model's parameters, ``A @ free + b``: (..., n_free) -> (..., P)."""
        return self.coupling.to_full(free)

    def from_full(self, full) -> np.ndarray:
        """Free parameters closest to ``full`` in least squares: (..., P) -> (..., n_free).

        Exact (``to_full(from_full(x)) == x``) when ``x`` satisfies the coupling.
        """
        return self.coupling.from_full(full)

    def jacobian_full_to_free(self, J_full) -> np.ndarray:
        """A Jacobian in the model's parameters (..., P) in the free ones: ``J_full @ A``."""
        return np.asarray(J_full) @ self.A

    # -- constraints ---------------------------------------------------------
    def project(self, free) -> np.ndarray:
        """The nearest valid free parameters (report 3.4), shape (n_free,).

        First the min/max limits (a clip to :attr:`lower_free`/:attr:`upper_free`,
        which keeps every full parameter a free one drives within its
        limits), then the dependent limits at the clipped pose (a clip of the
        free parameters to the box the current dependent limits imply). For
        ``A = I`` this is exactly: clip to min/max, then clip each dependent
        target to its range. The result satisfies both kinds of limits on
        every full parameter.
        """
        x = np.ascontiguousarray(free, dtype=np.float64).reshape(self.n_free)
        if self._project_args is None:  # the constraints as arrays, once (runs every LM step)
            A = self.coupling.A
            col = np.full(A.shape[0], -1, dtype=np.int64)
            coef = np.ones(A.shape[0])
            rows, cols = np.nonzero(A)
            col[rows], coef[rows] = cols, A[rows, cols]
            dep = self.dependent
            if dep is None:
                rules = (np.zeros(0, np.int64), np.zeros(0, np.int64)) + (np.zeros(0),) * 4
            else:
                rules = dep.rule_arrays
            self._project_args = (np.ascontiguousarray(self.lower_free, dtype=np.float64),
                                  np.ascontiguousarray(self.upper_free, dtype=np.float64),
                                  col, coef, np.ascontiguousarray(self.coupling.b),
                                  np.ascontiguousarray(self.minmax.lower, dtype=np.float64),
                                  np.ascontiguousarray(self.minmax.upper, dtype=np.float64),
                                  *rules)
        return project_free(x, *self._project_args)

    def satisfied(self, free, tol: float = 1e-9) -> bool:
        """True when the full pose of ``free`` is within every limit (to ``tol``)."""
        full = self.to_full(free)
        ok = self.minmax.satisfied(full, tol)
        if self.dependent is not None:
            ok = ok and self.dependent.satisfied(full, tol)
        return ok

    # -- evaluation in the free parameters -----------------------------------
    def distance(self, points, free) -> np.ndarray:
        """Metaball distance (N,) of ``points`` (N, 3) to the model at ``free``."""
        return self.model.distance(points, self.to_full(free))

    def distance_and_jacobian(self, points, free):
        """Distance (N,), gradient in X (N, 3) and Jacobian in the free parameters (N, n_free)."""
        d, g, J = self.model.distance_and_jacobian(points, self.to_full(free))
        return d, g, J @ self.A

    def joints(self, free) -> np.ndarray:
        """The 21 joints (21, 3) at ``free``."""
        return self.model.joints(self.to_full(free))

    def joints_and_jacobian(self, free):
        """The 21 joints (21, 3) and their Jacobian in the free parameters (21, 3, n_free)."""
        X, J = self.model.joints_and_jacobian(self.to_full(free))
        return X, J @ self.A


def make_variant(name: str, hand: HandMeasurements, *, model: HandModel | None = None,
                 blend: float = DEFAULT_BLEND_MM, limits=None,
                 dip_ratio: float = DIP_PIP_RATIO,
                 thumb_ip_ratio: float = THUMB_IP_MCP_RATIO,
                 spread_coeffs=SPREAD_COEFFS, dependent: bool = True,
                 abd_full_deg: float = ABD_FULL_DEG,
                 abd_zero_deg: float = ABD_ZERO_DEG,
                 palm_ellipsoids: int = 1) -> ModelVariant:
    """Build a variant of :data:`VARIANT_NAMES` for ``hand``.

    Parameters
    ----------
    name : {'26', '21', '18', '9', '6'}
    hand : HandMeasurements
    model : HandModel, optional
        Reuse an existing model of the right kind (full for 26/21/18, glove
        for 9, single for 6) instead of building one.
    blend : float
        Metaball blend scale (mm) of a model built here.
    limits : (lower, upper), optional
        Min/max limits of the model's parameters; default the model's.
    dip_ratio, thumb_ip_ratio : float
        The '21'/'18' couplings (see :mod:`handtrack.model.constraints`).
    spread_coeffs : sequence of 4 floats
        ``c`` of the '18' abduction coupling (index, middle, ring, little).
    dependent : bool
        Apply the abduction-vs-flexion limits (full-hand variants).
    abd_full_deg, abd_zero_deg : float
        Their law: full range up to ``abd_full_deg`` of MCP flexion, none from
        ``abd_zero_deg`` (linear in between).
    palm_ellipsoids : {1, 3}
        The palm of a full model built here (:func:`handtrack.model.skeleton.build_full_model`).
    """
    name = str(name)
    if name not in VARIANT_NAMES:
        raise ValueError(f"unknown model variant {name!r}; expected one of "
                         f"{', '.join(VARIANT_NAMES)}")
    if name in ("9", "6"):
        kind = "glove" if name == "9" else "single"
        if model is None:
            model = getattr(HandModel, kind)(hand, blend=blend)
        if model.n_params != int(name):
            raise ValueError(f"variant {name} needs the {kind} model ({name} parameters), "
                             f"got one with {model.n_params}")
        lo, hi = (model.lower, model.upper) if limits is None else limits
        return ModelVariant(name, model, LinearCoupling.identity(model.param_names),
                            MinMaxConstraint(lo, hi))
    if model is None:
        model = HandModel.full(hand, blend=blend, palm_ellipsoids=palm_ellipsoids)
    if model.n_params != len(PARAM_NAMES):
        raise ValueError(f"variant {name} needs the full model (26 parameters), got one with "
                         f"{model.n_params}")
    lo, hi = (model.lower, model.upper) if limits is None else limits
    minmax = MinMaxConstraint(lo, hi)
    if name == "26":
        coupling = LinearCoupling.identity(model.param_names)
    elif name == "21":
        coupling = LinearCoupling.dip_pip(model.param_names, dip_ratio, thumb_ip_ratio)
    else:
        coupling = LinearCoupling.dip_pip_spread(model.param_names, spread_coeffs, dip_ratio,
                                                 thumb_ip_ratio)
    dep = (DependentLimits.abduction_vs_flexion(minmax.lower, minmax.upper, model.param_names,
                                                abd_full_deg, abd_zero_deg)
           if dependent else None)
    return ModelVariant(name, model, coupling, minmax, dep)


def single_to_full(params6) -> np.ndarray:
    """The full pose (26,) a single-ellipsoid pose (6,) stands for: same global pose, angles 0."""
    p = np.asarray(params6, dtype=float).reshape(-1)
    if p.shape[0] < 6:
        raise ValueError("need at least the 6 global parameters")
    full = np.zeros(len(PARAM_NAMES))
    full[:6] = p[:6]
    return full


def glove_to_full(params9) -> np.ndarray:
    """The full pose (26,) a glove pose (9,) stands for.

    Same global pose; each finger's MCP flexion = ``fingers_flex``, its PIP,
    DIP and abduction 0; the thumb's CMC flexion and abduction = the glove's
    ``thumb_flex`` and ``thumb_abd``, its MCP and IP 0.
    """
    p = np.asarray(params9, dtype=float).reshape(-1)
    if p.shape[0] != 9:
        raise ValueError(f"a glove pose has 9 parameters, got {p.shape[0]}")
    full = single_to_full(p[:6])
    for f in FINGERS:
        full[PARAM_INDEX[f"{f}_mcp_flex"]] = p[6]
    full[PARAM_INDEX["thumb_cmc_flex"]] = p[7]
    full[PARAM_INDEX["thumb_cmc_abd"]] = p[8]
    return full
