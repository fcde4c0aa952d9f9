"""Posture recognition frame by frame, and the online recogniser.

Each posture ``k`` of a vocabulary is a template: the features ``t_k`` of the
model in that pose (:mod:`handtrack.posture.features`, size- and
view-independent), a tolerance ``s_k`` per feature and a weight ``w_k``
(0 for the features it ignores). A hand's features ``x`` score against it by
a Gaussian log-likelihood and a goodness of fit::

    nll_k = 0.5 sum_d w_kd ((x_d - t_kd) / s_kd)^2 + sum_d w_kd log(s_kd / s_d)
    fit_k = exp(-0.5 sum_d w_kd ((x_d - t_kd) / s_kd)^2 / sum_d w_kd)

(``s_d`` the vocabulary's default tolerance of the feature: a template that
loosens a feature pays for it). The best posture is the least ``nll``; its
``fit`` is the frame's score. The frame is ``unknown`` when that score is
under ``min_score``, when one of its features is more than ``max_z``
tolerances off, or when the second best is within ``margin`` of the best
(ambiguous). The temporal filter then keeps labels from flickering:

* hysteresis: the label shown stays while its own ``nll`` is within
  ``hysteresis`` of the best and its score at least half ``min_score``;
* minimum duration: a new label (``unknown`` included) replaces it only after
  winning ``min_frames`` frames in a row; a frame that is ``unknown`` only because
  the new label, still the nearest posture, missed a threshold (``min_score``,
  ``max_z``, ``margin``) neither counts nor breaks the row (a tracked hold whose
  features cross a tolerance every other frame, from the fit's frame-to-frame
  jitter, otherwise kept the previous letter shown through it).

The filter is causal (it delays a change by ``min_frames - 1`` frames), so
the same object serves a live tracking loop (:class:`GestureRecognizer`,
``update`` per frame) and a recorded sequence (:func:`recognize_sequence`).

>>> rec = GestureRecognizer(load_vocabulary("gestures"))          # doctest: +SKIP
>>> for joints in frames:
...     lab = rec.update(joints)       # FrameLabel(posture='fist', score=0.91, ...)
>>> rec.segments()                     # [Segment(start=40, end=52, name='grab', score=0.9)]
"""

from __future__ import annotations

from dataclasses import dataclass

import numba
import numpy as np

from handtrack.posture.features import FEATURE_KIND, FEATURE_NAMES, posture_features

__all__ = ["UNKNOWN", "FrameLabel", "PostureClassifier", "TemporalFilter",
           "GestureRecognizer", "ViewFrame", "recognize_sequence"]

#: The label of a frame that matches no posture well enough.
UNKNOWN = "unknown"


@dataclass
class ViewFrame:
    """The camera's axes in the world frame: image right, image down, viewing direction.

    Left and right of the swipes, the up of ``pointing`` and the plane the
    letters' paths are drawn in come from it.
    """

    right: np.ndarray
    down: np.ndarray
    forward: np.ndarray

    @classmethod
    def default(cls) -> "ViewFrame":
        """A camera at the world origin looking along +z, image y down (OpenCV axes)."""
        return cls(np.array([1.0, 0, 0]), np.array([0, 1.0, 0]), np.array([0, 0, 1.0]))

    @classmethod
    def from_rotation(cls, R) -> "ViewFrame":
        """From a camera's world -> camera rotation ``R`` (rows: x right, y down, z forward)."""
        R = np.asarray(R, float)
        return cls(R[0].copy(), R[1].copy(), R[2].copy())

    @classmethod
    def from_direction(cls, direction) -> "ViewFrame":
        """A viewer looking along ``direction`` with the image's down as close to world +y
        as it can be."""
        f = np.asarray(direction, float)
        f = f / np.linalg.norm(f)
        d = np.array([0.0, 1.0, 0.0]) - f[1] * f
        if np.linalg.norm(d) < 1e-6:
            d = np.array([0.0, 0.0, 1.0]) - f[2] * f
        d = d / np.linalg.norm(d)
        return cls(np.cross(d, f), d, f)


@dataclass
class FrameLabel:
    """What the recogniser says of one frame.

    Attributes
    ----------
    frame : int
    posture : str
        The filtered label (a posture name or ``unknown``).
    score : float
        The goodness of fit of ``posture`` in this frame (0..1; 0 for unknown
        or a missing hand).
    raw : str
        This frame's own best label before the temporal filter.
    raw_score : float
    """

    frame: int
    posture: str
    score: float
    raw: str
    raw_score: float


