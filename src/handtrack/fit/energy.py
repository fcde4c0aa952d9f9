"""The fitting energy as a sum of least-squares terms (report 4).

Each term adds residual rows ``r`` (shape (m,)) and their Jacobian ``J``
(shape (m, P)) with respect to the FULL model parameters; an
:class:`Objective` stacks weighted terms into one least-squares system, so a
new term (a prior, a temporal smoothness term, ...) is one more class with a
``residuals(model, state) -> (r, J)`` method, touching none of the others.

The two terms of the report:

* :class:`CloudToModel` -- ``E1``: the metaball distance ``d(X_i, a)`` of every
  cloud point to the model's surface.
* :class:`ModelToCloud` -- ``E2``: points sampled on the model's surface (fixed
  to their bones) pulled toward the cloud by a distance field
  (:mod:`handtrack.fit.distance_map`). Only the points a camera at the
  viewpoint could see may be kept (:func:`visible_samples`).

Weights and normalisation
-------------------------
The report's ``F2 = K E1 + (1 - K) E2`` sums over very different point counts
(10 000 cloud points against a few hundred model points), so ``K`` would have
to change with them. Here each term's sum is divided by its number of rows:
``F = sum_k w_k * mean_i rho(r_ki)`` -- with ``w = (K, 1 - K)`` this is
``K * mean(d1^2) + (1 - K) * mean(d2^2)``, in mm^2, whatever the counts. The
stacked residuals are ``sqrt(w_k / n_k) * r_k`` so ``|r|^2 = F``.

Normal equations
----------------
The solver needs only ``J^T J`` and ``J^T r``. :meth:`Objective.normal_equations`
sums them term by term: a term with a ``normal_equations(model, state,
scale)`` method gives its own (E1 and E2 do, from compiled kernels, without
forming their Jacobians: each point adds only the columns of the bones that
move it); for any other term (the temporal prior) they come from its
``residuals``.

Robust loss
-----------
With ``robust_mm=c`` a term's squared residuals become Huber's
``rho(r) = r^2`` for ``|r| <= c`` and ``2 c |r| - c^2`` beyond; the solver
still sees plain least squares with residual ``sign(r) sqrt(rho(r))`` and
Jacobian ``rho'(r) / (2 sqrt(rho)) * J`` (a square-root, IRLS-style weight
recomputed at every evaluation), whose gradient is exactly that of
``sum rho / 2``.
"""

from __future__ import annotations

import math
from typing import NamedTuple, Protocol, Sequence

import numpy as np
from numba import njit

from handtrack.camera.projection import depth_in_camera, project
from handtrack.cloud.nearest import nearest_kernel
from handtrack.model.kernels import attached_normal, attached_points


class SurfaceSamples(NamedTuple):
    """Points on the model's surface, each fixed to a bone (the E2 term's model points).

    Attributes
    ----------
    local : ndarray, shape (M, 3)
        Positions in the rest hand frame (mm), for ``model.attached_points``.
    bones : ndarray of int, shape (M,)
        The bone each point is fixed to.
    normals : ndarray, shape (M, 3)
        Outward unit normals in the rest frame of their bone (the world
        normal at a pose is ``Rb[bone] @ normal``).
    """

    local: np.ndarray
    bones: np.ndarray
    normals: np.ndarray


def huber(r: np.ndarray, J: np.ndarray | None, scale: float):
    """Square-root Huber residuals: ``r' = sign(r) sqrt(rho(r))`` and ``J'``.

    Parameters
    ----------
    r : ndarray, shape (m,)
    J : ndarray, shape (m, P), or None
        Modified in place (rows of the outliers) when given.
    scale : float
        Huber's ``c`` (mm): quadratic below, linear above.

    Returns
    -------
    r2 : ndarray, shape (m,)
        ``r2 ** 2 = rho(r)``.
    J2 : ndarray or None
    """
    a = np.abs(r)
    out = a > scale
    if not out.any():
        return r, J
    r2 = r.copy()
    s = np.sqrt(2.0 * scale * a[out] - scale * scale)
    r2[out] = np.sign(r[out]) * s
    if J is not None:
        J[out] *= (scale / s)[:, None]
    return r2, J


class Term(Protocol):
    """What the :class:`Objective` needs from an energy term."""

    name: str

    def residuals(self, model, state, jacobian: bool = True):
        """Residuals (m,) in mm and, when asked, their Jacobian (m, P) wrt the full params."""
        ...


