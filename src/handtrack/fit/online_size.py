"""Online sizing: the tracker estimates the hand's size while it tracks.

When a sequence comes without a hand.yaml, the tracker starts with the
default hand and sizes it from the frames it tracks confidently, as hmodel
does online (Tagliasacchi et al. 2015; Tkach et al. 2017, "online generative
model personalization"), here in stages of the batch estimate of
:func:`handtrack.fit.size.estimate_hand_size`:

1. **first size**, once ``first_frames`` confident frames are in (default the
   first: the frames before it are tracked with the unsized hand): the overall
   scale, from those frames;
2. **refinements**, at each count of ``refine_at`` confident frames: the
   scale again (and, when asked, a length per digit and the palm's width and
   length), from up to ``refine_frames`` frames spread over all the confident
   frames so far, searched in a narrow range about the current hand.

Each estimate is made in rounds. The clouds are kept as the tracker's
distance filter left them, *before* the forearm cut: the cut (a plane a fixed
distance in front of the model's wrist) depends on where the model's wrist
sits, and a model too large for the hand puts its wrist behind the true one,
so a cloud cut at its pose keeps forearm points that pull the size up
(measured: a 0.85x hand sized 0.92x). So every round cuts each cloud afresh
at its pose fitted with the current size, estimates, and repeats until the
scale moves by less than ``xtol`` (at most ``rounds`` rounds).

The refinements search the overall scale and the palm's width jointly
(``proportions``): with the scale alone a hand with a wider palm was sized
as a larger hand, its digits too long. The digits' lengths and the palm's
length are left to the overall scale: the energy sees them weakly and with
the shape's bias (the ellipsoid model's best fit to a capsule or a pronated
hand is not that hand: from the true poses digits came out 3-7 % long; a
joint search of the digits' size shrank the pronated hand's palm 17 % and
lengthened its digits 7 %), see ``benchmarks/bench_sizing.py``. Each
estimate's clouds are cut ``cut_mm`` (25) in front of the model's wrist,
farther than the tracker's 10: less of the forearm and wrist, whose points
pulled the size up.

>>> sizer = OnlineSizer(default_hand(), viewpoint=(0, 0, 0))          # doctest: +SKIP
>>> est = sizer.offer(points, pose26, confidence)   # None, or a new SizeEstimate
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from handtrack.fit.forearm_cut import behind_wrist
from handtrack.fit.size import DIGITS, SizeEstimate, estimate_hand_size, proportioned_hand
from handtrack.model.hand import HandMeasurements

__all__ = ["OnlineSizeSettings", "OnlineSizer"]


@dataclass
class OnlineSizeSettings:
    """Settings of the online sizing.

    Attributes
    ----------
    min_confidence : float
        Frames tracked at least this confidently are used.
    first_frames : int
        Confident frames of the first size.
    refine_at : tuple of int
        Counts of confident frames at which the size is refined.
    refine_frames : int
        Frames (spread over the confident ones so far) of a refinement. 6: with
        4, a stereo run's refinements jumped by 4-5 % from one to the next (the
        1.0x hand 1.014, 0.951, 0.999, 0.925), the last one deciding. On
        bench_sizing (1.0x, 0.85x and wide palm, depth and stereo) 6 put every
        bone within 5 % (worst 4.6 %; with 4 the 1.0x and 0.85x hands from
        stereo 5.5-7.5 %); 8 did as well there but sized the 14-frame wide palm
        of tests/fit/test_online_size.py 5.4 % wide. The whole benchmark with 6:
        bones within 5 % on 8 of 14 from depth (as with 4) and 8 from stereo
        (5 with 4), every hand of the default's proportions; on the pronated
        hands 5 (6 with 4, 7 with 8: the same noise). About 3 s more of sizing
        in a 30-frame run.
    fingers : bool
        Also estimate a length scale per digit (in the refinements).
    palm : bool
        Also estimate the palm's width and length (in the refinements).
    proportions : bool
        In the refinements, search the overall scale and the palm's width
        jointly (:func:`handtrack.fit.size.estimate_hand_size`'s
        ``proportions``); ignored when ``fingers`` or ``palm`` is set.
    proportion_evals : int
        Most trial hands of that search.
    proportion_length : bool or 'digits'
        That search also varies the palm's length (measured worse: off).
    proportion_digits : bool
        That search also varies one size of the five digits (measured worse
        on the pronated hands: off).
    proportion_range : float
        That search keeps each of its numbers within
        ``1 +- proportion_range`` of the current hand.
    cut_mm : float or None
        The sizing's own forearm cut (mm in front of the model's wrist) of the
        clouds and of E2's model points; None: the tracker's. Farther than the
        tracker's: the forearm's points that a cut at a too-large model's
        wrist keeps pull the size up, and the wrist's region says little of
        the size.
    scale_bounds : (float, float)
        Range of the first size's overall scale (times the input hand).
    refine_range : float
        A refinement searches the scale within ``1 +- refine_range`` of the
        current size.
    rounds : int
        Most cut-and-estimate rounds of one estimate.
    xtol : float
        Resolution of the scale; the rounds stop when it moves less.
    n_points : int
        Cloud points kept per frame.
    """

    min_confidence: float = 0.7
    first_frames: int = 1
    refine_at: tuple = (4, 12, 25)
    refine_frames: int = 6
    fingers: bool = False
    palm: bool = False
    proportions: bool = True
    proportion_evals: int = 40
    proportion_range: float = 0.15
    proportion_length: bool = False
    proportion_digits: bool = False
    cut_mm: float | None = 25.0
    scale_bounds: tuple = (0.75, 1.35)
    refine_range: float = 0.06
    rounds: int = 2
    xtol: float = 0.003
    n_points: int = 3000


@dataclass
class _Frame:
    points: np.ndarray
    pose: np.ndarray


@dataclass
class OnlineSizer:
    """Collects confident frames and sizes the hand from them in stages.

    Parameters
    ----------
    hand : HandMeasurements
        The input hand (e.g. the default hand); the estimates are relative
        to it.
    viewpoint : array_like, shape (3,)
    viewpoints : array_like, shape (V, 3) or (K, 2, 3), optional
        A stereo rig's cameras or pairs, for the visibility of the sizing's
        fits (as the tracker's); None for one sensor.
    cut_mm : float or None
        The tracker's forearm cut (mm in front of the wrist).
    palm_ellipsoids : {1, 3}
    variant : str
        The full-hand variant the tracker fits ('26', '21', '18').
    distance : str
        The ellipsoid distance the tracker's models blend.
    settings : OnlineSizeSettings
    seed : int

    Attributes
    ----------
    estimate : SizeEstimate or None
        The latest accepted estimate, relative to the input hand (its
        ``time_s`` and ``n_fits`` summed over every estimate so far).
    history : list of dict
        One entry per estimate made: frame count, scale, seconds, frame fits.
    """

    hand: HandMeasurements
    viewpoint: tuple = (0.0, 0.0, 0.0)
    viewpoints: np.ndarray | None = None
    cut_mm: float | None = 10.0
    palm_ellipsoids: int = 3
    variant: str = "26"
    distance: str = "d3"
    settings: OnlineSizeSettings = field(default_factory=OnlineSizeSettings)
    seed: int = 0
    estimate: SizeEstimate | None = None
    history: list = field(default_factory=list)

    def __post_init__(self):
        self._frames: list[_Frame] = []
        self._rng = np.random.default_rng(self.seed)
        self._stages = [self.settings.first_frames, *sorted(self.settings.refine_at)]
        self._params = (1.0, np.ones(len(DIGITS)), 1.0, 1.0)  # scale, digits, palm w, l
        self._time = 0.0
        self._fits = 0
        self._cut = self.settings.cut_mm if self.settings.cut_mm is not None else self.cut_mm
        st = self.settings
        # the joint search's digit size scales each digit whole (radii with length)
        self._digit_radii = bool(st.proportions and st.proportion_digits
                                 and not (st.fingers or st.palm))

    @property
    def done(self) -> bool:
        """Every stage has been run."""
        return not self._stages

    @property
    def current_hand(self) -> HandMeasurements:
        s, k, w, ln = self._params
        return proportioned_hand(self.hand, s, k, w, ln, digit_radii=self._digit_radii)

    def offer(self, points, pose, confidence: float) -> SizeEstimate | None:
        """Give the sizer one tracked frame.

        Parameters
        ----------
        points : ndarray, shape (N, 3)
            The frame's cloud as the tracker's distance filter kept it,
            before the forearm cut (mm).
        pose : ndarray, shape (26,)
            The full-model pose the tracker fitted, with the current hand.
        confidence : float

        Returns
        -------
        SizeEstimate or None
            A new estimate (relative to the input hand, its ``poses[-1]``
            the pose of this frame with the new hand) when this frame
            completed a stage; else None.
        """
        if self.done or confidence < self.settings.min_confidence:
            return None
        P = np.asarray(points, dtype=float)
        if len(P) > 2 * self.settings.n_points:  # what the cuts may leave: enough
            P = P[np.sort(self._rng.choice(len(P), 2 * self.settings.n_points,
                                           replace=False))]
        self._frames.append(_Frame(P, np.asarray(pose, dtype=float).copy()))
        if len(self._frames) < self._stages[0]:
            return None
        first = self.estimate is None
        self._stages.pop(0)
        return self._run(first)

    # -- the estimates ---------------------------------------------------------
    def _pick(self, n: int) -> list[int]:
        """``n`` frames spread over the collected ones, the latest included."""
        m = len(self._frames)
        if m <= n:
            return list(range(m))
        idx = np.unique(np.round(np.linspace(0, m - 1, n)).astype(int))
        return [int(i) for i in idx]

    def _clouds(self, idx, poses):
        out = []
        for i, a in zip(idx, poses, strict=True):
            P = self._frames[i].points
            if self._cut is not None:
                P = P[~behind_wrist(P, a, self._cut)]
            if len(P) > self.settings.n_points:
                P = P[np.sort(self._rng.choice(len(P), self.settings.n_points,
                                               replace=False))]
            out.append(P)
        return out

    def _run(self, first: bool) -> SizeEstimate | None:
        t0 = time.perf_counter()
        st = self.settings
        idx = self._pick(st.first_frames if first else st.refine_frames)
        # the latest frame last: its pose is the one the tracker goes on from
        idx = sorted(idx)
        if idx[-1] != len(self._frames) - 1:
            idx[-1] = len(self._frames) - 1
        poses = [self._frames[i].pose for i in idx]
        hand = self.current_hand
        s_tot, k_tot, w_tot, l_tot = self._params
        bounds = st.scale_bounds if first else (1.0 - st.refine_range, 1.0 + st.refine_range)
        fingers = st.fingers and not first
        palm = st.palm and not first
        proportions = st.proportions and not (first or fingers or palm)
        e_first = None
        est = None
        n_fits = 0
        for r in range(st.rounds):
            clouds = self._clouds(idx, poses)
            joint = proportions and r == 0
            pr = (1.0 - st.proportion_range, 1.0 + st.proportion_range)
            est = estimate_hand_size(clouds, hand, poses, viewpoint=self.viewpoint,
                                     viewpoints=self.viewpoints,
                                     variant=self.variant, fingers=fingers and r == 0,
                                     palm=palm and r == 0,
                                     scale_bounds=pr if joint else bounds,
                                     palm_bounds=pr if joint else (0.85, 1.15),
                                     finger_bounds=pr if joint else (0.85, 1.15),
                                     proportions=joint,
                                     proportion_evals=st.proportion_evals,
                                     proportion_length=st.proportion_length,
                                     proportion_digits=st.proportion_digits,
                                     n_points=st.n_points, xtol=st.xtol,
                                     e2_cut_mm=self._cut,
                                     palm_ellipsoids=self.palm_ellipsoids, seed=self.seed,
                                     distance=self.distance)
            n_fits += est.n_fits
            if e_first is None:
                e_first = est.energy_before
            k = np.array([est.finger_scales[d] for d in DIGITS])
            s_tot, k_tot = s_tot * est.scale, k_tot * k
            w_tot, l_tot = w_tot * est.palm_width, l_tot * est.palm_length
            hand, poses = est.hand, est.poses
            moved = abs(est.scale - 1.0)
            # later rounds: the scale alone, close to where it is
            bounds = (1.0 - 4 * st.xtol - moved, 1.0 + 4 * st.xtol + moved)
            if moved < st.xtol:
                break
        dt = time.perf_counter() - t0
        self._time += dt
        self._fits += n_fits
        self.history.append({"frames": len(self._frames), "scale": float(s_tot),
                             "time_s": dt, "fits": n_fits})
        self._params = (s_tot, k_tot, w_tot, l_tot)
        # the tracker goes on from this frame's pose with the new hand
        for i, a in zip(idx, poses, strict=True):
            self._frames[i].pose = np.asarray(a, dtype=float).copy()
        self.estimate = SizeEstimate(
            hand=hand, scale=float(s_tot),
            finger_scales={d: float(v) for d, v in zip(DIGITS, k_tot, strict=True)},
            energy_before=float(e_first), energy_after=float(est.energy_after),
            poses=list(poses), poses_before=[], n_fits=self._fits, time_s=self._time,
            history=list(self.history), palm_width=float(w_tot), palm_length=float(l_tot))
        return self.estimate