@numba.njit(cache=True, nogil=True)
def _score_kernel(x, T, invS, W, penalty, wsum, nll, fit, zmax):
    """``nll``, ``fit`` and the largest ``|z|`` (K,) of features ``x`` (D,) against the
    templates (K, D)."""
    K, D = T.shape
    for k in range(K):
        q = 0.0
        m = 0.0
        for d in range(D):
            w = W[k, d]
            if w != 0.0:
                z = (x[d] - T[k, d]) * invS[k, d]
                q += w * z * z
                m = max(m, abs(z))
        nll[k] = 0.5 * q + penalty[k]
        fit[k] = np.exp(-0.5 * q / wsum[k])
        zmax[k] = m


@numba.njit(cache=True, nogil=True)
def _best_two(nll, idx):
    """The indices (into ``nll``) of the least and second least of ``nll[idx]``."""
    b, s = -1, -1
    for i in idx:
        v = nll[i]
        if b < 0 or v < nll[b]:
            s, b = b, i
        elif s < 0 or v < nll[s]:
            s = i
    return b, s


class PostureClassifier:
    """Scores a hand against every posture of a vocabulary (no state).

    Parameters
    ----------
    vocabulary : Vocabulary
    side : {'right', 'left'}
    view : ViewFrame, optional
        The camera's axes (for the ``pointing`` feature); default
        :meth:`ViewFrame.default`.
    """

    def __init__(self, vocabulary, side: str = "right", view: ViewFrame | None = None):
        self.vocabulary = vocabulary
        self.side = side
        self.view = view or ViewFrame.default()
        self.up = -np.asarray(self.view.down, float)
        names, T, S, W = vocabulary.templates()
        self.names = names
        self.T, self.W = T, W
        self.invS = 1.0 / S
        base = np.array([vocabulary.tolerance.get(n, vocabulary.tolerance[FEATURE_KIND[n]])
                         for n in FEATURE_NAMES])
        self.penalty = (W * np.log(S / base[None, :])).sum(axis=1)
        self.wsum = np.maximum(W.sum(axis=1), 1.0)
        self.static = np.array([not vocabulary.postures[n].dynamic for n in names])
        self.static_idx = np.nonzero(self.static)[0].astype(np.int64)
        r = vocabulary.recognition
        self.min_score, self.margin = float(r["min_score"]), float(r["margin"])
        self.hysteresis = float(r["hysteresis"])
        self.max_z = float(r.get("max_z", 4.0))
        self._zmax = np.empty(len(names))  # of the last scores() call
        self.index = {n: k for k, n in enumerate(names)}

    def features(self, joints) -> np.ndarray:
        """The hand's features (D,)."""
        return posture_features(joints, self.side, self.up)

    def scores(self, x) -> tuple[np.ndarray, np.ndarray]:
        """``(nll, fit)`` of features ``x`` against every posture, each (K,)."""
        nll = np.empty(len(self.names))
        fit = np.empty(len(self.names))
        _score_kernel(np.asarray(x, np.float64), self.T, self.invS, self.W, self.penalty,
                      self.wsum, nll, fit, self._zmax)
        return nll, fit

    def decide(self, nll, fit, current: str | None = None) -> tuple[str, float]:
        """The raw label and its score from :meth:`scores`, with hysteresis toward
        ``current`` (the filtered label shown now)."""
        raw, score, _ = self.decide_both(nll, fit, current)
        return raw, score

    def decide_both(self, nll, fit, current: str | None = None) -> tuple[str, float, str]:
        """``(raw, score, best)``: :meth:`decide`'s label and score, and the label
        the frame gives without the hysteresis (``raw`` unless the hysteresis
        keeps ``current``)."""
        if not np.isfinite(nll[0]):
            return UNKNOWN, 0.0, UNKNOWN
        b, second = _best_two(nll, self.static_idx)
        if fit[b] < self.min_score or self._zmax[b] > self.max_z or (
                second >= 0 and nll[second] - nll[b] < self.margin):
            best, score = UNKNOWN, 0.0
        else:
            best, score = self.names[b], float(fit[b])
        if current is not None and current in self.index:
            c = self.index[current]
            if (self.static[c] and nll[c] - nll[b] <= self.hysteresis
                    and fit[c] >= 0.5 * self.min_score):
                return current, float(fit[c]), best
        return best, score, best

    def classify(self, joints) -> tuple[str, float]:
        """The label and score of one hand, without any temporal filter."""
        nll, fit = self.scores(self.features(joints))
        return self.decide(nll, fit)