class CloudToModel:
    """E1: the signed distance of every cloud point to the model (report 4, ``F1``).

    Parameters
    ----------
    points : array_like, shape (N, 3)
        The cloud (mm).
    robust_mm : float, optional
        Huber scale (mm); None for plain squares.
    """

    name = "e1"

    def __init__(self, points, robust_mm: float | None = None):
        self.points = np.ascontiguousarray(np.asarray(points, dtype=np.float64).reshape(-1, 3))
        self.robust_mm = robust_mm

    def __len__(self) -> int:
        return self.points.shape[0]

    def residuals(self, model, state, jacobian: bool = True):
        """``d(X_i, a)`` (N,) and ``dd/da`` (N, P)."""
        if jacobian:
            r, _, J = model.distance_and_jacobian(self.points, state)
        else:
            r, J = model.distance(self.points, state), None
        if self.robust_mm is not None:
            r, J = huber(r, J, self.robust_mm)
        return r, J

    def normal_equations(self, model, state, scale: float = 1.0):
        """Rows ``scale * r`` (N,) and their ``J^T J`` (P, P), ``J^T r`` (P,), no (N, P) array."""
        _, H, b, r = model.distance_normal_equations(self.points, state, self.robust_mm, scale)
        return r, H, b


class ModelToCloud:
    """E2: the distance from points on the model's surface to the cloud.

    Parameters
    ----------
    samples : SurfaceSamples
        Model points fixed to bones (see
        :func:`handtrack.fit.frame.model_surface_samples`).
    field : callable
        ``field(X) -> (d (M,), grad (M, 3))``: distance to the cloud (and,
        optionally, ``field.distance(X)`` for the distances alone), e.g. a
        :class:`~handtrack.fit.distance_map.DistanceMap` or
        :class:`~handtrack.fit.distance_map.NearestCloudPoint`.
    mask : ndarray of bool, shape (M,), optional
        The samples that count (e.g. those visible); all when None.
    robust_mm : float, optional
        Huber scale (mm); None for plain squares.
    """

    name = "e2"

    def __init__(self, samples: SurfaceSamples, field, mask=None, robust_mm: float | None = None):
        self.samples = samples
        self.field = field
        self.robust_mm = robust_mm
        self.set_mask(mask)

    def set_mask(self, mask) -> None:
        """Choose the samples that count (all when None)."""
        local, bones, _ = self.samples
        self.mask = (np.ones(local.shape[0], dtype=bool) if mask is None
                     else np.asarray(mask, dtype=bool).copy())
        if mask is None:
            self._local = np.ascontiguousarray(local)
            self._bones = np.ascontiguousarray(bones, dtype=np.int64)
        else:
            mask = np.asarray(mask, dtype=bool)
            self._local = np.ascontiguousarray(local[mask])
            self._bones = np.ascontiguousarray(bones[mask], dtype=np.int64)

    def __len__(self) -> int:
        return self._local.shape[0]

    def residuals(self, model, state, jacobian: bool = True):
        """Distance to the cloud (M,) of each counted sample and its Jacobian (M, P)."""
        if len(self) == 0:
            return np.zeros(0), np.zeros((0, model.n_params)) if jacobian else None
        if jacobian:
            X, JX = model.attached_points(self._local, self._bones, state, jacobian=True)
            r, grad = self.field(X)
            J = np.einsum("mi,mip->mp", grad, JX)
        else:
            X = model.attached_points(self._local, self._bones, state)
            # the distances alone where the field has a cheaper way to them
            dist = getattr(self.field, "distance", None)
            r = dist(X) if dist is not None else self.field(X)[0]
            J = None
        if self.robust_mm is not None:
            r, J = huber(r, J, self.robust_mm)
        return r, J

    def normal_equations(self, model, state, scale: float = 1.0):
        """Rows ``scale * r`` (M,) and their ``J^T J`` (P, P), ``J^T r`` (P,), no (M, P) array."""
        P = model.n_params
        if len(self) == 0:
            return np.zeros(0), np.zeros((P, P)), np.zeros(P)
        grid = getattr(self.field, "grid", None)
        if grid is not None:  # the nearest cloud point: one compiled pass
            H = np.zeros((P, P))
            b = np.zeros(P)
            r = np.empty(len(self))
            c = float(self.robust_mm) if self.robust_mm is not None else 0.0
            _nearest_normal(self._local, self._bones, model.attached_arrays(state), grid.arrays,
                            c, float(scale), H, b, r)
            return r, H, b
        X = model.attached_points(self._local, self._bones, state)
        d, grad = self.field(X)
        return model.attached_normal_equations(X, self._bones, state, grad, d, self.robust_mm,
                                               scale)


