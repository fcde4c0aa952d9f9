"""The frame-to-frame tracker (report 4), with initialisation and recovery.

Each frame:

1. the cloud is cut to the points within ``d_max`` of the previous hand's
   surface (report 2.3, :func:`handtrack.cloud.distance_filter.within_distance`)
   and subsampled to at most ``max_points``;
2. the start pose is the previous result, or a constant-velocity prediction;
3. :func:`handtrack.fit.frame.fit_frame` minimises ``K E1 + (1 - K) E2``;
4. when the fit is poor (confidence below ``escape_below``, or below
   ``escape_relative`` times the median of the recent frames' confidences
   when that is lower: noisy clouds never reach a clean cloud's confidence)
   it is relaunched
   from the two poses with every finger shifted one finger over (report
   Fig. 18), with the finger-crossing term of :mod:`handtrack.fit.crossing`
   beside E1 and E2, and the most confident of the three fits is kept (their
   energies count different visible model points, so they are not
   compared directly);
5. a frame whose confidence stays below ``lost_below`` is marked lost: the
   next frame is initialised afresh from its whole cloud
   (:mod:`handtrack.fit.init`).

The confidence of a fit is ``inliers * support`` in [0, 1]: the fraction of
cloud points within ``inlier_mm`` of the model's surface (estimated on at most
``CONFIDENCE_POINTS`` of them) times the fraction
of the model's visible surface points (facing the cameras and hidden by no
other part of the model) within ``2 inlier_mm`` of the cloud.
The first says the cloud is explained, the second that the model is not
sticking into empty space (the two sides of report Fig. 17).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field, replace

import numpy as np

from handtrack.cloud.nearest import NearestGrid
from handtrack.cloud.subsample import spatial_subset
from handtrack.fit.coupling import DipPipCoupling
from handtrack.fit.crossing import FingerCrossing
from handtrack.fit.energy import visible_samples
from handtrack.fit.forearm_cut import behind_wrist, samples_in_front
from handtrack.fit.frame import FitSettings, fit_frame, model_surface_samples, strided_subset
from handtrack.fit.init import _skin_mask, global_pose_candidates, segment_hand, shifted_fingers
from handtrack.fit.online_size import OnlineSizer, OnlineSizeSettings
from handtrack.fit.prior import PoseHold, TemporalPrior
from handtrack.fit.recovery import Recovery, recovery_candidates
from handtrack.model.hand import JOINT_INDEX, HandMeasurements
from handtrack.model.hand_model import HandModel
from handtrack.model.names import FINGERS, PARAM_NAMES
from handtrack.model.variants import glove_to_full, make_variant, single_to_full


@dataclass
class TrackerSettings:
    """Settings of the tracker.

    Attributes
    ----------
    model : {'26', '21', '18', '9', '6'}
        The model variant fitted every frame.
    palm_ellipsoids : {1, 3}
        The full model's palm: the report's one ellipsoid, or three side by
        side (:func:`handtrack.model.skeleton.build_full_model`); 3 measured
        0.5-1.3 mm better on the synthetic stereo and depth sequences.
    fit : FitSettings
        The per-frame fit (K, iterations, robust loss, E2 mode, ...).
    d_max : float
        Cloud points farther than this from the previous hand's surface are
        dropped before fitting (mm, report 2.3).
    wrist_cut_mm : float or None
        The forearm cut: a plane across the palm this far in front of the
        wrist (mm, along the hand's wrist -> fingers axis, at the previous
        pose). Cloud points behind it are dropped as the forearm's, and the
        model's own surface points behind it leave E2. Cutting inside the
        palm rather than at the wrist keeps a skin-coloured forearm from
        pulling the model back: a model that sits ``b`` mm too far back
        still loses every forearm point while ``b < wrist_cut_mm``, so it
        moves forward and the cut follows (None: no cut).
    skin_filter : bool
        Keep only skin-coloured points (report 2.3) when the cloud has
        colours, with the tracker's skin model (the default ellipse when
        none is given).
    skin_min_fraction : float
        The colour filter is skipped for a frame when it would keep less than
        this fraction of the points near the hand (a skin model that does not
        fit the lighting).
    max_points : int
        At most this many cloud points per frame are fitted (random subset).
    predict : bool
        Start each frame from a constant-velocity prediction instead of the
        previous pose.
    smoothing : float
        Weight of the temporal prior (:class:`handtrack.fit.prior.TemporalPrior`)
        pulling each frame's pose toward its prediction, beside E1 and E2
        (0: none).
    hold : float
        Weight of :class:`handtrack.fit.prior.PoseHold`, keeping a joint angle
        near its value in the last frame when that frame's fit was confident
        (at or above the escape's threshold; a Huber pull, bounded beyond 0.1
        rad; a held fit that comes out below that threshold is redone without
        it), for the angles the data stopped seeing (``hold_support``,
        ``hold_digits``): an angle the data do not determine, like the IP of a
        thumb whose last phalanx is hidden behind the palm, stays where it was
        seen instead of drifting toward nearby points of other fingers (0: no
        hold). Measured, 0.1 (the default) against 0: the stereo thumb of
        ``mixed`` (seed 14) hidden for 10 frames 36 -> 20 mm at its worst (mean
        25.8 -> 14.0), that sequence's tracking (bench_recovery's no-gap column)
        within 20 mm from every frame instead of 7 frames off; bench_thumb's
        closed hands the same within 0.3 mm but the ``pronated`` hand's
        ``count_thumb`` from stereo, 95 % of frames within 20 mm against 98 %
        (all joints 5.4 against 5.2 mm: the thumb's path over the fingers moves
        them); the stereo and depth harnesses 3.20 / 3.21 and 2.556 / 2.553 mm.
        A frame in which an angle was held is not offered to the online sizing
        (``online_size``): its pose there is the hold's, not the data's, and the
        sizing refits from it (offered, the 0.85x hand's ``open_close`` from
        stereo, bench_sizing.py, was sized 0.775 for 0.85, its bones 8.8 % off).
    hold_support : (float, float) or None
        Which angles are held: the flexion angles (of ``hold_digits``) whose
        data support in the last frame
        (:attr:`handtrack.fit.frame.FrameResult.support`, the diagonal of E1
        and E2's normal equations) fell below a share of the most they had in
        recent frames (forgetting by :data:`SUPPORT_DECAY` a frame, kept across
        a loss of the hand): held fully below the first ratio, not at all above
        the second, in proportion between. None: every angle of every digit is
        held (the hold's first form). The abductions are left free: their
        support falls whenever the fingers flex, and holding them after a
        re-initialisation kept a finger-shifted pose 70 mm off in a fast
        motion. Measured with every digit's flexions held, 0.1 with (0.2, 0.5)
        against no hold: the hidden thumb above 36 -> 19 mm (mean 10.7; every
        angle held: 19.3, 10.6); 12 fast 6-frame cloud motions (fingers up to
        40 degrees a frame, a dropped frame; tests/fit/test_track_command.py's
        kind) 2.308 -> 2.313 mm without online sizing, 2.664 -> 2.664 with it,
        where holding every angle made them 2.459 and 2.938 (a fast finger keeps
        its support: where an angle moved more than 0.15 rad, its ratio in the
        frame before was at least 0.22; the hidden IP's falls to 0.01-0.1).
    hold_digits : tuple of str or None
        The digits whose flexions may be held (``thumb``, ``index``, ``middle``,
        ``ring``, ``little``; None: every one). The thumb only by default: with
        the four fingers held too, the ``pronated`` hand's ``count_thumb`` from
        stereo had every joint within 20 mm in 87 % of its frames (98 % without
        a hold, 95 % with the thumb's alone): in a fist every finger's support
        falls, and a held index that was in truth still moving left its points
        to the middle finger, which opened 40 degrees and stayed 20-35 mm off
        for 17 frames. The 12 fast motions: 2.308 / 2.664 mm with the thumb's
        hold as without.
    recheck_above : float or None
        When the fit from the constant-velocity prediction ends with an
        energy above this many times the median energy of the last frames,
        the frame is fitted again from the previous pose itself and the fit of
        lower energy is kept (both fit the same points): a prediction that
        overshoots (a hand closing fast, then stopping) starts in a wrong
        basin (None: never). 1.6: at 1.3 a third of the stereo frames were
        fitted twice (the energies of stereo clouds move more from frame to
        frame), 8 % of the fitting thread's CPU, for nothing measurable:
        in-process A/B, bench_pipeline's 4 sequences of 60 frames, 2 cameras
        3.444 -> 3.460 mm (3 cameras 3.190 -> 3.204) in 1.6-1.9 ms less of the
        fitting thread a frame; the 8-sequence stereo harness 3.22 -> 3.21, the
        depth clouds' 2.548 -> 2.553 (never: 3.53 mm on the 4 sequences, 3.30 on
        the harness).
    escape : bool
        Relaunch poor fits from shifted-finger poses (report Fig. 18).
    escape_below : float
        Confidence under which a fit is poor.
    escape_relative : float
        A fit is also good enough when its confidence is at least this
        fraction of the median confidence of the last frames.
    escape_pinned : float or None
        A fit with a finger's PIP flexion pinned at its upper limit (within 1
        degree) is also poor when its confidence is below this fraction of the
        median of the recent frames (None: never). The LM pushed that finger
        against the bound: an extended finger whose points the fit lost curls
        fully, hides in the palm from E2, and the confidence drops only by the
        finger's share of the cloud (0.93-0.97 against 0.99; stereo,
        bench_posture seed 81: a little finger held curled for 100 frames of
        an open hand).
    lost_below : float
        Confidence under which the hand is lost and re-initialised.
    reinit_below : float or None
        Confidence under which, after the escape, the hand is also looked for
        afresh in the whole cloud (the initialisation) and the more confident
        of the two fits on the hand it finds is kept: a fit that drifted
        (None: never). The same happens when the d_max filter keeps less than
        0.6 times the points it kept in the last frame: a hand that moved
        farther than ``d_max`` since then.
    inlier_mm : float
        Distance defining the confidence's inliers (mm).
    confidence_visibility : {'auto', 'occlusion', 'normal'}
        The model points the confidence's support counts
        (:func:`~handtrack.fit.energy.visible_samples`): those no part of the
        model hides, or all that face the cameras. With ``'normal'`` the
        folded fingers of a fist, facing the camera behind other fingers,
        count as unsupported, so on stereo clouds a fit that slid the whole
        hand and hid fewer of them scored higher than the true pose.
        ``'auto'`` (the default): ``'occlusion'`` for a stereo rig's clouds
        (the Tracker's ``viewpoints``), ``'normal'`` for a single sensor's
        (measured 0.05-0.2 mm better on depth clouds).
    init_iter : int
        LM iterations of each stage of the initialisation.
    init_points : int
        Cloud points used by the initialisation.
    online_size : bool or None
        Size the hand while tracking (:mod:`handtrack.fit.online_size`):
        the overall scale from the first confident frames, refined later.
        None (the default): ``track_sequence`` sizes when no hand.yaml is
        given (neither its ``hand_path`` nor the sequence's own); a Tracker
        made directly does not. False: never.
    sizing : OnlineSizeSettings
        The online sizing's settings.
    calibrate_size : bool
        The same as ``online_size`` (its older name, ``--calibrate-size``),
        with ``calibrate_frames`` as the first size's frames.
    calibrate_frames : int
        Frames of the first size when ``calibrate_size`` is set.
    calibrate_fingers : bool
        Also estimate each digit's length and the palm's proportions in the
        refinements.
    recovery_frames : int or None
        Recovery after a loss (:mod:`handtrack.fit.recovery`): the
        initialisation also starts from the hand as it was last seen, and
        for this many frames after a re-initialisation that followed a loss,
        a fit less than 0.9 times as confident as the last frame before the
        loss is initialised afresh again (0: only the extra starts; None:
        neither).
    crossing_weight : float
        Weight of the finger-crossing term beside E1 and E2 in the escape's
        fits from shifted fingers (:mod:`handtrack.fit.crossing`: the middle,
        ring and little fingers may not cross; 0: off). Without it, the
        escape turned an LSF "I" (little finger alone) into the ring finger
        extended over the folded little one, as confident as the true pose.
        Not in the frame's own fit: there it kept a little finger from
        passing through a crossed pose on its way from folded to extended,
        and the fit curled it instead (stereo, bench_posture seed 81).
    dip_coupling : float
        Weight of the soft DIP-PIP coupling in every fit of the full model
        (:mod:`handtrack.fit.coupling`: a DIP more than 25 degrees from 2/3
        of its PIP costs; 0: off). A fingertip hidden in a fist gave the fit
        nothing to hold its DIP by. Measured (bench_thumb.py, count_thumb,
        every joint within 20 mm / mean): pronated hand from stereo 78 % /
        6.2 mm without, 97 % / 4.9 with 0.3 (80 % / 5.8 with 1.0, 87 % / 5.8
        with 0.1); the capsule hand from stereo 87 % / 4.5 -> 100 % / 3.2; the
        8-sequence stereo harness 3.56 -> 3.34 mm.
    distance : {'sampson', 'radial', 'd3'}
        The ellipsoid distance the models blend
        (:mod:`handtrack.model.ellipsoid`): ``sampson`` (the default: smooth
        across the surface, its gradient the unit normal there; measured
        0.45 mm better than ``d3`` on depth clouds, 0.6 mm on stereo, with
        fewer LM evaluations, ``benchmarks/bench_distance.py``), ``radial``,
        or the report's ``d3``.
    seed : int
        Seed of the subsets.
    """

    model: str = "26"
    palm_ellipsoids: int = 3
    fit: FitSettings = field(default_factory=lambda: FitSettings(robust=True))
    d_max: float = 100.0
    wrist_cut_mm: float | None = 10.0
    skin_filter: bool = True
    skin_min_fraction: float = 0.3
    max_points: int = 10000
    predict: bool = True
    smoothing: float = 0.0
    hold: float = 0.1
    hold_support: tuple | None = (0.2, 0.5)
    hold_digits: tuple | None = ("thumb",)
    recheck_above: float | None = 1.6
    escape: bool = True
    escape_below: float = 0.9
    escape_relative: float = 0.9
    escape_pinned: float | None = 0.97
    lost_below: float = 0.2
    reinit_below: float | None = 0.5
    inlier_mm: float = 5.0
    confidence_visibility: str = "auto"
    init_iter: int = 25
    init_points: int = 3000
    online_size: bool | None = None
    sizing: OnlineSizeSettings = field(default_factory=OnlineSizeSettings)
    calibrate_size: bool = False
    calibrate_frames: int = 4
    calibrate_fingers: bool = False
    recovery_frames: int | None = 4
    crossing_weight: float = 1.0
    dip_coupling: float = 0.3
    distance: str = "sampson"
    seed: int = 0

    def as_dict(self) -> dict:
        d = {k: getattr(self, k) for k in self.__dataclass_fields__ if k not in ("fit", "sizing")}
        d["fit"] = {k: getattr(self.fit, k) for k in self.fit.__dataclass_fields__}
        d["sizing"] = {k: getattr(self.sizing, k) for k in self.sizing.__dataclass_fields__}
        d["sizing"]["refine_at"] = list(self.sizing.refine_at)
        d["sizing"]["scale_bounds"] = list(self.sizing.scale_bounds)
        d["fit"]["viewpoint"] = list(self.fit.viewpoint)
        return d


@dataclass
class FrameOutput:
    """What the tracker found in one frame.

    Attributes
    ----------
    params : ndarray, shape (26,)
        Full-model pose (NaN when the frame could not be fitted).
    free : ndarray
        The fitted variant's free parameters.
    joints : ndarray, shape (21, 3)
        World joints (mm; NaN when unfitted).
    energy, e1, e2 : float
    iterations : int
    time_ms : float
        Wall time of the frame (filtering, fitting, recovery).
    filter_ms : float
        The part of it spent filtering the cloud (d_max, forearm, colour).
    confidence : float
        In [0, 1] (see the module's notes).
    n_points : int
        Cloud points fitted (after filtering and subsampling).
    status : str
        'init', 'tracked', 'escaped', 'reinit' (found afresh after a poor
        fit), 'sized' (the hand's size was just calibrated), 'lost' or 'empty'.
        A 'lost' frame is not fitted: its pose and joints are NaN.
    n_nonfinite : int
        Points of the cloud dropped for a NaN or infinite coordinate.
    """

    params: np.ndarray
    free: np.ndarray
    joints: np.ndarray
    energy: float = float("nan")
    e1: float = float("nan")
    e2: float = float("nan")
    iterations: int = 0
    time_ms: float = 0.0
    filter_ms: float = 0.0
    confidence: float = 0.0
    n_points: int = 0
    status: str = "empty"
    n_nonfinite: int = 0

    @property
    def fitted(self) -> bool:
        return self.status != "lost" and bool(np.all(np.isfinite(self.params)))


#: Cloud points whose distance to the model gives the confidence's inlier fraction
#: (all of them before: 10,000 on a stereo frame, 1.4 ms of the loop thread).
CONFIDENCE_POINTS = 3000

#: Per frame, the factor by which each angle's reference data support (the most
#: of the recent frames', ``TrackerSettings.hold_support``) forgets: 0.95, a
#: reference about 20 frames long. A thumb tip hidden behind the palm keeps
#: 1-5 % of its support 10 frames on.
SUPPORT_DECAY = 0.95

#: How many surfaces (one per model and joint angles) a tracker keeps
#: (:meth:`Tracker._surface`).
SURFACE_MEMO = 8

#: the four fingers' PIP flexion parameters
_PIPS = np.array([PARAM_NAMES.index(f"{f}_pip_flex") for f in ("index", "middle", "ring",
                                                               "little")])


def _to_full26(variant, model_params):
    """The full 26-parameter pose a variant's model pose stands for."""
    if variant.name == "9":
        return glove_to_full(model_params)
    if variant.name == "6":
        return single_to_full(model_params)
    return np.asarray(model_params, dtype=float).copy()


def _from_full26(variant, full26):
    """The variant's model pose nearest a full 26-parameter pose."""
    if variant.name == "9":
        g = np.zeros(9)
        g[:6] = full26[:6]
        g[6] = np.mean([full26[i] for i in (10, 14, 18, 22)])
        g[7], g[8] = full26[6], full26[7]
        return g
    if variant.name == "6":
        return np.asarray(full26[:6], dtype=float).copy()
    return np.asarray(full26, dtype=float).copy()


class Tracker:
    """Tracks one hand through a sequence of clouds.

    Parameters
    ----------
    hand : HandMeasurements
        The hand's measurements (its ``side`` decides the mirror).
    settings : TrackerSettings, optional
    viewpoint : array_like, shape (3,)
        The camera (or depth sensor) centre, world mm.
    skin : skin model, optional
        For the initialisation's colour filter (see
        :func:`handtrack.fit.init.segment_hand`).
    viewpoints : array_like, shape (K, 2, 3) or (V, 3), optional
        Where the clouds were seen from, world mm: the two camera centres of
        each stereo pair whose images made them (E2 and the confidence then
        count the model points both cameras of some pair see: a stereo cloud
        holds only those), or the centres of a rig's cameras (a model point
        counts when ``settings.fit.min_views`` of them see it, two by
        default). None: ``viewpoint`` alone.
    frustum : Camera or DepthCamera, optional
        The depth sensor whose image made the clouds: E2 and the confidence
        count only the model's surface inside its image, so fingers that
        leave the image are not folded to hide them
        (:func:`~handtrack.fit.energy.in_view`). None: no image border.

    Examples
    --------
    >>> tracker = Tracker(default_hand(), viewpoint=(0, 0, 0))
    >>> for points, colors in clouds:
    ...     out = tracker.step(points, colors)
    ...     out.joints, out.confidence
    """

    def __init__(self, hand: HandMeasurements, settings: TrackerSettings | None = None,
                 viewpoint=(0.0, 0.0, 0.0), skin=None, viewpoints=None, frustum=None):
        self.hand = hand
        self.frustum = frustum
        self.settings = settings or TrackerSettings()
        self.viewpoint = np.asarray(viewpoint, dtype=float).reshape(3)
        # where visibility is judged from: the rig's cameras, else the one viewpoint
        self.views = (self.viewpoint if viewpoints is None
                      else np.asarray(viewpoints, dtype=float))
        self.skin = skin
        band = self.settings.hold_support
        if band is not None and not (len(band) == 2 and 0.0 <= band[0] < band[1]):
            raise ValueError(f"hold_support must be two ratios 0 <= full < free, not {band}")
        digits = self.settings.hold_digits
        if digits is not None and (not isinstance(digits, (tuple, list, set, frozenset))
                                   or not set(digits) <= {"thumb", *FINGERS}):
            raise ValueError(f"hold_digits must name digits of thumb, {', '.join(FINGERS)}; "
                             f"not {digits!r}")
        self._build(hand)
        self.size_estimate = None     # the latest SizeEstimate once sized
        self.sizer = self._make_sizer()
        rs = self.settings.recovery_frames
        self.recovery = Recovery(retry_frames=rs) if rs is not None else None
        fs = replace(self.settings.fit, viewpoint=tuple(self.viewpoint))
        self.fit_settings = fs
        self._samples = None          # the fitted model's surface points (E2, filters)
        self._prev = None             # last two model poses of the fitted variant
        self._prev2 = None
        self._lost = True
        self._recent = []             # confidences of the last frames
        self._recent_energy = []      # energies of the last tracked frames
        self._init_points = np.zeros((0, 3))  # the hand the last initialisation found
        self._kept = None             # points the d_max filter kept in the last frame
        self._support_ref = None      # each angle's recent most data support (hold_support)
        self._support_ratio = None    # the last frame's support over that

    def _build(self, hand):
        """The models of ``hand``."""
        self.hand = hand
        self.full_model = HandModel.full(hand, palm_ellipsoids=self.settings.palm_ellipsoids)
        self.full_model.distance_name = self.settings.distance
        self.variant = make_variant(self.settings.model, hand,
                                    model=self.full_model if self.settings.model in
                                    ("26", "21", "18") else None)
        self.variant.model.distance_name = self.settings.distance
        # the angles the hold may hold (hold_support): the flexions of hold_digits
        digits = self.settings.hold_digits
        names = self.variant.model.param_names[6:]
        self._holdable = np.array(["flex" in n and (digits is None or n.split("_")[0] in digits)
                                   for n in names])
        # the initialisation's simplified models (6 DOF, then the 9 DOF glove)
        self._init_stages = [make_variant("6", hand), make_variant("9", hand)]
        for v in self._init_stages:
            v.model.distance_name = self.settings.distance
        self._surface_memo = {}
        rest = hand.rest_joints
        self.hand_length = float(np.linalg.norm(rest[JOINT_INDEX["middle_tip"]]
                                                - rest[JOINT_INDEX["wrist"]]))

    def _make_sizer(self):
        """The online sizer, when the settings ask for one (full-hand variants)."""
        s = self.settings
        if not (s.online_size or s.calibrate_size) or self.variant.name not in ("26", "21", "18"):
            return None
        cfg = s.sizing
        if s.calibrate_size:
            cfg = replace(cfg, first_frames=s.calibrate_frames)
        if s.calibrate_fingers:
            cfg = replace(cfg, fingers=True, palm=True)
        return OnlineSizer(self.hand, viewpoint=tuple(self.viewpoint),
                           viewpoints=None if self.views.ndim == 1 else self.views,
                           cut_mm=s.wrist_cut_mm,
                           palm_ellipsoids=s.palm_ellipsoids, variant=self.variant.name,
                           distance=s.distance, settings=cfg, seed=s.seed)

    def _maybe_calibrate(self, points, near, params, conf):
        """Give the sizer a tracked frame (``points[near]``: before the forearm cut); when
        it sizes the hand, rebuild the models and return this frame's pose with the new
        hand (else ``params`` itself)."""
        if self.sizer is None or self.sizer.done or conf < self.sizer.settings.min_confidence:
            return params
        est = self.sizer.offer(points[near], _to_full26(self.variant, params), conf)
        if est is None:
            return params
        self.size_estimate = est
        self._build(est.hand)
        params = _from_full26(self.variant, est.poses[-1])
        self._samples = self._surface(self.variant.model, params)
        return params

    # -- helpers -------------------------------------------------------------
    def _subset(self, points, n):
        """At most ``n`` of the points, chosen and ordered by where they are
        (:func:`~handtrack.cloud.subsample.spatial_subset`): the fit's further
        subsets then do not depend on the order of the cloud."""
        return points[spatial_subset(points, n, self.settings.seed, ordered=True)]

    def _surface(self, model, params):
        """E2's model points: the surface in front of the forearm cut.

        The points depend on the joint angles (``params[6:]``) only
        (:func:`~handtrack.fit.frame.model_surface_samples` samples them with
        the hand at one place and orientation): those of the last
        :data:`SURFACE_MEMO` angle vectors asked for are kept. Every
        initialisation's open-hand candidates start the 6 and 9 DOF stages at
        the rest angles: their marching cubes ran 4 times an initialisation,
        now once a hand. The points do not depend on what was asked before (a
        resumed run, whose tracker starts without them, finds the same).
        """
        params = np.asarray(params, dtype=float)
        key = (id(model), params[6:].tobytes())
        hit = self._surface_memo.get(key)
        if hit is not None and hit[0] is model:
            return hit[1]
        samples = model_surface_samples(model, params, self.fit_settings.sample_spacing_mm,
                                        self.fit_settings.n_model_points, seed=self.settings.seed)
        samples = samples_in_front(samples, self.settings.wrist_cut_mm)
        if SURFACE_MEMO > 0:
            if len(self._surface_memo) >= SURFACE_MEMO:
                self._surface_memo.pop(next(iter(self._surface_memo)))
            self._surface_memo[key] = (model, samples)
        return samples

    def confidence(self, model, params, points, samples) -> float:
        """The fit's confidence in [0, 1] (see the module's notes)."""
        if len(points) == 0:
            return 0.0
        tol = self.settings.inlier_mm
        # the inlier fraction from at most CONFIDENCE_POINTS of them (evenly strided: the
        # frame's points are in the order of their spatial keys, so a random subset; its
        # standard error ~0.003 at 0.97), the support from all of them
        sub = points if len(points) <= CONFIDENCE_POINTS else \
            points[strided_subset(len(points), CONFIDENCE_POINTS)]
        d = model.distance(sub, params)
        inliers = float(np.mean(np.abs(d) < tol))
        mode = self.settings.confidence_visibility
        if mode == "auto":
            mode = "occlusion" if self.views.ndim > 1 else "normal"
        vis = visible_samples(model, params, samples, self.views, mode,
                              min_views=self.fit_settings.min_views, frustum=self.frustum)
        X = model.attached_points(samples.local, samples.bones, params)[vis]
        if len(X) == 0:
            return 0.0
        dist, _ = NearestGrid(points).query(X, max_distance=4 * tol)
        support = float(np.mean(dist < 2 * tol))
        return inliers * support

    def _nearest_valid(self, model_params):
        """The valid pose (the variant's constraints) nearest a model pose."""
        v = self.variant
        return v.to_full(v.project(v.from_full(model_params)))

    def _escape_threshold(self) -> float:
        """Confidence under which a fit is relaunched from shifted fingers."""
        s = self.settings
        if len(self._recent) < 3:
            return s.escape_below
        return min(s.escape_below, s.escape_relative * float(np.median(self._recent)))

    def _pinned_poor(self, params, conf) -> bool:
        """A finger's PIP at its upper limit and the confidence below
        ``escape_pinned`` times the recent median (see the settings)."""
        s = self.settings
        if s.escape_pinned is None or len(self._recent) < 3 or \
                conf >= s.escape_pinned * float(np.median(self._recent)):
            return False
        hi = self.variant.model.upper
        return bool(np.any(np.asarray(params)[_PIPS] >= hi[_PIPS] - np.radians(1.0)))

    def _fit(self, variant, points, start, samples, max_iter=None, extra_terms=(),
             crossing: bool = False):
        fs = self.fit_settings if max_iter is None else replace(self.fit_settings,
                                                                max_iter=max_iter)
        w = self.settings.crossing_weight
        full = tuple(variant.model.param_names) == PARAM_NAMES
        if crossing and w > 0 and full:
            extra_terms = (*extra_terms, (FingerCrossing(), w))
        if self.settings.dip_coupling > 0 and full:
            extra_terms = (*extra_terms, (DipPipCoupling(), self.settings.dip_coupling))
        return fit_frame(variant, points, start, fs, model_samples=samples,
                         viewpoint=self.views, extra_terms=extra_terms,
                         frustum=self.frustum)

    def _hold_weights(self):
        """Each angle's share of the hold (``hold_support``), from the last frame's data
        support over its recent most; None: every angle (``hold_support`` None)."""
        band = self.settings.hold_support
        if band is None:
            return None
        if self._support_ratio is None:
            return np.zeros(self.variant.model.n_params - 6)
        full, free = band
        w = np.clip((free - self._support_ratio[6:]) / (free - full), 0.0, 1.0)
        return np.where(self._holdable, w, 0.0)

    def _note_support(self, support) -> None:
        """Keep the kept fit's data support per parameter (:attr:`FrameResult.support`)
        and its ratio to a slowly forgetting maximum of the fitted frames' (kept across a
        loss of the hand: a thumb hidden when the hand comes back is measured against
        how it was seen before)."""
        if support is None:
            self._support_ratio = None
            return
        ref = self._support_ref
        ref = support.copy() if ref is None else np.maximum(ref * SUPPORT_DECAY, support)
        self._support_ref = ref
        self._support_ratio = support / np.maximum(ref, 1e-12)

    def _fit_from(self, P, start, status, prior):
        """A frame's first fit, from ``start`` with the ``prior`` terms; when it ends far
        above the recent energies (``recheck_above``), also from the last pose, keeping
        the lower. Returns ``(fit, iterations)``."""
        s = self.settings
        res = self._fit(self.variant, P, start, self._samples, extra_terms=prior)
        n_iter = res.iterations
        if (s.recheck_above is not None and status == "tracked" and start is not self._prev
                and len(self._recent_energy) >= 3
                and res.energy > s.recheck_above * float(np.median(self._recent_energy))):
            r2 = self._fit(self.variant, P, self._prev, self._samples, extra_terms=prior)
            n_iter += r2.iterations
            if r2.energy < res.energy:
                res = r2
        return res, n_iter

    def start_from(self, params) -> None:
        """Track on from a known pose (a manual first frame, as in the report).

        Parameters
        ----------
        params : array_like, shape (26,)
            Full-model pose; for the '9' and '6' variants it is mapped to
            their model.
        """
        a = _from_full26(self.variant, np.asarray(params, dtype=float))
        self._samples = self._surface(self.variant.model, a)
        self._prev, self._prev2 = a, None
        self._lost = False

    def predicted_region(self, steps: int = 1, margin_mm: float = 25.0):
        """Where the hand can be ``steps`` frames after the last fit (issue 10).

        Returns ``(centres (M, 3), radii (M,))``, world mm
        (:func:`handtrack.fit.region.predicted_region`), or None while the hand
        is not tracked (it must be looked for in the whole view).
        """
        if self._lost or self._prev is None or self._samples is None:
            return None
        from handtrack.fit.region import predicted_region

        return predicted_region(self.variant.model, self._samples, self._prev, self._prev2,
                                steps, margin_mm, self._nearest_valid)

    # -- initialisation ---------------------------------------------------------
    def initialise(self, points, colors=None):
        """Find the hand in a raw cloud and fit it from scratch.

        Returns
        -------
        params : ndarray
            The fitted variant's model pose (None when no hand was found).
        energy : float
        n_iter : int
        n_points : int
            The hand's points found in the cloud.
        confidence : float
            The fit's confidence on those points.
        """
        seg = segment_hand(points, colors, self.viewpoint, self.skin, self.hand_length)
        P = np.asarray(points, dtype=float)[seg.mask]
        if len(P) < 50:
            return None, np.inf, 0, len(P), 0.0
        Pi = self._subset(P, self.settings.init_points)
        self._init_points = Pi
        it = self.settings.init_iter
        stages = self._init_stages
        target = self.variant
        best = (None, np.inf, 0, -1.0)
        axis = seg.axis if seg.forearm_cut else None
        opens = global_pose_candidates(Pi, self.hand, self.viewpoint, axis)
        # open-hand starts through the simplified models; the hand as last seen, directly
        cands = [(c, stages) for c in opens]
        if self.recovery is not None:
            cands += [(c, ()) for c in recovery_candidates(self.recovery.last, Pi, opens)]
        for cand, cand_stages in cands:
            full = cand
            n_iter = 0
            for v in cand_stages:
                start = _from_full26(v, full)
                samples = self._surface(v.model, start)
                res = self._fit(v, Pi, start, samples, max_iter=it)
                full = _to_full26(v, res.params_full)
                n_iter += res.iterations
            start = _from_full26(target, full)
            samples = self._surface(target.model, start)
            res = self._fit(target, Pi, start, samples, max_iter=it)
            n_iter += res.iterations
            Pc = Pi
            cut = self.settings.wrist_cut_mm
            for _ in range(2 if cut is not None else 0):  # the forearm cut follows the fit
                Pcut = Pi[~behind_wrist(Pi, _to_full26(target, res.params_full), cut)]
                if len(Pcut) < 50:  # a fit gone astray (a cloud not in mm) cuts everything
                    break
                Pc = Pcut
                res = self._fit(target, Pc, res.params_full, samples, max_iter=it)
                n_iter += res.iterations
            # candidates fit different points: compare them by confidence
            conf = self.confidence(target.model, res.params_full, Pc, samples)
            if best[0] is None or conf > best[3]:
                best = (res.params_full, res.energy, n_iter, conf)
        return best[0], best[1], best[2], len(P), best[3]

    # -- tracking -----------------------------------------------------------
    def step(self, points, colors=None, search=None, region=None) -> FrameOutput:
        """Track one frame.

        Parameters
        ----------
        points : ndarray, shape (N, 3)
            The frame's cloud (world, mm); may be empty. Rows with a NaN or
            infinite coordinate are dropped (counted in ``n_nonfinite``).
        colors : ndarray of uint8, shape (N, 3), optional
        search : callable, optional
            ``search() -> (points, colors)``: the frame's whole view, when
            ``points`` is only the region where the hand was predicted
            (:meth:`predicted_region`). Called when the hand is looked for
            afresh: the first frame, a lost hand, a region with (almost) no
            points, and the re-initialisation after a poor fit or a jump.
        region : (centres, radii), optional
            The region ``points`` were reconstructed in: a fit whose joints
            reach its border re-initialises in the whole view (a jump out of
            the region, :func:`handtrack.fit.region.leaves_region`).

        Returns
        -------
        FrameOutput
        """
        t0 = time.perf_counter()
        s = self.settings
        model = self.variant.model
        points = np.asarray(points, dtype=float).reshape(-1, 3)
        # issue 10: a region's cloud is not enough to find the hand: ask for the whole view
        if search is not None and (self._lost or self._prev is None or len(points) < 50):
            points, colors = search()
            points = np.asarray(points, dtype=float).reshape(-1, 3)
            search = None
        finite = np.isfinite(points).all(axis=1)
        n_bad = int(len(points) - np.count_nonzero(finite))
        if n_bad:
            points = points[finite]
            colors = None if colors is None else np.asarray(colors)[finite]
        nan26 = np.full(26, np.nan)
        empty = FrameOutput(nan26, np.full(self.variant.n_free, np.nan), np.full((21, 3), np.nan),
                            n_nonfinite=n_bad)
        if len(points) < 50:
            # the hand left the view: it may come back anywhere
            self._lost = True
            empty.time_ms = (time.perf_counter() - t0) * 1e3
            return empty
        status = "tracked"
        if self._lost or self._prev is None:
            params, energy, n_iter, _, _ = self.initialise(points, colors)
            if params is None:
                empty.time_ms = (time.perf_counter() - t0) * 1e3
                return empty
            self._samples = self._surface(model, params)
            self._prev, self._prev2 = params, None
            status = "init"
            start = params
        else:
            start = self._prev
            if s.predict and self._prev2 is not None:
                start = self._nearest_valid(self._prev + (self._prev - self._prev2))
            n_iter = 0
        # report 2.3: drop points far from the previous hand
        from handtrack.cloud.distance_filter import within_distance

        t_filter = time.perf_counter()
        surf = model.attached_points(self._samples.local, self._samples.bones, self._prev)
        keep = within_distance(points, surf, s.d_max)
        cut = np.zeros(len(points), dtype=bool)
        if s.wrist_cut_mm is not None:  # tested on the kept points only (the same mask)
            idx = np.flatnonzero(keep)
            cut[idx] = behind_wrist(points[idx], start, s.wrist_cut_mm)
        if colors is not None and s.skin_filter:
            # report 2.3's colour filter, trusted while it leaves most of the hand
            idx = np.flatnonzero(keep)
            skin = _skin_mask(np.asarray(colors)[idx], self.skin)
            if skin is not None and len(idx) and np.mean(skin[~cut[idx]]) >= s.skin_min_fraction:
                keep[idx[~skin]] = False
        near = keep  # before the forearm cut: for the online sizing
        keep = keep & ~cut
        P = points[keep]
        # a hand that moved beyond d_max leaves most of its points behind the filter
        n_kept = len(P)
        if n_kept < 50 and search is not None:  # issue 10: the region missed the hand
            return self.step(*search())
        dropped = status != "init" and self._kept is not None and n_kept < 0.6 * self._kept
        self._kept = n_kept
        P = self._subset(P, s.max_points)
        filter_ms = (time.perf_counter() - t_filter) * 1e3
        if len(P) < 50:
            self._lost = True
            empty.time_ms = (time.perf_counter() - t0) * 1e3
            empty.status = "lost"
            return empty
        smooth = ((TemporalPrior(start), s.smoothing),) \
            if s.smoothing > 0 and status == "tracked" else ()
        # the last pose is held only when it was a confident fit: not a local minimum the
        # escape has yet to leave, nor a pose start_from gave a fresh tracker
        held = s.hold > 0 and status == "tracked" and bool(self._recent) and \
            self._recent[-1] >= self._escape_threshold()
        weights = self._hold_weights() if held else None
        held = held and (weights is None or bool(np.any(weights > 0)))
        prior = (*smooth, (PoseHold(self._prev, weights=weights), s.hold)) if held else smooth
        res, it = self._fit_from(P, start, status, prior)
        n_iter += it
        conf = self.confidence(model, res.params_full, P, self._samples)
        if held and conf < self._escape_threshold():
            # a poor fit: the hand moved more than the hold lets it, or the fit fell into a
            # local minimum, which the escape leaves best from where the data alone take
            # it (tests/fit/test_tracker.py's escape): the frame again without the hold
            res, it = self._fit_from(P, start, status, smooth)
            n_iter += it
            conf = self.confidence(model, res.params_full, P, self._samples)
            held = False
        if status == "tracked":
            self._recent_energy = (self._recent_energy + [res.energy])[-15:]
        if s.escape and self.variant.name in ("26", "21", "18") and (
                conf < self._escape_threshold() or self._pinned_poor(res.params_full, conf)):
            for direction in (+1, -1):
                shifted = self._nearest_valid(shifted_fingers(res.params_full, direction))
                r2 = self._fit(self.variant, P, shifted, self._samples, crossing=True)
                n_iter += r2.iterations
                # energies of fits started apart count different visible model points:
                # compare the candidates by the one score they share, the confidence
                c2 = self.confidence(model, r2.params_full, P, self._samples)
                if c2 > conf:
                    res, conf, status = r2, c2, "escaped"
        if search is not None and region is not None and not dropped:
            from handtrack.fit.region import leaves_region

            dropped = leaves_region(model.attached_points(
                self._samples.local[::3], self._samples.bones[::3], res.params_full), region)
        retry = self.recovery is not None and status != "init" and self.recovery.retry(conf)
        if s.reinit_below is not None and (conf < s.reinit_below or dropped or retry):
            # still poor: the hand may have moved beyond d_max, or the fit drifted;
            # find it afresh in the whole cloud and keep whichever is more confident
            if search is not None:  # issue 10: look in the whole view
                points, colors = search()
                points = np.asarray(points, dtype=float).reshape(-1, 3)
                finite = np.isfinite(points).all(axis=1)
                if not finite.all():
                    points = points[finite]
                    colors = None if colors is None else np.asarray(colors)[finite]
            params, energy, it2, _, c2 = self.initialise(points, colors)
            n_iter += it2
            # judge both fits on the same points: the hand the initialisation found
            if params is not None and c2 > 0.05 + self.confidence(
                    model, res.params_full, self._init_points, self._samples):
                self._samples = self._surface(model, params)
                res = replace(res, params_full=params,
                              params_free=self.variant.from_full(params), energy=energy,
                              e1=float("nan"), e2=float("nan"), support=None)
                conf, status = c2, "reinit"
        if self.recovery is not None:
            if status in ("init", "reinit"):
                self.recovery.started()
            self.recovery.seen(_to_full26(self.variant, res.params_full), P, conf,
                               self._escape_threshold())
        self._recent = (self._recent + [conf])[-15:]
        self._lost = conf < s.lost_below
        if self._lost:
            status = "lost"
        # a frame with angles held is not the data's pose: the sizer does without it
        params = res.params_full if held and status == "tracked" else \
            self._maybe_calibrate(points, near, res.params_full, conf)
        if params is not res.params_full:  # the hand was just sized: its refitted pose
            res = replace(res, params_full=params, params_free=self.variant.from_full(params))
            model = self.variant.model
            conf = self.confidence(model, params, P, self._samples)
            status = "sized"
        self._note_support(None if status in ("lost", "sized") else res.support)
        # after a jump (re-initialised, or the hand re-sized) there is no velocity
        restarted = status in ("reinit", "sized")
        self._prev2, self._prev = (None if restarted else self._prev), res.params_full
        full26 = _to_full26(self.variant, res.params_full)
        joints, free = self.full_model.joints(full26), res.params_free
        if status == "lost":  # not a fit: nothing of it is written as one
            full26, joints, free = nan26, np.full((21, 3), np.nan), np.full_like(free, np.nan)
        return FrameOutput(
            params=full26, free=free, joints=joints,
            energy=res.energy, e1=res.e1, e2=res.e2, iterations=n_iter,
            time_ms=(time.perf_counter() - t0) * 1e3, filter_ms=filter_ms, confidence=conf,
            n_points=len(P), status=status, n_nonfinite=n_bad)