class TemporalFilter:
    """Minimum duration: a new label must win ``min_frames`` frames in a row.

    A label (a posture or ``unknown``) replaces the one shown after it was the
    frame's own winner ``min_frames`` frames in a row, the last of them also
    with the hysteresis toward the label shown (``best``: the winner without
    hysteresis, ``raw``: with it). So the frames in which the label shown is
    only kept by the hysteresis count toward the new one's duration, and the
    hysteresis and the minimum duration do not add up to a longer delay.

    Parameters
    ----------
    min_frames : int
        1: no filtering.
    """

    def __init__(self, min_frames: int = 3):
        self.min_frames = max(1, int(min_frames))
        self.current = UNKNOWN
        self._cand, self._count = None, 0

    def update(self, raw: str, best: str | None = None, nearest: str | None = None) -> str:
        """The filtered label after this frame's ``raw`` label (with hysteresis
        toward the label shown), ``best`` (without; default ``raw``) and
        ``nearest`` (the posture of least ``nll``, whether or not it passed the
        thresholds; default None)."""
        best = raw if best is None else best
        if best == UNKNOWN and nearest is not None and nearest == self._cand \
                and nearest != self.current:
            return self.current  # a near miss of the label on its way in: the row holds
        if best == self.current:
            self._cand, self._count = None, 0
        elif best == self._cand:
            self._count += 1
        else:
            self._cand, self._count = best, 1
        if raw == self._cand and self._count >= self.min_frames:
            self.current, self._cand, self._count = self._cand, None, 0
        return self.current


class GestureRecognizer:
    """The online recogniser: feed it each frame's joints, read the labels.

    It labels each frame as it comes (:meth:`update`), keeps what it needs
    (features, palm centre and fingertips per frame) and finds the dynamic
    gestures over the frames seen so far (:meth:`segments`).

    Parameters
    ----------
    vocabulary : Vocabulary
    side : {'right', 'left'}
    view : ViewFrame, optional
        The camera's axes in the world frame (left/right of swipes, up).
    """

    def __init__(self, vocabulary, side: str = "right", view: ViewFrame | None = None):
        self.vocabulary = vocabulary
        self.classifier = PostureClassifier(vocabulary, side, view)
        self.filter = TemporalFilter(vocabulary.recognition["min_frames"])
        self.side = side
        self.view = self.classifier.view
        self.frames: list[int] = []
        self.labels: list[FrameLabel] = []
        self._feat: list[np.ndarray] = []
        self._fit: list[np.ndarray] = []
        self._nll: list[np.ndarray] = []
        self._joints: list[np.ndarray] = []

    def update(self, joints, frame: int | None = None) -> FrameLabel:
        """Label one frame.

        Parameters
        ----------
        joints : array_like, shape (21, 3), or None
            The fitted joints (mm, world frame); None or NaN for a frame not
            fitted (labelled unknown).
        frame : int, optional
            The frame number (default: one more than the last).
        """
        f = (self.frames[-1] + 1 if self.frames else 0) if frame is None else int(frame)
        c = self.classifier
        if joints is None:
            X = np.full((21, 3), np.nan)
        else:
            X = np.asarray(joints, float).reshape(21, 3)
        x = c.features(X)
        nll, fit = c.scores(x)
        cur = self.filter.current if self.filter.current != UNKNOWN else None
        raw, rs, best = c.decide_both(nll, fit, cur)
        nearest = None
        if np.isfinite(nll[0]):
            b, _ = _best_two(nll, c.static_idx)
            nearest = c.names[b] if b >= 0 else None
        lab = self.filter.update(raw, best, nearest)
        score = 0.0 if lab == UNKNOWN or not np.isfinite(fit).all() else \
            float(fit[c.index[lab]])
        out = FrameLabel(f, lab, score, raw, rs)
        self.frames.append(f)
        self.labels.append(out)
        self._feat.append(x)
        self._fit.append(fit)
        self._nll.append(nll)
        self._joints.append(X)
        return out

    @property
    def features(self) -> np.ndarray:
        """(F, D) features of the frames seen."""
        return np.array(self._feat).reshape(-1, len(FEATURE_NAMES))

    def segments(self) -> list:
        """The dynamic gestures found in the frames seen so far (list of Segment)."""
        from handtrack.posture.dynamic import find_segments

        if not self.frames:
            return []
        return find_segments(np.array(self.frames), [lb.posture for lb in self.labels],
                             self.features, np.array(self._nll), np.array(self._fit),
                             np.array(self._joints),
                             self.classifier, self.view, self.side)


def recognize_sequence(frames, joints, vocabulary, side: str = "right",
                       view: ViewFrame | None = None):
    """Label a whole sequence with the online recogniser.

    Parameters
    ----------
    frames : array_like of int, shape (F,)
    joints : array_like, shape (F, 21, 3)
        NaN rows for frames not fitted.
    vocabulary : Vocabulary
    side : {'right', 'left'}
    view : ViewFrame, optional

    Returns
    -------
    labels : list of FrameLabel
    segments : list of Segment
    """
    rec = GestureRecognizer(vocabulary, side, view)
    J = np.asarray(joints, float).reshape(-1, 21, 3)
    for f, X in zip(np.asarray(frames, int), J, strict=True):
        rec.update(X, int(f))
    return rec.labels, rec.segments()