@njit(cache=True, nogil=True)
def _nearest_normal(local, bones, attached, grid, c, s, H, b, r):
    """E2 with the nearest cloud point: attached points, nearest points, normal equations."""
    bone_origin, Rb, cb, bone_params, tw = attached
    X = attached_points(local, bones, bone_origin, Rb, cb)
    M = X.shape[0]
    d = np.empty(M)
    idx = np.empty(M, dtype=np.int64)
    g = np.empty((M, 3))
    nearest_kernel(X, grid, d, idx, g)
    attached_normal(X, g, d, bones, bone_params, tw, c, s, H, b, r)


@njit(cache=True, fastmath=True, nogil=True)
def _visible(X, bones, Rb, normals, V, C, A, H, tol, occlusion):
    """Which points face the viewpoint and, with ``occlusion``, are hidden by no ellipsoid.

    Facing: the outward normal ``Rb[bone] @ n`` points toward ``V``. Hidden:
    the segment ``V -> X`` enters an ellipsoid more than ``tol`` before ``X``;
    each ellipsoid is the unit sphere in its frame ``p = A (P - C) / H``
    (``A`` world -> local), so the line of sight ``V + t u`` (``|u| = 1``)
    enters it at the smaller root of ``|o + t d|^2 = 1``.
    """
    M = X.shape[0]
    E = C.shape[0]
    out = np.zeros(M, dtype=np.bool_)
    for m in range(M):
        R = Rb[bones[m]]
        s = 0.0
        for i in range(3):
            ni = R[i, 0] * normals[m, 0] + R[i, 1] * normals[m, 1] + R[i, 2] * normals[m, 2]
            s += ni * (X[m, i] - V[i])
        if not s < 0.0:
            continue
        out[m] = True
        if not occlusion:
            continue
        u0 = X[m, 0] - V[0]
        u1 = X[m, 1] - V[1]
        u2 = X[m, 2] - V[2]
        tX = math.sqrt(u0 * u0 + u1 * u1 + u2 * u2)
        if tX == 0.0:
            continue
        u0 /= tX
        u1 /= tX
        u2 /= tX
        for e in range(E):
            qa = 0.0
            qb = 0.0
            qc = -1.0
            for k in range(3):
                w0 = A[e, k, 0]
                w1 = A[e, k, 1]
                w2 = A[e, k, 2]
                o = (w0 * (V[0] - C[e, 0]) + w1 * (V[1] - C[e, 1])
                     + w2 * (V[2] - C[e, 2])) / H[e, k]
                d = (w0 * u0 + w1 * u1 + w2 * u2) / H[e, k]
                qa += d * d
                qb += d * o
                qc += o * o
            disc = qb * qb - qa * qc
            if disc <= 0.0:
                continue
            t_in = (-qb - math.sqrt(disc)) / qa
            if 0.0 < t_in < tX - tol:
                out[m] = False
                break
    return out


#: With a sensor's frustum, E2 leaves out the model points this close to the image's
#: border (pixels): a depth image's last rows and columns are often holes.
FRUSTUM_BORDER_PX = 4.0


def in_view(camera, X, margin_px: float = 0.0) -> np.ndarray:
    """Which world points a camera's image holds (in front of it, inside its pixels).

    Parameters
    ----------
    camera : Camera or DepthCamera
        A calibrated camera (projected with its distortion,
        :func:`handtrack.camera.projection.project`), or a depth sensor (its
        pinhole, ``DepthCamera.camera()``).
    X : array_like, shape (N, 3)
        World points (mm).
    margin_px : float
        Also count points this many pixels outside the image (negative: only
        those this far inside it).

    Returns
    -------
    ndarray of bool, shape (N,)
    """
    cam = camera if hasattr(camera, "image_size") else camera.camera()
    X = np.asarray(X, dtype=float).reshape(-1, 3)
    front = depth_in_camera(X, cam) > 1e-6
    uv = np.full((len(X), 2), np.nan)
    if front.any():
        uv[front] = project(X[front], cam)
    w, h = cam.image_size
    m = float(margin_px)
    with np.errstate(invalid="ignore"):
        return (front & (uv[:, 0] >= -0.5 - m) & (uv[:, 0] <= w - 0.5 + m)
                & (uv[:, 1] >= -0.5 - m) & (uv[:, 1] <= h - 0.5 + m))


