"""Automatic hand-size calibration from a few frames (the report's future work, 3.5).

The report measured the model's dimensions by hand. Here they are estimated
from the clouds of a few frames and rough poses of those frames (e.g. the
tracker's results with the default hand), by alternating pose fits
(:func:`handtrack.fit.frame.fit_frame`) and searches over the hand's size:

1. a global scale ``s`` of the hand (every rest joint about the wrist, every
   segment radius and the palm thickness, :func:`scale_hand`): a coarse grid
   over ``scale_bounds``, then bounded Brent (``scipy.optimize.minimize_scalar``)
   between the grid neighbours of the best point, on the summed energy
   ``E(s) = sum_f min_a F_f(a; s)`` -- each evaluation rebuilds the model for
   the trial hand (< 1 ms) and re-fits every frame from the current poses.
   The poses are then replaced by those fitted at the best ``s`` and the search
   is repeated in a narrower bracket, until ``s`` moves by less than ``xtol``.
2. optionally, one length scale per finger (:func:`scale_fingers`: the
   finger's joints beyond its root joint scaled about it, radii unchanged).
   The five fingers are searched in lockstep: each evaluation sets every
   finger to its own trial value, re-fits the frames, and splits the energy
   into per-finger parts (the cloud points and model points on each finger's
   bones); a parabola through each finger's grid of energies gives its
   estimate, and a second, narrower grid around it refines it. Then the global
   scale is refined once more with the finger scales fixed.

The E2 term's model points (:func:`~handtrack.fit.frame.model_surface_samples`)
are built once, on the input hand, and carried to each trial hand by the same
scalings (global: about the wrist; per finger: along each finger bone), so the
energy changes smoothly with the scales instead of jumping with a new random
subset of points at every trial.

>>> est = estimate_hand_size(clouds, default_hand(), poses, fingers=True)  # doctest: +SKIP
>>> est.scale, est.finger_scales, est.energy_before, est.energy_after   # doctest: +SKIP
>>> HandModel.full(est.hand)                                              # doctest: +SKIP
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field, replace

import numpy as np
from scipy.spatial import cKDTree

from handtrack.fit.energy import SurfaceSamples, huber, visible_samples
from handtrack.fit.forearm_cut import samples_in_front
from handtrack.fit.frame import FitSettings, fit_frame, model_surface_samples
from handtrack.model.hand import FINGERS, JOINT_INDEX, SEGMENT_CHILD, HandMeasurements
from handtrack.model.skeleton import BONE_NAMES, PARAM_INDEX
from handtrack.model.variants import make_variant

#: The five digits with a length scale, in this order.
DIGITS: tuple[str, ...] = ("thumb", *FINGERS)

#: Each digit's chain in the full model: its joints (the first is the root the
#: digit is scaled about) and the bones of its three segments.
_CHAINS: dict[str, tuple[tuple[str, ...], tuple[str, ...]]] = {
    "thumb": (("cmc", "mcp", "ip", "tip"), ("meta", "prox", "dist")),
    **{f: (("mcp", "pip", "dip", "tip"), ("prox", "mid", "dist")) for f in FINGERS},
}

__all__ = ["DIGITS", "ROOTS", "SizeEstimate", "estimate_hand_size", "proportioned_hand",
           "scale_fingers", "scale_hand", "scale_palm", "sized_hand"]


# -- the hand's size -------------------------------------------------------------


def scale_hand(hand: HandMeasurements, scale: float) -> HandMeasurements:
    """The hand ``scale`` times as large, about its wrist.

    Every rest joint moves to ``wrist + scale * (joint - wrist)``; every segment
    radius and the palm thickness are multiplied by ``scale``.

    Parameters
    ----------
    hand : HandMeasurements
    scale : float
        > 0.

    Returns
    -------
    HandMeasurements
        A new object (``side`` and ``extra`` kept).
    """
    s = float(scale)
    if not s > 0.0:
        raise ValueError(f"the scale must be > 0, got {scale}")
    J = np.asarray(hand.rest_joints, dtype=float)
    w = J[JOINT_INDEX["wrist"]]
    return HandMeasurements(
        rest_joints=w + s * (J - w),
        segment_radius={k: float(v) * s for k, v in hand.segment_radius.items()},
        palm_thickness=float(hand.palm_thickness) * s,
        side=hand.side,
        extra=dict(hand.extra),
    )


def _finger_scales_array(finger_scales) -> np.ndarray:
    """``{digit: scale}`` (missing digits 1) -> array (5,) in :data:`DIGITS` order."""
    if finger_scales is None:
        return np.ones(len(DIGITS))
    if isinstance(finger_scales, dict):
        bad = set(finger_scales) - set(DIGITS)
        if bad:
            raise ValueError(f"unknown digit(s) {sorted(bad)}; expected {', '.join(DIGITS)}")
        k = np.array([float(finger_scales.get(d, 1.0)) for d in DIGITS])
    else:
        k = np.asarray(finger_scales, dtype=float).reshape(-1)
        if k.shape[0] != len(DIGITS):
            raise ValueError(f"need {len(DIGITS)} finger scales ({', '.join(DIGITS)}), "
                             f"got {k.shape[0]}")
    if not np.all(k > 0.0):
        raise ValueError(f"finger scales must be > 0, got {k.tolist()}")
    return k


def scale_fingers(hand: HandMeasurements, finger_scales, radii: bool = False
                  ) -> HandMeasurements:
    """The hand with each digit's length scaled along the digit.

    For a finger (index, middle, ring, little) its PIP, DIP and tip move to
    ``mcp + k * (joint - mcp)``; for the thumb its MCP, IP and tip move
    likewise about its CMC (the thumb's chain in the model starts at the CMC,
    as a finger's starts at its MCP). The roots, the palm, the radii and the
    palm thickness are unchanged.

    Parameters
    ----------
    hand : HandMeasurements
    finger_scales : dict of str to float, or sequence of 5 floats
        ``{'thumb': k, 'index': k, ...}`` (missing digits: 1), or five values in
        :data:`DIGITS` order.
    radii : bool
        Also multiply the digit's segment radii by its scale (the whole digit
        scaled about its root, not only its length).

    Returns
    -------
    HandMeasurements
    """
    k = _finger_scales_array(finger_scales)
    J = np.array(hand.rest_joints, dtype=float)
    R = dict(hand.segment_radius)
    for d, kd in zip(DIGITS, k, strict=True):
        joints, _ = _CHAINS[d]
        root = J[JOINT_INDEX[f"{d}_{joints[0]}"]].copy()
        for jn in joints[1:]:
            i = JOINT_INDEX[f"{d}_{jn}"]
            J[i] = root + kd * (J[i] - root)
        if radii:
            for key in R:
                if key.startswith(f"{d}_"):
                    R[key] = float(R[key]) * float(kd)
    return HandMeasurements(rest_joints=J, segment_radius=R,
                            palm_thickness=float(hand.palm_thickness), side=hand.side,
                            extra=dict(hand.extra))


def sized_hand(hand: HandMeasurements, scale: float = 1.0, finger_scales=None,
               digit_radii: bool = False) -> HandMeasurements:
    """:func:`scale_fingers` then :func:`scale_hand` (the two commute)."""
    return scale_hand(scale_fingers(hand, finger_scales, radii=digit_radii), scale)


#: The digits' root joints, which the palm's width and length move.
ROOTS: tuple[str, ...] = ("thumb_cmc", "index_mcp", "middle_mcp", "ring_mcp", "little_mcp")


def scale_palm(hand: HandMeasurements, width: float = 1.0, length: float = 1.0
               ) -> HandMeasurements:
    """The hand with its palm ``width`` times as wide and ``length`` times as long.

    In the hand frame (+x wrist -> middle finger, +y toward the thumb), each
    digit's root (the thumb's CMC, the four MCPs) moves to
    ``x' = x_w + length (x - x_w)`` (about the wrist) and
    ``y' = y_m + width (y - y_m)`` (about the middle MCP, the palm's axis),
    and the digit's other joints move with it (its shape unchanged). The
    radii and the palm's thickness are unchanged.

    Parameters
    ----------
    hand : HandMeasurements
    width, length : float
        > 0.

    Returns
    -------
    HandMeasurements
    """
    width, length = float(width), float(length)
    if not (width > 0.0 and length > 0.0):
        raise ValueError(f"palm width and length scales must be > 0, got {width}, {length}")
    J = np.array(hand.rest_joints, dtype=float)
    xw = J[JOINT_INDEX["wrist"], 0]
    ym = J[JOINT_INDEX["middle_mcp"], 1]
    for d, root in zip(DIGITS, ROOTS, strict=True):
        r = J[JOINT_INDEX[root]]
        shift = np.array([(length - 1.0) * (r[0] - xw), (width - 1.0) * (r[1] - ym), 0.0])
        for jn in _CHAINS[d][0]:
            J[JOINT_INDEX[f"{d}_{jn}"]] += shift
    return HandMeasurements(rest_joints=J, segment_radius=dict(hand.segment_radius),
                            palm_thickness=float(hand.palm_thickness), side=hand.side,
                            extra=dict(hand.extra))


def proportioned_hand(hand: HandMeasurements, scale: float = 1.0, finger_scales=None,
                      palm_width: float = 1.0, palm_length: float = 1.0,
                      digit_radii: bool = False) -> HandMeasurements:
    """:func:`scale_palm`, then :func:`scale_fingers`, then :func:`scale_hand` (they commute).

    The hand's size in the eight numbers the online sizing estimates
    (:mod:`handtrack.fit.online_size`): an overall scale, a length scale per
    digit, the palm's width and length. ``digit_radii``: each digit's radii
    scale with its length (:func:`scale_fingers`'s ``radii``).
    """
    h = hand
    if palm_width != 1.0 or palm_length != 1.0:
        h = scale_palm(h, palm_width, palm_length)
    return sized_hand(h, scale, finger_scales, digit_radii)


def _carry_samples(samples: SurfaceSamples, hand: HandMeasurements, scale: float,
                   k: np.ndarray, full: bool, palm=(1.0, 1.0), digit_radii: bool = False
                   ) -> SurfaceSamples:
    """Model points of ``hand`` moved to the model of
    ``proportioned_hand(hand, scale, k, *palm)``.

    The palm's points are stretched as its roots are (:func:`scale_palm`),
    a digit's points move with its root. Then a point on a digit's bone keeps
    its offset from the bone's axis, its position along the axis is
    multiplied by the digit's scale, and the bone's origin moves as its joint
    does; then everything is scaled about the wrist. Normals (used only for
    visibility) are kept.
    """
    local = np.array(samples.local, dtype=float)
    J = np.asarray(hand.rest_joints, dtype=float)
    pw, pl = (float(v) for v in palm)
    if full and (pw != 1.0 or pl != 1.0):
        xw = J[JOINT_INDEX["wrist"], 0]
        ym = J[JOINT_INDEX["middle_mcp"], 1]
        on_palm = samples.bones == BONE_NAMES.index("palm")
        local[on_palm, 0] = xw + pl * (local[on_palm, 0] - xw)
        local[on_palm, 1] = ym + pw * (local[on_palm, 1] - ym)
        for d, root in zip(DIGITS, ROOTS, strict=True):
            r = J[JOINT_INDEX[root]]
            shift = np.array([(pl - 1.0) * (r[0] - xw), (pw - 1.0) * (r[1] - ym), 0.0])
            for bn in _CHAINS[d][1]:
                local[samples.bones == BONE_NAMES.index(f"{d}_{bn}")] += shift
        J = scale_palm(hand, pw, pl).rest_joints
    if full and np.any(k != 1.0):
        for d, kd in zip(DIGITS, k, strict=True):
            if kd == 1.0:
                continue
            joints, bones = _CHAINS[d]
            root = J[JOINT_INDEX[f"{d}_{joints[0]}"]]
            for jn, bn in zip(joints[:-1], bones, strict=True):
                sel = samples.bones == BONE_NAMES.index(f"{d}_{bn}")
                if not sel.any():
                    continue
                if digit_radii:  # the whole digit scaled about its root
                    local[sel] = root + kd * (local[sel] - root)
                    continue
                o = J[JOINT_INDEX[f"{d}_{jn}"]]
                c = J[JOINT_INDEX[SEGMENT_CHILD[f"{d}_{jn}"]]]
                u = (c - o) / max(float(np.linalg.norm(c - o)), 1e-12)
                p = local[sel] - o
                local[sel] = root + kd * (o - root) + p + (kd - 1.0) * (p @ u)[:, None] * u
    w = J[JOINT_INDEX["wrist"]]
    local = w + scale * (local - w)
    return SurfaceSamples(local, samples.bones, samples.normals)


# -- the estimate ------------------------------------------------------------------


@dataclass
class SizeEstimate:
    """What :func:`estimate_hand_size` found.

    Attributes
    ----------
    hand : HandMeasurements
        The estimated hand, ``sized_hand(input_hand, scale, finger_scales)``.
    scale : float
        Global scale about the wrist (1 = the input hand).
    finger_scales : dict of str to float
        Length scale of each digit of :data:`DIGITS` on top of ``scale``
        (all 1.0 when not estimated).
    energy_before : float
        Summed fitting energy ``sum_f F_f`` (mm^2, ``F`` of
        :class:`~handtrack.fit.frame.FrameResult`) of the frames fitted with
        the input hand, from the given poses.
    energy_after : float
        The same with the estimated hand.
    poses : list of ndarray, shape (P,)
        The frames' poses fitted with the estimated hand.
    poses_before : list of ndarray, shape (P,)
        The frames' poses fitted with the input hand from the given poses.
    n_fits : int
        Frame fits done (``fit_frame`` calls).
    time_s : float
        Wall time of the call.
    history : list of tuple
        Every evaluation ``(scale, finger_scales (5,), summed energy,
        (palm width, palm length))``.
    palm_width, palm_length : float
        The palm's scales of :func:`scale_palm` (1.0 when not estimated).
    """

    hand: HandMeasurements
    scale: float
    finger_scales: dict
    energy_before: float
    energy_after: float
    poses: list = field(default_factory=list)
    poses_before: list = field(default_factory=list)
    n_fits: int = 0
    time_s: float = 0.0
    history: list = field(default_factory=list)
    palm_width: float = 1.0
    palm_length: float = 1.0


def _sampling_pose(model) -> np.ndarray:
    """The flat hand with the digits spread, so marching cubes sees their sides."""
    a = model.zero_pose()
    spread = {"thumb_cmc_abd": 0.3, "index_mcp_abd": 0.25, "ring_mcp_abd": -0.2,
              "little_mcp_abd": -0.4}
    if model.n_params == len(PARAM_INDEX):
        for n, v in spread.items():
            a[PARAM_INDEX[n]] = v
        a = np.clip(a, model.lower, model.upper)
    return a


class _Problem:
    """The frames, the input hand and the fits of trial hands."""

    def __init__(self, clouds, hand, poses, viewpoint, variant, settings, e2_cut_mm=None,
                 palm_ellipsoids=1, distance="d3"):
        self.distance = distance
        self.e2_cut_mm = e2_cut_mm
        self.palm = palm_ellipsoids
        self.clouds = clouds
        self.hand = hand
        self.viewpoint = viewpoint
        self.variant = variant
        self.settings = settings
        v0 = make_variant(variant, hand, palm_ellipsoids=palm_ellipsoids)
        v0.model.distance_name = distance
        self.full = v0.model.n_params == len(PARAM_INDEX)
        self.samples = samples_in_front(
            model_surface_samples(v0.model, _sampling_pose(v0.model),
                                  settings.sample_spacing_mm, settings.n_model_points),
            e2_cut_mm)
        self.poses = [np.asarray(a, dtype=float).copy() for a in poses]
        self.n_fits = 0
        self.history: list = []
        self._labels = None  # per frame: the digit (0-4) of each cloud point, -1 palm
        self.palm_wl = (1.0, 1.0)  # the palm's width and length scales of every trial
        self.digit_radii = False  # the digits' radii scale with their lengths

    def fit(self, scale, k, starts, fresh_samples=False, split=False):
        """Fit every frame with the trial hand from ``starts``.

        Returns the summed energy, the fitted poses and, with ``split``, the
        per-digit energies (5,).
        """
        h = proportioned_hand(self.hand, scale, k, *self.palm_wl, digit_radii=self.digit_radii)
        var = make_variant(self.variant, h, palm_ellipsoids=self.palm)
        var.model.distance_name = self.distance
        if fresh_samples:
            smp = samples_in_front(
                model_surface_samples(var.model, _sampling_pose(var.model),
                                      self.settings.sample_spacing_mm,
                                      self.settings.n_model_points), self.e2_cut_mm)
        else:
            smp = _carry_samples(self.samples, self.hand, scale, k, self.full, self.palm_wl,
                                 self.digit_radii)
        total, out, parts = 0.0, [], np.zeros(len(DIGITS))
        for f, (cloud, a0) in enumerate(zip(self.clouds, starts, strict=True)):
            res = fit_frame(var, cloud, a0, self.settings, model_samples=smp,
                            viewpoint=self.viewpoint)
            self.n_fits += 1
            total += res.energy
            out.append(res.params_full)
            if split:
                parts += self._digit_energies(var.model, f, res.params_full, smp)
        self.history.append((float(scale), np.asarray(k, dtype=float).copy(), float(total),
                             self.palm_wl))
        return total, out, parts

    def label_cloud(self, scale, k, poses):
        """Fix each cloud point to the digit of its closest bone at the given hand and poses."""
        var = make_variant(self.variant, proportioned_hand(self.hand, scale, k, *self.palm_wl),
                           palm_ellipsoids=self.palm)
        var.model.distance_name = self.distance
        bone_digit = _bone_digit()
        self._labels = [bone_digit[var.model.attach(c, a)[1]]
                        for c, a in zip(self.clouds, poses, strict=True)]
        self._trees = [cKDTree(c) for c in self.clouds]

    def _digit_energies(self, model, f, params, smp) -> np.ndarray:
        """Frame ``f``'s energy at ``params`` split by digit (5,), mm^2.

        ``K mean_i d_i^2`` over the cloud points and ``(1 - K) mean_j e_j^2``
        over the model points facing the viewpoint, each point's share going
        to its digit (cloud points: :meth:`label_cloud`; model points: their
        bone); the palm's share is dropped.
        """
        s = self.settings
        bone_digit = _bone_digit()
        cloud = self.clouds[f]
        d = model.distance(cloud, params)
        if s.robust:
            d = huber(d, None, s.robust_mm)[0]
        out = np.zeros(len(DIGITS))
        lab = self._labels[f]
        ok = lab >= 0
        out += s.K / d.size * np.bincount(lab[ok], weights=d[ok] ** 2, minlength=len(DIGITS))
        if s.K < 1.0:
            mask = visible_samples(model, params, smp, self.viewpoint, s.visibility,
                                   min_views=s.min_views)
            if mask.any():
                X = model.attached_points(smp.local[mask], smp.bones[mask], params)
                e = self._trees[f].query(X)[0]
                if s.robust:
                    e = huber(e, None, s.robust_mm)[0]
                lab2 = bone_digit[smp.bones[mask]]
                ok2 = lab2 >= 0
                out += (1.0 - s.K) / e.size * np.bincount(lab2[ok2], weights=e[ok2] ** 2,
                                                          minlength=len(DIGITS))
        return out


def _bone_digit() -> np.ndarray:
    """For each bone of the full model, its digit's index in :data:`DIGITS` (-1 palm)."""
    return np.array([DIGITS.index(b.split("_")[0]) if b != "palm" else -1
                     for b in BONE_NAMES], dtype=np.int64)


def _search_scale(prob: _Problem, k, lo, hi, n_grid, xtol):
    """Grid then bounded Brent on the global scale over [lo, hi], from ``prob.poses``.

    Returns the best scale, its energy and its fitted poses.
    """
    from scipy.optimize import minimize_scalar

    cache: dict = {}
    starts = prob.poses

    def energy(s):
        s = float(s)
        if s not in cache:
            cache[s] = prob.fit(s, k, starts)[:2]
        return cache[s][0]

    grid = np.linspace(lo, hi, n_grid)
    e = [energy(s) for s in grid]
    i = int(np.argmin(e))
    a, b = grid[max(i - 1, 0)], grid[min(i + 1, n_grid - 1)]
    if b - a > xtol:
        minimize_scalar(energy, bounds=(a, b), method="bounded",
                        options={"xatol": xtol, "maxiter": 30})
    s_best = min(cache, key=lambda s: cache[s][0])
    return s_best, cache[s_best][0], cache[s_best][1]


def _global_rounds(prob, scale, k, lo, hi, n_rounds, n_grid, xtol, narrow):
    """Alternate scale searches and pose updates.

    The first search covers [lo, hi] (grid of ``n_grid``, Brent to
    ``5 xtol``: the poses it starts from were fitted with another hand, so a
    finer answer would be wasted), the next ones ``scale +- narrow`` to
    ``xtol``, each from the poses fitted at the previous best scale, until the
    scale moves by less than ``xtol``.
    """
    for r in range(n_rounds):
        if r == 0:
            s_new, _, poses = _search_scale(prob, k, lo, hi, n_grid, 5.0 * xtol)
        else:
            s_new, _, poses = _search_scale(prob, k, max(lo, scale - narrow),
                                            min(hi, scale + narrow), 3, xtol)
        moved = abs(s_new - scale)
        scale, prob.poses = s_new, poses
        if r > 0 and moved < xtol:
            break
    return scale


def _parabola_min(x, y, lo, hi) -> float:
    """Minimum of a least-squares parabola through (x, y), kept within [lo, hi].

    The best sample when the parabola opens downward or its vertex lies
    outside the samples' range.
    """
    x, y = np.asarray(x, float), np.asarray(y, float)
    best = float(x[int(np.argmin(y))])
    c2, c1, _ = np.polyfit(x, y, 2)
    if c2 <= 0.0:
        return best
    v = -c1 / (2.0 * c2)
    if not x.min() <= v <= x.max():
        return best
    return float(np.clip(v, lo, hi))


def _finger_rounds(prob, scale, lo, hi, n_grid, n_rounds, shrink, start=None, half=None):
    """Lockstep grids over the five digit scales; returns them (5,).

    The first grid is centred on ``start`` (default the middle of [lo, hi])
    with half width ``half`` (default half of [lo, hi]).
    """
    k = np.ones(len(DIGITS)) if start is None else np.asarray(start, dtype=float).copy()
    half = np.full(len(DIGITS), 0.5 * (hi - lo) if half is None else float(half))
    centre = np.full(len(DIGITS), 0.5 * (hi + lo)) if start is None else k.copy()
    offsets = np.linspace(-1.0, 1.0, n_grid)
    for _ in range(n_rounds):
        prob.label_cloud(scale, k, prob.poses)
        trials = np.clip(centre[None, :] + offsets[:, None] * half[None, :], lo, hi)
        parts, fits = [], []
        for kj in trials:
            total, poses, p = prob.fit(scale, kj, prob.poses, split=True)
            parts.append(p)
            fits.append((total, poses))
        parts = np.array(parts)
        k = np.array([_parabola_min(trials[:, d], parts[:, d], lo, hi)
                      for d in range(len(DIGITS))])
        # new start poses: those of the trial closest to the new estimate
        j = int(np.argmin(np.abs(trials - k[None, :]).sum(axis=1)))
        prob.poses = fits[j][1]
        centre = k
        half = half * shrink
    return k


def estimate_hand_size(clouds, hand: HandMeasurements, poses, viewpoint=(0.0, 0.0, 0.0),
                       variant: str = "26", *, fingers: bool = False,
                       scale_bounds=(0.8, 1.25), finger_bounds=(0.85, 1.15),
                       n_points: int = 3000, settings: FitSettings | None = None,
                       n_rounds: int = 2, n_grid: int = 7, xtol: float = 0.002,
                       seed: int = 0, e2_cut_mm: float | None = None,
                       palm_ellipsoids: int = 1, palm: bool = False,
                       palm_bounds=(0.85, 1.15), distance: str = "d3",
                       proportions: bool = False, proportion_evals: int = 45,
                       proportion_length: bool = False,
                       proportion_digits: bool = False, viewpoints=None) -> SizeEstimate:
    """Estimate a hand's size from a few frames' clouds and rough poses.

    Parameters
    ----------
    clouds : sequence of array_like, shape (N_f, 3)
        One cloud per frame (world, mm). A few frames with different poses
        (e.g. 3 to 5, fingers more or less bent) constrain the size best.
    hand : HandMeasurements
        The starting hand (e.g. ``default_hand()``); its proportions are kept
        except for the scales estimated.
    poses : sequence of array_like, shape (P,)
        A rough pose per frame, full parameters of the variant's model (26 for
        '26', '21', '18'), e.g. the tracker's results with ``hand``.
    viewpoint : array_like, shape (3,)
        The camera centre (world, mm), for E2's visibility.
    variant : str
        The model variant fitted (:func:`handtrack.model.variants.make_variant`).
    fingers : bool
        Also estimate one length scale per digit (full-hand variants only).
    scale_bounds : (float, float)
        Range searched for the global scale.
    finger_bounds : (float, float)
        Range searched for each digit's scale.
    n_points : int
        Each cloud is reduced to at most this many points (a fixed random
        subset) for the fits.
    settings : FitSettings, optional
        The fits' settings; default ``FitSettings(max_iter=15, ftol=1e-4,
        noise_stop=False)``.
    n_rounds : int
        Most alternations of a scale search and a pose update.
    n_grid : int
        Points of the first, coarse grid over ``scale_bounds``.
    xtol : float
        Resolution of the global scale.
    seed : int
        Seed of the cloud subsets.
    e2_cut_mm : float, optional
        Leave out of E2 the model points behind the forearm cut at this x of
        the rest hand (:mod:`handtrack.fit.forearm_cut`), for clouds cut there.

    palm_ellipsoids : {1, 3}
        The palm of the full models fitted (as the tracker's).
    palm : bool
        Also estimate the palm's width and length (:func:`scale_palm`;
        full-hand variants only), each by a bounded search over
        ``palm_bounds``, after the global scale (and the digits).
    palm_bounds : (float, float)
        Range searched for the palm's width and length scales.
    distance : {'d3', 'radial', 'sampson'}
        The ellipsoid distance of the models fitted (as the tracker's).
    proportions : bool
        Instead of the global rounds, search the global scale and the palm's
        width jointly (:func:`_search_proportions`, Nelder-Mead) within
        ``scale_bounds`` and ``palm_bounds`` (full-hand variants only;
        ``fingers`` and ``palm`` must be off).
    proportion_evals : int
        Most trial hands of that search (each fits every frame).
    proportion_length : bool or 'digits'
        That search also varies the palm's length (True), or the palm's
        length as the digits' size ('digits').
    proportion_digits : bool
        That search also varies one size of the five digits (lengths and
        radii), within ``finger_bounds``.
    viewpoints : array_like, shape (V, 3) or (K, 2, 3), optional
        A stereo rig's camera centres or its pairs' (world, mm): E2 then asks
        only for the model points both cameras of a pair see
        (:func:`~handtrack.fit.energy.visible_samples`), as the tracker does.
        None: ``viewpoint`` alone (a depth sensor).

    Returns
    -------
    SizeEstimate

    Notes
    -----
    Cost: ``n_frames * (n_grid + ~8)`` frame fits for the first global round,
    ``n_frames * ~9`` for the second, ``n_frames * (10 + ~11)`` more with
    ``fingers``. Measured on 3 frames of 3000 points (2-core machine shared
    with other jobs): 72-78 fits, 2.0-2.2 s; with ``fingers`` 126-135 fits,
    2.2-2.9 s.

    The simplified variants ('9', '6') can be given, but their few
    ellipsoids fit a hand of any size about as badly, so the global scale
    they give means little.
    """
    t0 = time.perf_counter()
    clouds = [np.asarray(c, dtype=np.float64) for c in clouds]
    poses = [np.asarray(a, dtype=np.float64).reshape(-1) for a in poses]
    if len(clouds) == 0:
        raise ValueError("need at least one cloud")
    if len(clouds) != len(poses):
        raise ValueError(f"{len(clouds)} clouds but {len(poses)} poses: one pose per cloud")
    lo, hi = (float(v) for v in scale_bounds)
    flo, fhi = (float(v) for v in finger_bounds)
    if not 0.0 < lo < hi or not 0.0 < flo < 1.0 < fhi:
        raise ValueError("scale_bounds must be 0 < lo < hi and finger_bounds 0 < lo < 1 < hi")
    if n_grid < 3:
        raise ValueError("n_grid must be >= 3")
    rng = np.random.default_rng(seed)
    sub = []
    for i, c in enumerate(clouds):
        if c.ndim != 2 or c.shape[1] != 3 or c.shape[0] == 0:
            raise ValueError(f"cloud {i} must be a non-empty (N, 3) array, got shape {c.shape}")
        c = c[np.all(np.isfinite(c), axis=1)]
        if c.shape[0] == 0:
            raise ValueError(f"cloud {i} has no finite point")
        if c.shape[0] > n_points:
            c = c[np.sort(rng.choice(c.shape[0], size=n_points, replace=False))]
        sub.append(np.ascontiguousarray(c))
    # converged fits: the size search compares their energies (no early noise stop)
    s = settings if settings is not None else FitSettings(max_iter=15, ftol=1e-4,
                                                          noise_stop=False)
    s = replace(s, viewpoint=tuple(float(v) for v in np.asarray(viewpoint).reshape(3)))
    vp = np.asarray(s.viewpoint, dtype=float)
    if viewpoints is not None:  # a rig: visibility judged from its cameras (see fit_frame)
        vp = np.asarray(viewpoints, dtype=float)

    n_params = make_variant(variant, hand).model.n_params
    for i, a in enumerate(poses):
        if a.shape[0] != n_params:
            raise ValueError(f"pose {i} has {a.shape[0]} parameters, the model has {n_params}")
    if proportions and (fingers or palm):
        raise ValueError("proportions replaces the fingers and palm searches: ask for one")
    if (fingers or palm or proportions) and n_params != len(PARAM_INDEX):
        raise ValueError(f"per-finger scales need a full-hand variant (26, 21, 18), "
                         f"got {variant!r}")
    prob = _Problem(sub, hand, poses, vp, variant, s, e2_cut_mm, palm_ellipsoids, distance)

    ones = np.ones(len(DIGITS))
    energy_before, poses_before, _ = prob.fit(1.0, ones, prob.poses, fresh_samples=True)
    prob.poses = poses_before
    k = ones
    if proportions:
        prob.digit_radii = True
        scale, _, kd, _ = _search_proportions(prob, (lo, hi), palm_bounds, (flo, fhi), xtol,
                                              proportion_evals, proportion_length,
                                              proportion_digits)
        k = np.full(len(DIGITS), kd)
    else:
        scale = _global_rounds(prob, 1.0, ones, lo, hi, n_rounds, n_grid, xtol, narrow=0.03)
    if fingers:
        k = _finger_rounds(prob, scale, flo, fhi, n_grid=5, n_rounds=2, shrink=0.3)
    if palm:
        plo, phi = (float(v) for v in palm_bounds)
        for which in (0, 1):
            _search_palm(prob, scale, k, plo, phi, xtol, which)
        if fingers:  # the digits again, on the new palm, in a narrower range
            k = _finger_rounds(prob, scale, flo, fhi, n_grid=5, n_rounds=1, shrink=0.3,
                               start=k, half=0.3 * 0.5 * (fhi - flo))
    if fingers or palm:
        scale = _refine_scale(prob, scale, k, lo, hi, xtol)
    energy_after, poses_after, _ = prob.fit(scale, k, prob.poses, fresh_samples=True)
    pw, pl = prob.palm_wl
    return SizeEstimate(
        hand=proportioned_hand(hand, scale, k, pw, pl, digit_radii=proportions),
        scale=float(scale),
        finger_scales={d: float(v) for d, v in zip(DIGITS, k, strict=True)},
        palm_width=float(pw), palm_length=float(pl),
        energy_before=float(energy_before), energy_after=float(energy_after),
        poses=poses_after, poses_before=poses_before, n_fits=prob.n_fits,
        time_s=time.perf_counter() - t0,
        history=prob.history,
    )


def _search_proportions(prob, scale_bounds, palm_bounds, digit_bounds, xtol, max_evals,
                         length=False, digits=True):
    """Nelder-Mead over ``(log s, log w)`` (and ``log k``, ``log l``), from 0, from ``prob.poses``.

    ``s`` the global scale (:func:`scale_hand`: lengths, radii, palm thickness), ``w``
    the palm's width (:func:`scale_palm`); with ``digits`` also ``k``, one size of the
    five digits (:func:`scale_fingers` with their radii); with ``length=True`` also the
    palm's length ``l`` (``length='digits'``: ``l = k``). Searched jointly because they
    trade off: with the global scale alone a wider palm is fitted by a larger hand (a
    capsule hand 1.05x with a palm 1.15x as wide was sized 1.15x, its digits 9 % too
    long, 2.5 mm worse than its true hand.yaml), and a search of one after the other
    stops at that larger hand. Only the width by default: the palm's length against the
    digits' is weakly seen and biased by the shape (``k`` and ``l`` measured: the
    synthetic pronated hand's palm sized 17 % too short and its digits 7 % too long, a
    capsule hand's radii 16 % too thin with its lengths 2 % too long).
    Trial hands outside the bounds score ``inf``. Sets ``prob.palm_wl`` and
    ``prob.poses`` to the best; returns ``(s, w, k, l)``.
    """
    from scipy.optimize import minimize

    cache: dict = {}
    starts = prob.poses
    rows = [scale_bounds, palm_bounds] + ([digit_bounds] if digits else []) + (
        [palm_bounds] if length is True else [])
    bounds = np.log(np.array(rows, dtype=float))
    n = len(rows)

    def energy(x):
        x = np.asarray(x, dtype=float)
        key = tuple(np.round(x, 9))
        if key in cache:
            return cache[key][0]
        if np.any(x < bounds[:, 0]) or np.any(x > bounds[:, 1]):
            return np.inf
        v = np.exp(x)
        s, w = float(v[0]), float(v[1])
        k = float(v[2]) if digits else 1.0
        ln = float(v[-1]) if length is True else k if length == "digits" else 1.0
        prob.palm_wl = (w, ln)
        e, poses, _ = prob.fit(s, np.full(len(DIGITS), k), starts)
        cache[key] = (e, poses, (s, w, k, ln))
        return e

    x0 = np.clip(np.zeros(n), bounds[:, 0], bounds[:, 1])
    simplex = np.vstack([x0, x0 + 0.05 * np.eye(n)])
    minimize(energy, x0, method="Nelder-Mead",
             options={"initial_simplex": simplex, "xatol": xtol, "fatol": 0.01,
                      "maxfev": int(max_evals)})
    e, poses, best = min(cache.values(), key=lambda v: v[0])
    prob.palm_wl = (best[1], best[3])
    prob.poses = poses
    return best


def _search_palm(prob, scale, k, lo, hi, xtol, which):
    """Bounded Brent over the palm's width (``which`` 0) or length (1) in [lo, hi], from
    ``prob.poses``; sets ``prob.palm_wl`` and ``prob.poses`` to the best."""
    from scipy.optimize import minimize_scalar

    cache: dict = {}
    starts = prob.poses
    base = list(prob.palm_wl)

    def energy(v):
        v = float(v)
        if v not in cache:
            wl = list(base)
            wl[which] = v
            prob.palm_wl = tuple(wl)
            cache[v] = prob.fit(scale, k, starts)[:2]
        return cache[v][0]

    grid = np.linspace(lo, hi, 5)
    e = [energy(v) for v in grid]
    i = int(np.argmin(e))
    a, b = grid[max(i - 1, 0)], grid[min(i + 1, len(grid) - 1)]
    minimize_scalar(energy, bounds=(a, b), method="bounded",
                    options={"xatol": xtol, "maxiter": 20})
    v_best = min(cache, key=lambda v: cache[v][0])
    wl = list(base)
    wl[which] = v_best
    prob.palm_wl = tuple(wl)
    prob.poses = cache[v_best][1]
    return v_best


def _refine_scale(prob, scale, k, lo, hi, xtol, narrow=0.03):
    """One bounded search of the global scale in ``scale +- narrow`` with the digits fixed."""
    s_new, _, poses = _search_scale(prob, k, max(lo, scale - narrow), min(hi, scale + narrow),
                                    3, xtol)
    prob.poses = poses
    return s_new
