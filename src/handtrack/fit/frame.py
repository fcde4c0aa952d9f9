"""Fit the hand model to one frame's cloud (report 4).

``fit_frame`` minimises ``F = K E1 + (1 - K) E2`` (per-point means, see
:mod:`handtrack.fit.energy`) over a model variant's free parameters with our
Levenberg-Marquardt (:mod:`handtrack.fit.lm`), starting from a given pose
(the previous frame's result when tracking). The variant maps free to full
parameters linearly, ``full = A free + b``, so ``J_free = J_full A`` and the
solver's normal equations are ``A^T (J^T J) A``, ``A^T J^T r`` (each term
sums its own, :meth:`handtrack.fit.energy.Objective.normal_equations`,
without forming the Jacobian); the variant's ``project`` (min/max and
dependent limits) runs after every step, and the global rotation vector is
re-wrapped into ``|r| <= pi``.

>>> samples = model_surface_samples(model, a0)          # once per sequence
>>> res = fit_frame(variant, cloud, a0, FitSettings(), model_samples=samples)
>>> res.params_full, res.energy, res.iterations, res.time_ms

Defaults, and the measurements behind them
------------------------------------------
From ``benchmarks/bench_fit.py --accuracy`` (synthetic clouds: the model's
visible surface from a camera 400 mm away, 10 000 points, 1 mm noise; mean
joint error over a 30-frame tracking sequence, and over 18 fits from starts
15 mm / 15 deg / 20 deg per joint away):

* ``visibility='occlusion'`` with two passes: tracking 0.58 mm, far starts
  18/18 under 2 mm. ``'normal'`` (back-face test only) 0.60 mm and 12/18,
  ``'none'`` 2.50 mm and 5/18 (the hidden back of the hand is pulled onto
  the cloud); one pass 13/18 (the start's visible set is wrong when the
  start is far).
* ``K=0.8``: K = 0.5 / 0.6 / 0.7 / 0.8 / 0.9 / 1.0 gave tracking 1.05 / 0.85 /
  0.69 / 0.58 / 0.50 / 0.46 mm and far starts 14 / 16 / 18 / 18 / 17 / 16 of
  18 (mean 2.53 / 1.96 / 0.78 / 0.60 / 1.90 / 2.50 mm). E2 costs a little
  accuracy on these complete clouds but keeps the far fits out of wrong
  minima and parts out of empty space (report Fig. 17,
  ``tests/fit/test_energy.py``).
* ``e2_mode='nearest'``: the EDT map (2.5 mm voxels) was as good (0.52 mm,
  18/18) but building it costs 10-40 ms per frame against ~1 ms for a k-d
  tree (0.1 ms for the grid of cells that replaced it).
* ``robust=False``: Huber (10 mm) changed nothing in tracking and lost one far
  start (clouds with outliers may want it).
* ``e1_points=3000``: on the model-shaped clouds E1 on all 10 000 points gains
  only 0.04 mm over 2500 for ~2x the time. On stereo clouds of the synthetic
  hand (denser, with half-occluded gaps) 5000 instead of 2500 once took the
  stereo / depth-camera error ratio from 1.30-1.54 to 1.01-1.39; with the
  tracker of today (pair visibility, SGBM 3-way, region crops) the stereo
  harness (``bench_pipeline.py --harness``) measured 3.46 mm with 5000, 3.41
  with 3000, 3.57 with 2000, and the fit 16.6 / 12.9 / 11.8 ms a frame (the
  depth camera's clouds, ~3000 points, 2.59 / 2.58 mm), with the tracker's
  random subsets; with the subsets chosen by position that followed
  (:func:`handtrack.cloud.subsample.spatial_subset`), 3.57 mm at 3000.
* ``ftol=1e-3`` with ``noise_stop``: final energies within 0.44 % of
  scipy's converged LM (``benchmarks/bench_fit.py`` table 2), 4.6
  evaluations per frame. The noise stop (E2's nearest points make the last
  0.1 % noise: Gauss-Newton predicts gains it does not get) cut 11-evaluation
  plateaus to 5 and, over eight synthetic stereo sequences
  (``open_close``, ``count``, ``mixed``, ``wave``, ``pinch`` with 2 cameras,
  three with 3), took the mean error from 3.99 to 3.83 mm (depth camera 2.83
  either way). A looser ``ftol`` saves about one evaluation but cost
  accuracy: ``2e-3`` 4.12 mm (two-camera ``count`` 4.8 -> 5.9 mm), ``3e-3``
  4.11 mm and the depth camera 2.94.
* ``rigid_iter=0``: tracking does not need it; from far starts 5 rigid steps
  first turned 15/18 into 18/18.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from handtrack.fit.distance_map import make_field
from handtrack.fit.energy import (
    CloudToModel,
    ModelToCloud,
    Objective,
    SurfaceSamples,
    visible_samples,
)
from handtrack.fit.lm import levenberg_marquardt


@dataclass
class FitSettings:
    """Settings of :func:`fit_frame`.

    Attributes
    ----------
    K : float
        Weight of E1 (cloud -> model) against E2 (model -> cloud), in [0, 1].
    max_iter : int
        Cap on LM trial steps per frame.
    ftol : float
        Stop when even an undamped Gauss-Newton step would decrease the
        energy by less than this fraction (the Newton decrement).
    noise_stop : bool
        Also stop at the energy's noise floor: when a step that the
        quadratic model overpredicts (actual < half the predicted decrease),
        or a nearly undamped one, gains less than ``ftol``, or a step that
        could gain at most a few ``ftol`` fails (nearest points and closest
        ellipsoids switching make the last fractions of a per cent noise, not
        progress).
    xtol : float
        Stop when the step (in free parameters) is below this, relative.
    e1_points : int or None
        E1 sums over an evenly strided subset (:func:`strided_subset`) of at
        most this many cloud points (the same subset through the frame's
        iterations); None for all. E2's distance field always uses the whole
        cloud.
    seed : int
        Seed of that subset.
    robust : bool
        Huber loss on both terms (scale ``robust_mm``).
    robust_mm : float
        Huber scale (mm).
    e2_mode : {'edt', 'nearest'}
        E2's distance to the cloud: the voxel distance map (report) or the
        exact nearest cloud point.
    voxel_mm : float
        Voxel edge of the distance map (``'edt'``).
    map_margin_mm : float
        The distance map covers the cloud's box grown by this.
    n_model_points : int
        Number of model surface points of E2 (before visibility).
    sample_spacing_mm : float
        Grid spacing of the marching cubes giving those points.
    visibility : {'none', 'normal', 'occlusion'}
        Which model points count in E2 (see
        :func:`handtrack.fit.energy.visible_samples`), decided once per frame
        at the start pose.
    visibility_passes : int
        Fits per frame: after each but the last, the counted model points are
        chosen again at the result and the fit goes on (>= 1; for starts far
        from the answer, where the start's visible set is wrong). A pass runs
        only when more than ``visibility_change`` of the samples changed.
    visibility_change : float
        See ``visibility_passes`` (a fraction of the model points).
    viewpoint : tuple of 3 float
        The camera centre (world, mm), used when ``fit_frame`` gets none.
    min_views : int or None
        When the viewpoint is a rig of several cameras (shape (V, 3)), a
        model point counts in E2 when at least this many of them see it
        (None: two, as a stereo cloud holds only what two cameras saw; see
        :func:`~handtrack.fit.energy.visible_samples`).
    rigid_iter : int
        Before the full fit, up to this many LM steps on the global pose
        alone (the free parameters that move the hand frame): aligning the
        palm first keeps the fingers out of wrong minima. 0 (the default,
        for tracking, where the start is the previous frame's result) to skip;
        about 5 for starts far from the answer.
    rigid_ftol : float
        ``ftol`` of that first stage.
    damping0 : float
        Initial LM damping.
    """

    K: float = 0.8
    max_iter: int = 10
    ftol: float = 1e-3
    noise_stop: bool = True
    xtol: float = 1e-6
    e1_points: int | None = 3000
    seed: int = 0
    robust: bool = False
    robust_mm: float = 10.0
    e2_mode: str = "nearest"
    voxel_mm: float = 2.5
    map_margin_mm: float = 20.0
    n_model_points: int = 600
    sample_spacing_mm: float = 3.5
    visibility: str = "occlusion"
    visibility_passes: int = 2
    visibility_change: float = 0.02
    viewpoint: tuple = (0.0, 0.0, 0.0)
    min_views: int | None = None
    rigid_iter: int = 0
    rigid_ftol: float = 1e-2
    damping0: float = 1e-3

    def __post_init__(self):
        if not 0.0 <= self.K <= 1.0:
            raise ValueError(f"K must be in [0, 1], got {self.K}")
        if self.e2_mode == "kdtree":  # its former name
            self.e2_mode = "nearest"
        if self.e2_mode not in ("edt", "nearest"):
            raise ValueError(f"e2_mode must be 'edt' or 'nearest', got {self.e2_mode!r}")
        if self.visibility not in ("none", "normal", "occlusion"):
            raise ValueError("visibility must be 'none', 'normal' or 'occlusion', "
                             f"got {self.visibility!r}")
        if self.e1_points is not None and self.e1_points < 1:
            raise ValueError("e1_points must be >= 1 or None")
        if self.visibility_passes < 1:
            raise ValueError("visibility_passes must be >= 1")
        if self.max_iter < 0:
            raise ValueError("max_iter must be >= 0")


@dataclass
class FrameResult:
    """The outcome of :func:`fit_frame`.

    Attributes
    ----------
    params_full : ndarray, shape (P,)
    params_free : ndarray, shape (n_free,)
    energy : float
        ``F = K e1 + (1 - K) e2`` at the result (mm^2).
    e1 : float
        Mean squared (robustified) distance of the E1 cloud points (the
        ``e1_points`` subset) to the model (mm^2).
    e2 : float
        Mean squared distance of the counted model points to the cloud (mm^2);
        NaN when ``K == 1``.
    iterations : int
        LM trial steps.
    time_ms : float
        Wall time of the whole call (distance field included).
    status : str
        Why LM stopped (see :data:`handtrack.fit.lm.STATUS_MESSAGES`).
    n_eval : int
        Energy evaluations.
    n_model_points : int
        Model points counted in E2 (after visibility).
    support : ndarray, shape (P,), or None
        How much the data (E1 and E2, weighted as in the fit) say of each full
        parameter at the result: the diagonal of their ``J^T J``, from the
        fit's last accepted evaluation (no extra evaluation). An angle whose
        segment no point reaches (a thumb tip hidden behind the palm) has a
        support near 0; :class:`handtrack.fit.tracker.Tracker` holds such
        angles (``TrackerSettings.hold``).
    """

    params_full: np.ndarray
    params_free: np.ndarray
    energy: float
    e1: float
    e2: float
    iterations: int
    time_ms: float
    status: str
    n_eval: int = 0
    n_model_points: int = 0
    support: np.ndarray | None = None


def wrap_rotvec(r) -> np.ndarray:
    """The same rotation with ``|r| <= pi``: ``r (1 - 2 pi / |r|)`` when ``|r| > pi``."""
    r = np.asarray(r, dtype=np.float64)
    n = float(np.linalg.norm(r))
    if n <= np.pi:
        return r.copy()
    # r and r (1 - 2 pi k / |r|) are the same rotation; bring the angle into [-pi, pi]
    k = np.floor((n + np.pi) / (2.0 * np.pi))
    return r * (1.0 - 2.0 * np.pi * k / n)


def strided_subset(n: int, k: int, seed: int = 0) -> np.ndarray:
    """``k`` indices spread evenly over ``range(n)`` from a random offset, increasing.

    Every ``n / k``-th point (a systematic sample): as unbiased as a random
    subset for a cloud in any order, and for a cloud in scan order it keeps
    the points spread over the image. The offset, in ``[0, n / k)``, follows
    from ``seed`` (its golden-ratio fraction). A tenth of the cost of
    ``rng.choice(n, k, replace=False)``.
    """
    if k >= n:
        return np.arange(n)
    u = (0.5 + seed * 0.6180339887498949) % 1.0
    return ((np.arange(k) + u) * (n / k)).astype(np.int64)


#: The orientation (rotation vector, rad) the hand is given, at the origin, when its
#: surface points are sampled (:func:`model_surface_samples`): the points are fixed
#: to their bones, so any global pose gives the same ones, and this one lines no axis
#: of the hand up with the marching cubes' grid. The first of six orientations drawn
#: at random for a study (bench_thumb's three pronated stereo sequences, the mean of
#: their mean joint errors): the voxel-even subset gave 4.41-5.05 mm over the six, a
#: random subset 4.83-5.38, each even one better or equal; both with the hand
#: unturned (its palm on a grid plane) 6.88 and 5.19.
SAMPLING_ROTVEC = (0.0, 0.85, -0.78)


def _even_subset(X, faces, n_max: int, seed: int = 0) -> np.ndarray:
    """Indices of ``n_max`` vertices spread evenly over a mesh (all when fewer).

    One vertex per voxel (its first), on a grid whose side is shrunk from
    ``sqrt(area / n_max)`` until at least ``n_max`` voxels hold a vertex; of
    those voxels, in the order of their keys, an evenly strided ``n_max``. The
    grid's offset follows from ``seed`` (its golden-ratio fraction of a voxel).
    """
    if len(X) <= n_max:
        return np.arange(len(X))
    a = X[faces[:, 1]] - X[faces[:, 0]]
    b = X[faces[:, 2]] - X[faces[:, 0]]
    area = 0.5 * float(np.linalg.norm(np.cross(a, b), axis=1).sum())
    side = np.sqrt(max(area, 1e-9) / n_max)
    shift = (seed * 0.6180339887498949) % 1.0
    for _ in range(30):
        keys = np.floor(X / side + shift).astype(np.int64)
        keys -= keys.min(axis=0)
        dims = keys.max(axis=0) + 1
        flat = (keys[:, 0] * dims[1] + keys[:, 1]) * dims[2] + keys[:, 2]  # lexicographic
        _, first = np.unique(flat, return_index=True)  # in the order of the keys
        if len(first) >= n_max:
            break
        side *= 0.98 * np.sqrt(len(first) / n_max)
    else:  # (many vertices in one place: no grid reaches n_max voxels) a strided subset
        return strided_subset(len(X), n_max, seed)
    return np.sort(first[strided_subset(len(first), n_max, seed)])


def model_surface_samples(model, params, spacing_mm: float = 3.5, n_max: int | None = 600,
                          seed: int = 0) -> SurfaceSamples:
    """Points on the model's surface fixed to their bones (the E2 term's model points).

    Marching cubes (``skimage.measure.marching_cubes``) of the model's
    distance on a grid of ``spacing_mm`` around the model at the joint angles
    of ``params``, the hand at the origin turned by :data:`SAMPLING_ROTVEC`
    (the points depend on the angles only), ``n_max`` vertices spread
    evenly over the surface (one per voxel of a grid sized for them: a random
    subset leaves holes and clumps, and the fits of closed hands from stereo
    moved by 1-2 mm with its draw), moved onto the surface by two Newton
    steps, each fixed to the bone of its closest ellipsoid (``model.attach``).
    Build once per sequence and reuse.

    Parameters
    ----------
    model : HandModel
    params : array_like, shape (P,), or PoseState
        The pose of the model when sampling; its first six numbers (the
        global pose) are not used.
    spacing_mm : float
        Grid spacing (mm).
    n_max : int or None
        Keep at most this many points (all when None).
    seed : int
        Offset of the subset's voxel grid.

    Returns
    -------
    SurfaceSamples
        ``(local (M, 3), bones (M,), normals (M, 3))``.
    """
    from handtrack.model.surface import model_surface

    a = np.array(model.pose(params).params, dtype=float)
    a[:3] = 0.0
    a[3:6] = SAMPLING_ROTVEC
    st = model.pose(a)
    X, faces, _ = model_surface(model, st, spacing=spacing_mm)
    if n_max is not None and X.shape[0] > n_max:
        X = X[_even_subset(X, faces, int(n_max), seed)]
    # marching cubes' linear interpolation leaves vertices ~0.2 mm inside a convex
    # surface: Newton steps along the gradient put them on it
    for _ in range(2):
        d, grad, _ = model.distance_and_jacobian(X, st)
        g2 = np.maximum(np.einsum("ij,ij->i", grad, grad), 1e-12)
        X = X - (d / g2)[:, None] * grad
    _, grad, _ = model.distance_and_jacobian(X, st)
    local, bones = model.attach(X, st)
    nw = grad / np.maximum(np.linalg.norm(grad, axis=1, keepdims=True), 1e-12)
    normals = np.einsum("mji,mj->mi", st.Rb[bones], nw)  # Rb^T n
    return SurfaceSamples(local, bones.astype(np.int64), normals)


def build_objective(model, points, start_params, settings: FitSettings,
                    samples: SurfaceSamples | None, viewpoint, extra_terms=(),
                    frustum=None) -> Objective:
    """The objective ``fit_frame`` minimises, for a cloud and a start pose.

    E2's distance field is built here from the cloud, once; the visible model
    points are chosen at ``start_params``.
    """
    s = settings
    robust = s.robust_mm if s.robust else None
    pts = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    sub = pts
    if s.e1_points is not None and pts.shape[0] > s.e1_points:
        sub = np.take(pts, strided_subset(pts.shape[0], s.e1_points, s.seed), axis=0)
    e1 = CloudToModel(sub, robust_mm=robust)
    terms, weights = [e1], [s.K]
    if s.K < 1.0:
        if samples is None:
            samples = model_surface_samples(model, start_params, s.sample_spacing_mm,
                                            s.n_model_points)
        fld = make_field(pts, s.e2_mode, voxel_mm=s.voxel_mm, margin_mm=s.map_margin_mm)
        mask = visible_samples(model, start_params, samples, viewpoint, s.visibility,
                               min_views=s.min_views, frustum=frustum)
        terms.append(ModelToCloud(samples, fld, mask=mask, robust_mm=robust))
        weights.append(1.0 - s.K)
    for term, w in extra_terms:  # more terms (a temporal prior, ...) beside E1 and E2
        terms.append(term)
        weights.append(float(w))
    return Objective(terms, weights)


def fit_frame(variant, points, init_full_params, settings: FitSettings | None = None,
              model_samples: SurfaceSamples | None = None, viewpoint=None,
              extra_terms=(), frustum=None) -> FrameResult:
    """Fit the model to one cloud from a start pose.

    Parameters
    ----------
    variant : ModelVariant
        ``.model`` (a HandModel), ``.A`` (P, n_free), ``.to_full``,
        ``.from_full``, ``.project``, ``.jacobian_full_to_free``.
    points : array_like, shape (N, 3)
        The cloud (world, mm).
    init_full_params : array_like, shape (P,)
        Start pose (full parameters).
    settings : FitSettings, optional
    model_samples : SurfaceSamples, optional
        E2's model points; built at the start pose when None (slow: build once
        per sequence with :func:`model_surface_samples` and pass them).
    viewpoint : array_like, shape (3,), (V, 3) or (K, 2, 3), optional
        Camera centre for E2's visibility, a rig's camera centres, or its
        stereo pairs' (:func:`~handtrack.fit.energy.visible_samples`);
        ``settings.viewpoint`` when None.
    extra_terms : sequence of (term, weight)
        More energy terms (each with ``name``, ``__len__`` and ``residuals``
        like E1's), e.g. :class:`handtrack.fit.prior.TemporalPrior`.
    frustum : Camera or DepthCamera, optional
        The sensor whose image made the cloud: E2 counts only the model
        points inside its image (:func:`~handtrack.fit.energy.in_view`).

    Returns
    -------
    FrameResult
    """
    t0 = time.perf_counter()
    s = settings if settings is not None else FitSettings()
    model = variant.model
    pts = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    if pts.shape[0] == 0:
        raise ValueError("the cloud is empty")
    a0 = np.asarray(init_full_params, dtype=np.float64).reshape(model.n_params)
    vp = s.viewpoint if viewpoint is None else viewpoint
    obj = build_objective(model, pts, a0, s, model_samples, vp, extra_terms, frustum)

    A = np.asarray(variant.A)
    identity = (A.shape[0] == A.shape[1] and np.array_equal(A, np.eye(A.shape[0]))
                and not np.any(variant.b))

    def project(x):
        x = variant.project(x)
        rot = x[3:6] if identity else variant.to_full(x)[3:6]
        if float(rot @ rot) > np.pi * np.pi:
            full = variant.to_full(x)
            full[3:6] = wrap_rotvec(full[3:6])
            x = variant.project(variant.from_full(full))
        return x

    cache = {}
    # the data terms' diagonal at the lowest cost evaluated in this LM pass: LM accepts only
    # steps that lower the cost, so that is its result's (reset with each visibility pass)
    support = {"cost": np.inf, "diag": None}

    def evaluate(x):
        diags = {}
        r, H, g = obj.normal_equations(model, x if identity else variant.to_full(x), diags)
        c = float(r @ r)
        if c < support["cost"]:
            d = diags.get("e1", 0.0) + diags.get("e2", 0.0)
            if np.ndim(d) and np.all(np.isfinite(d)):  # a scalar 0: no data term counted
                support["cost"], support["diag"] = c, d
        return (r, H, g) if identity else (r, A.T @ H @ A, A.T @ g)

    def fun(x):
        # the full stage starts where the rigid stage stopped: reuse that evaluation
        key = np.asarray(x, dtype=np.float64).tobytes()
        if key in cache:
            return cache[key]
        out = evaluate(x)
        best = cache.get("best")
        c = float(out[0] @ out[0])
        cache.clear()
        if best is not None and best[0] < c:
            cache["best"] = best
            cache[best[1]] = best[2]
        else:
            cache["best"] = (c, key, out)
        cache[key] = out
        return out

    x0 = variant.project(variant.from_full(a0))
    n_iter = n_eval = 0
    if s.rigid_iter > 0:
        # stage 1: the global pose alone (free parameters whose columns move tx..rz)
        rigid = np.flatnonzero(np.any(A[:6] != 0.0, axis=0))
        if 0 < rigid.size < x0.size:
            base = x0.copy()

            def expand(z):
                x = base.copy()
                x[rigid] = z
                return x

            def fun_rigid(z):
                r, H, g = fun(expand(z))
                return r, H[np.ix_(rigid, rigid)], g[rigid]

            res1 = levenberg_marquardt(fun_rigid, x0[rigid],
                                       project=lambda z: project(expand(z))[rigid],
                                       max_iter=s.rigid_iter, ftol=s.rigid_ftol, xtol=s.xtol,
                                       damping0=s.damping0, normal=True,
                                       noise_stop=s.noise_stop)
            x0 = expand(res1.x)
            n_iter, n_eval = res1.n_iter, res1.n_eval
    e2 = next((t for t in obj.terms if t.name == "e2"), None)
    mask = e2.mask if e2 is not None else None
    for k in range(s.visibility_passes):
        if k > 0:
            if e2 is None or s.visibility == "none":
                break
            # the counted model points were chosen at the start pose: choose again at the result
            new = visible_samples(model, variant.to_full(x0), e2.samples, vp, s.visibility,
                                  frustum=frustum,
                                  min_views=s.min_views)
            if np.count_nonzero(new != mask) <= s.visibility_change * mask.size:
                break
            mask = new
            e2.set_mask(mask)
            cache.clear()
            support["cost"] = np.inf
        # the cache only lets the full stage reuse the rigid stage's last evaluation
        res = levenberg_marquardt(fun if s.rigid_iter > 0 else evaluate, x0, project=project,
                                  max_iter=s.max_iter, ftol=s.ftol, xtol=s.xtol,
                                  damping0=s.damping0, normal=True, noise_stop=s.noise_stop)
        n_iter += res.n_iter
        n_eval += res.n_eval
        x0 = res.x
    en = obj.energies_from_residuals(res.r)
    full = variant.to_full(res.x)
    return FrameResult(
        params_full=full, params_free=res.x, energy=en["total"], e1=en["e1"],
        e2=en.get("e2", float("nan")), iterations=n_iter,
        time_ms=(time.perf_counter() - t0) * 1e3, status=res.status, n_eval=n_eval,
        n_model_points=len(e2) if e2 is not None else 0,
        support=support["diag"],
    )