def visible_samples(model, state, samples: SurfaceSamples, viewpoint, mode: str = "occlusion",
                    tol_mm: float = 2.0, min_views: int | None = None,
                    frustum=None) -> np.ndarray:
    """Which model samples a camera at ``viewpoint`` (or a rig of them) could see.

    Parameters
    ----------
    model : HandModel
    state : PoseState or array_like
        The pose.
    samples : SurfaceSamples
    viewpoint : array_like, shape (3,), (V, 3) or (K, 2, 3)
        The camera centre (mm, world); or the centres of a rig's ``V``
        cameras: a sample then counts when at least ``min_views`` of them see
        it (a stereo cloud holds only what two cameras saw); or the centres
        of the two cameras of each of ``K`` stereo pairs: a sample counts
        when both cameras of some pair see it (``min_views`` unused).
    mode : {'none', 'normal', 'occlusion'}
        ``'none'``: all; ``'normal'``: those whose outward normal faces the
        viewpoint (``n . (V - X) > 0``); ``'occlusion'``: of those, the ones
        whose line of sight enters no ellipsoid of the model more than
        ``tol_mm`` before reaching them (the model's own parts hiding it).
    tol_mm : float
        Slack of the occlusion test along the ray (mm): the blend makes the
        surface bulge a little past the ellipsoids.
    min_views : int or None
        With several viewpoints, how many must see a sample (None: two, or
        the one: a point is triangulated from two views; 1: any).
    frustum : Camera or DepthCamera, optional
        The sensor whose image made the cloud: only the samples inside its
        image count (:func:`in_view`). A hand partly out of the image has
        no points there, and without this the fit folds the fingers that
        leave it (E2 asks for cloud points along them).

    Returns
    -------
    mask : ndarray of bool, shape (M,)
    """
    local, bones, normals = samples
    M = local.shape[0]
    if M == 0 or (mode == "none" and frustum is None):
        return np.ones(M, dtype=bool)
    if mode == "none":
        return in_view(frustum, model.attached_points(local, bones, model.pose(state)),
                       margin_px=-FRUSTUM_BORDER_PX)
    if mode not in ("normal", "occlusion"):
        raise ValueError(f"unknown visibility mode {mode!r}: expected 'none', 'normal' or "
                         "'occlusion'")
    V = np.asarray(viewpoint, dtype=np.float64)
    pairs = V.ndim == 3
    if V.ndim == 1:
        V = V.reshape(1, 3)
    if pairs and (V.shape[1:] != (2, 3) or V.shape[0] == 0):
        raise ValueError(f"stereo pairs' viewpoints must have shape (K, 2, 3), got {V.shape}")
    if not pairs and (V.ndim != 2 or V.shape[1] != 3 or V.shape[0] == 0):
        raise ValueError(f"viewpoint must have shape (3,), (V, 3) or (K, 2, 3), got {V.shape}")
    # each camera once; a pair's cameras by index into them
    cams, index = np.unique(V.reshape(-1, 3), axis=0, return_inverse=True)
    index = index.reshape(V.shape[:-1])
    if not pairs:
        need = min(2, V.shape[0]) if min_views is None else int(min_views)
        if not 1 <= need <= V.shape[0]:
            raise ValueError(f"min_views must be in [1, {V.shape[0]}], got {min_views}")
    st = model.pose(state)
    X = model.attached_points(local, bones, st)
    b = np.ascontiguousarray(bones, dtype=np.int64)
    n = np.ascontiguousarray(normals, dtype=np.float64)
    seen = [_visible(X, b, st.Rb, n, np.ascontiguousarray(v), st.centers, st.world_to_local,
                     model.arch.ell_half, float(tol_mm), mode == "occlusion") for v in cams]
    if pairs:
        out = np.zeros(M, dtype=bool)
        for i, j in index:
            out |= seen[i] & seen[j]
    else:
        count = np.zeros(M, dtype=np.int64)
        for v in index:
            count += seen[v]
        out = count >= need
    if frustum is not None:  # the same attached points: only those inside the image
        out &= in_view(frustum, X, margin_px=-FRUSTUM_BORDER_PX)
    return out


class Objective:
    """Weighted terms stacked into one least-squares system.

    Parameters
    ----------
    terms : sequence of Term
    weights : sequence of float
        One per term, >= 0.
    normalise : bool
        Divide each term's sum of squares by its number of rows (see the
        module's notes), so ``F = sum_k w_k mean(r_k^2)``.
    """

    def __init__(self, terms: Sequence[Term], weights: Sequence[float], normalise: bool = True):
        if len(terms) != len(weights):
            raise ValueError("one weight per term")
        if any(w < 0 for w in weights):
            raise ValueError("weights must be >= 0")
        self.terms = list(terms)
        self.weights = [float(w) for w in weights]
        self.normalise = normalise

    def residuals(self, model, params, jacobian: bool = True):
        """Stacked scaled residuals (m,) and Jacobian (m, P) wrt the full params.

        ``|r|^2`` is the energy ``F``.
        """
        st = model.pose(params)
        rs, Js = [], []
        for term, w in zip(self.terms, self.weights, strict=True):
            if w == 0.0:
                continue
            r, J = term.residuals(model, st, jacobian=jacobian)
            n = r.shape[0]
            if n == 0:
                continue
            s = self._scale(w, n)
            rs.append(r * s)
            if jacobian:
                J *= s
                Js.append(J)
        if not rs:
            return np.zeros(0), (np.zeros((0, model.n_params)) if jacobian else None)
        r = rs[0] if len(rs) == 1 else np.concatenate(rs)
        if not jacobian:
            return r, None
        J = Js[0] if len(Js) == 1 else np.concatenate(Js, axis=0)
        return r, J

    def _scale(self, w, n):
        return math.sqrt(w / n) if self.normalise else math.sqrt(w)

    def normal_equations(self, model, params, term_diags: dict | None = None):
        """Stacked scaled residuals (m,) and the normal equations ``J^T J`` (P, P), ``J^T r`` (P,).

        The same numbers as forming :meth:`residuals`' Jacobian and
        multiplying; terms with their own ``normal_equations`` skip the
        Jacobian. ``term_diags``, a dict, when given receives each term's
        (weighted) diagonal of ``J^T J``, (P,), under its ``name``: how much
        that term's data say of each parameter.
        """
        st = model.pose(params)
        P = model.n_params
        rs = []
        H = np.zeros((P, P))
        b = np.zeros(P)
        for term, w in zip(self.terms, self.weights, strict=True):
            if w == 0.0 or len(term) == 0:
                continue
            s = self._scale(w, len(term))
            if hasattr(term, "normal_equations"):
                r, Ht, bt = term.normal_equations(model, st, s)
            else:
                r, J = term.residuals(model, st, jacobian=True)
                r = r * s
                J = J * s
                Ht, bt = J.T @ J, J.T @ r
            H += Ht
            b += bt
            if term_diags is not None:
                term_diags[term.name] = term_diags.get(term.name, 0.0) + np.diag(Ht)
            rs.append(r)
        r = np.concatenate(rs) if len(rs) > 1 else (rs[0] if rs else np.zeros(0))
        return r, H, b

    def energies_from_residuals(self, r) -> dict:
        """Per-term means (mm^2) and ``'total'`` from the stacked residuals of :meth:`residuals`.

        Terms of weight 0 (absent from ``r``) are reported as NaN.
        """
        out = {}
        total = 0.0
        off = 0
        for term, w in zip(self.terms, self.weights, strict=True):
            if w == 0.0:
                out[term.name] = float("nan")
                continue
            n = len(term)
            block = r[off:off + n]
            off += n
            ss = float(block @ block) / w  # undo the weight: sum (or mean) of rho
            out[term.name] = ss
            total += w * ss
        out["total"] = total
        return out

    def energies(self, model, params) -> dict:
        """Each term's mean (robustified) squared residual (mm^2), by name, and ``'total'``.

        ``total = sum_k w_k * mean_k`` (with ``normalise``; else the weighted sums).
        """
        st = model.pose(params)
        out = {}
        total = 0.0
        for term, w in zip(self.terms, self.weights, strict=True):
            r, _ = term.residuals(model, st, jacobian=False)
            ss = float(r @ r)
            n = r.shape[0]
            mean = ss / n if n else 0.0
            out[term.name] = mean if self.normalise else ss
            total += w * out[term.name]
        out["total"] = total
        return out
