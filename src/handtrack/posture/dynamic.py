"""Dynamic gestures from the per-frame labels and the joints' trajectories.

Three kinds, each a list of :class:`Segment` (start frame, end frame, name,
score), from the frames of a sequence (or those seen so far):

Transitions (``grab``, ``release``, ``pinch_start``, ``pinch_end``...)
    A held posture followed by another, as the vocabulary's ``transitions``
    name them (``grab: {from: [open], to: [fist]}``; ``*`` is any posture).
    The labels say that it happened; the features say when: with ``a`` the
    median features of the first posture's frames and ``b`` the second's,
    each frame's progress ``p = (x - a).(b - a) / |b - a|^2`` (features in
    units of their tolerance) rises from 0 to 1, and the segment runs from
    the last frame with ``p <= start`` before it passes 0.5 to the first with
    ``p >= end`` after (``motions.transition``: 0.1 and 0.9). Both postures
    must be held ``min_hold`` frames (8): a posture the hand passes through
    between two others is not a gesture's end.
Sideways motions (``wave``, ``swipe_left``, ``swipe_right``)
    The camera-horizontal coordinate (along the camera's image x, so left and
    right as the camera sees them) of the middle fingertip (wave) or the palm
    centre (swipe), in palm lengths, split into one-way moves (runs of frames
    moving faster than 0.015 palm lengths a frame the same way, :func:`swings`).
    A wave is ``swings`` or more consecutive moves of alternate ways, each at
    least ``amplitude`` and at most ``max_frames`` long, at most 8 frames
    apart; a swipe is one move of the palm of at least its ``amplitude``
    within ``max_frames``, outside any wave; ``swipe_left`` moves toward the
    image's left.
Letters with movement (``lsf_j``, ``lsf_z``)
    Frames whose handshape matches the letter's (its log-likelihood within
    ``margin + 2`` of the best static posture's), and in them the moving part
    of the letter's tip; its path in the camera's image plane, seen from the
    signer (mirrored), from its start, in palm lengths, resampled to 24 points
    by arc length, is compared with the letter's path over the stretch that
    matches best (0.6 to 1.4 times the path's length, the palm travelling at
    least 0.4 of the tip's way: the hand draws, not a finger folding): score
    ``exp(-0.5 (rms / tolerance)^2)``, kept when at least ``min_score``; the
    segment is that stretch widened to the whole movement of the hand (while
    the palm centre's speed stays above 20% of its peak in the stretch, by at
    most half the stretch's length on each side; :func:`_whole_movement`).

Only the kinds a vocabulary lists are looked for: transitions when it has
``transitions``, wave and swipes when its ``motions`` name them, letters when
it has postures with a ``motion``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from handtrack.model.hand import JOINT_INDEX

__all__ = ["Segment", "find_segments", "letter_path_world", "resample_path",
           "swings"]

_MCPS = [JOINT_INDEX[f"{f}_mcp"] for f in ("index", "middle", "ring", "little")]


@dataclass
class Segment:
    """A dynamic gesture: frames ``start`` to ``end`` (inclusive), its name and score."""

    start: int
    end: int
    name: str
    score: float


def letter_path_world(motion, start, palm_len: float, side: str = "right", view=None):
    """The world points (K, 3) of a letter's path drawn from ``start`` (mm).

    The path is in the signer's view (x to the signer's right, y down); a
    signer faces the camera, so the signer's right is the image's left (a
    left-handed signer's letters are mirrored: the image's right).
    """
    if view is None:
        right, down = np.array([1.0, 0, 0]), np.array([0, 1.0, 0])
    else:
        right, down = np.asarray(view.right, float), np.asarray(view.down, float)
    sx = -1.0 if side == "right" else 1.0
    P = np.asarray(motion.path, float)
    return (np.asarray(start, float)[None, :]
            + palm_len * (sx * P[:, :1] * right[None, :] + P[:, 1:2] * down[None, :]))


def resample_path(P, n: int = 24) -> np.ndarray:
    """``n`` points evenly spaced by arc length along the polyline ``P`` (K, d)."""
    P = np.asarray(P, float)
    seg = np.linalg.norm(np.diff(P, axis=0), axis=1)
    s = np.r_[0.0, np.cumsum(seg)]
    if s[-1] <= 0:
        return np.repeat(P[:1], n, axis=0)
    t = np.linspace(0.0, s[-1], n)
    return np.column_stack([np.interp(t, s, P[:, k]) for k in range(P.shape[1])])


def swings(x, amplitude: float, speed: float = 0.015) -> list[tuple[int, int, float]]:
    """The one-way moves of ``x`` (F,): ``(start, end, delta)`` (indices, signed change).

    A move is a run of frames whose speed (the centred difference of ``x``,
    smoothed over 3 frames) is above ``speed`` with one sign (pauses of up to
    2 frames bridged); it starts the frame before and ends the frame after.
    Only moves of at least ``amplitude`` are returned.
    """
    x = np.asarray(x, float)
    F = len(x)
    if F < 3:
        return []
    xf = x.copy()
    bad = ~np.isfinite(xf)
    if bad.all():
        return []
    if bad.any():  # bridge missing frames linearly
        i = np.arange(F)
        xf[bad] = np.interp(i[bad], i[~bad], xf[~bad])
    v = np.gradient(xf)
    v = np.convolve(v, np.ones(3) / 3, mode="same")
    sign = np.where(v > speed, 1, np.where(v < -speed, -1, 0))
    # bridge pauses of up to 2 frames inside a move of one sign
    for k in range(1, F - 1):
        if sign[k] == 0:
            prev = sign[max(0, k - 1)]
            nxt = sign[k + 1:k + 3]
            if prev != 0 and np.any(nxt == prev):
                sign[k] = prev
    out = []
    k = 0
    while k < F:
        if sign[k] == 0:
            k += 1
            continue
        m = k
        while m + 1 < F and sign[m + 1] == sign[k]:
            m += 1
        s, e = max(k - 1, 0), min(m + 1, F - 1)
        d = float(xf[e] - xf[s])
        if abs(d) >= amplitude:
            out.append((s, e, d))
        k = m + 1
    return out


def _runs(labels) -> list[tuple[str, int, int]]:
    """Runs of equal labels other than unknown: (label, first index, last index)."""
    out = []
    i = 0
    n = len(labels)
    while i < n:
        j = i
        while j + 1 < n and labels[j + 1] == labels[i]:
            j += 1
        if labels[i] != "unknown":
            out.append((labels[i], i, j))
        i = j + 1
    return out


def _transitions(frames, labels, feats, classifier, voc) -> list[Segment]:
    cfg = voc.motions.get("transition", {})
    t0, t1 = float(cfg.get("start", 0.1)), float(cfg.get("end", 0.9))
    gap = int(cfg.get("max_gap", 40))
    hold = int(cfg.get("min_hold", 8))
    w = np.array([n in voc.features for n in _feature_names()], float)
    scale = w * classifier_base_inv(classifier)
    runs = _runs(labels)
    out = []
    for (la, a0, a1), (lb, b0, b1) in zip(runs[:-1], runs[1:], strict=True):
        if la == lb or frames[b0] - frames[a1] > gap:
            continue
        if frames[a1] - frames[a0] + 1 < hold or frames[b1] - frames[b0] + 1 < hold:
            continue  # a posture passed through, not held
        names = [g for g, (src, dst) in voc.transitions.items()
                 if (la in src or "*" in src) and (lb in dst or "*" in dst)]
        if not names:
            continue
        A = feats[max(a0, a1 - 30):a1 + 1]
        B = feats[b0:min(b1, b0 + 30) + 1]
        a = _median_rows(A) * scale
        b = _median_rows(B) * scale
        d = b - a
        dd = float(d @ d)
        lo, hi = max(a0, a1 - 40), min(b1, b0 + 15)
        Z = np.nan_to_num(feats[lo:hi + 1] * scale - a)
        if dd <= 0 or not np.all(np.isfinite(d)):
            continue
        p = Z @ d / dd
        mid = np.nonzero(p >= 0.5)[0]
        if len(mid) == 0:
            continue
        m = int(mid[0])
        before = np.nonzero(p[:m + 1] <= t0)[0]
        after = np.nonzero(p[m:] >= t1)[0]
        s = lo + (int(before.max()) if len(before) else 0)
        e = lo + m + (int(after[0]) if len(after) else len(p) - 1 - m)
        fa = float(np.median(classifier_fit(classifier, A, la)))
        fb = float(np.median(classifier_fit(classifier, B, lb)))
        for g in names:
            out.append(Segment(int(frames[s]), int(frames[e]), g, float(np.sqrt(fa * fb))))
    return out


def _median_rows(A) -> np.ndarray:
    """The median of the finite rows of ``A`` (n, D) (NaN when none)."""
    ok = np.isfinite(A).all(axis=1)
    return np.median(A[ok], axis=0) if ok.any() else np.full(A.shape[1], np.nan)


def _feature_names():
    from handtrack.posture.features import FEATURE_NAMES

    return FEATURE_NAMES


def classifier_base_inv(classifier) -> np.ndarray:
    """1 / the vocabulary's default tolerance of each feature, (D,)."""
    from handtrack.posture.features import FEATURE_KIND

    voc = classifier.vocabulary
    return np.array([1.0 / voc.tolerance.get(n, voc.tolerance[FEATURE_KIND[n]])
                     for n in _feature_names()])


def classifier_fit(classifier, feats, name) -> np.ndarray:
    """The fit of each row of ``feats`` to posture ``name``, (n,)."""
    k = classifier.index[name]
    z = (feats - classifier.T[k]) * classifier.invS[k]
    q = np.nansum(classifier.W[k] * z * z, axis=1)
    return np.exp(-0.5 * q / classifier.wsum[k])


def _palm_len(joints) -> float:
    L = np.linalg.norm(joints[:, _MCPS] - joints[:, :1], axis=2).mean(axis=1)
    L = L[np.isfinite(L)]
    return float(np.median(L)) if len(L) else float("nan")


def _sideways(frames, joints, view, voc) -> list[Segment]:
    L = _palm_len(joints)
    if not np.isfinite(L):
        return []
    right = np.asarray(view.right, float)
    out = []
    waves = []
    if "wave" in voc.motions:
        cfg = voc.motions["wave"]
        j = JOINT_INDEX.get(cfg.get("joint", "middle_tip"), JOINT_INDEX["middle_tip"])
        x = joints[:, j] @ right / L
        sw = [s for s in swings(x, float(cfg["amplitude"]))
              if s[1] - s[0] <= int(cfg["max_frames"])]
        k = 0
        need = int(cfg["swings"])
        while k < len(sw):
            m = k
            while (m + 1 < len(sw) and sw[m + 1][0] - sw[m][1] <= 8
                   and np.sign(sw[m + 1][2]) != np.sign(sw[m][2])):
                m += 1
            if m - k + 1 >= need:
                amp = float(np.mean([abs(s[2]) for s in sw[k:m + 1]]))
                s0, e0 = sw[k][0], sw[m][1]
                waves.append((s0, e0))
                out.append(Segment(int(frames[s0]), int(frames[e0]), "wave",
                                   min(1.0, amp / (2.0 * float(cfg["amplitude"])))))
            k = m + 1
    if "swipe" in voc.motions:
        cfg = voc.motions["swipe"]
        P = np.concatenate([joints[:, :1], joints[:, _MCPS]], axis=1).mean(axis=1)
        x = P @ right / L
        amp = float(cfg["amplitude"])
        for s0, e0, d in swings(x, amp):
            if e0 - s0 > int(cfg["max_frames"]):
                continue
            if any(s0 <= we and e0 >= ws for ws, we in waves):
                continue
            out.append(Segment(int(frames[s0]), int(frames[e0]),
                               "swipe_left" if d < 0 else "swipe_right",
                               min(1.0, abs(d) / (1.5 * amp))))
    return out


def _letters(frames, nll, fits, joints, classifier, view, side, voc) -> list[Segment]:
    cfg = voc.motions.get("letter", {})
    tol = float(cfg.get("tolerance", 0.3))
    min_score = float(cfg.get("min_score", 0.4))
    min_path = float(cfg.get("min_path", 0.5))
    c = classifier
    L = _palm_len(joints)
    if not np.isfinite(L):
        return []
    right, down = np.asarray(view.right, float), np.asarray(view.down, float)
    sx = -1.0 if side == "right" else 1.0
    nll = np.where(np.isfinite(nll), nll, np.inf)
    hand_v = _hand_speed(joints, right, down, L)
    best_static = nll[:, c.static_idx].min(axis=1)
    out = []
    for name in voc.dynamic_names:
        k = c.index[name]
        motion = voc.postures[name].motion
        ok = (nll[:, k] - best_static <= c.margin + 2.0) & (fits[:, k] >= 0.5 * c.min_score)
        # close gaps of up to 3 frames
        idx = np.nonzero(ok)[0]
        for i0, i1 in zip(idx[:-1], idx[1:], strict=True):
            if 1 < i1 - i0 <= 4:
                ok[i0:i1] = True
        for _, a0, a1 in _runs(["y" if v else "unknown" for v in ok]):
            if a1 - a0 + 1 < 6:
                continue
            tip = joints[a0:a1 + 1, JOINT_INDEX[motion.tip]]
            q = np.column_stack([sx * (tip @ right), tip @ down]) / L
            v = np.r_[0.0, np.linalg.norm(np.diff(q, axis=0), axis=1)]
            v = np.convolve(v, np.ones(3) / 3, mode="same")
            mv = v > 0.02
            for i in range(1, len(mv) - 2):  # bridge pauses of up to 2 frames
                if not mv[i] and mv[i - 1] and (mv[i + 1] or mv[i + 2]):
                    mv[i] = True
            arc = np.r_[0.0, np.cumsum(np.linalg.norm(np.diff(q, axis=0), axis=1))]
            palm = np.concatenate([joints[a0:a1 + 1, :1], joints[a0:a1 + 1, _MCPS]],
                                  axis=1).mean(axis=1)
            pq = np.column_stack([palm @ right, palm @ down]) / L
            parc = np.r_[0.0, np.cumsum(np.linalg.norm(np.diff(pq, axis=0), axis=1))]
            tmpl = resample_path(motion.path)
            t_len = float(np.sum(np.linalg.norm(np.diff(motion.path, axis=0), axis=1)))
            for _, k0, k1 in _runs(["m" if x else "unknown" for x in mv]):
                if k1 - k0 < 3:
                    continue
                m0, m1 = max(k0 - 1, 0), min(k1 + 1, len(q) - 1)
                if arc[m1] - arc[m0] < min_path:
                    continue
                best = (np.inf, m0, m1)
                # the best-matching stretch of the move: it may begin late (the
                # handshape forming) and end early (the hand moving on)
                for s0 in range(m0, min(m0 + 10, m1)):
                    for e0 in range(s0 + 4, m1 + 1):
                        ln = arc[e0] - arc[s0]
                        if ln < 0.6 * t_len:
                            continue
                        if ln > 1.4 * t_len:
                            break
                        if parc[e0] - parc[s0] < 0.4 * ln:  # a finger moving, not the hand
                            continue
                        path = q[s0:e0 + 1] - q[s0]
                        rms = float(np.sqrt(np.mean(np.sum(
                            (resample_path(path) - tmpl) ** 2, axis=1))))
                        if rms < best[0]:
                            best = (rms, s0, e0)
                rms, s0, e0 = best
                score = float(np.exp(-0.5 * (rms / tol) ** 2)) if np.isfinite(rms) else 0.0
                if score >= min_score:
                    g0, g1 = _whole_movement(hand_v, a0 + s0, a0 + e0)
                    out.append(Segment(int(frames[g0]), int(frames[g1]), name, score))
    return out


def _hand_speed(joints, right, down, L) -> np.ndarray:
    """The palm centre's speed in the camera's image plane (palm lengths a frame,
    the mean over 3 frames), (F,); 0 where not fitted."""
    palm = np.concatenate([joints[:, :1], joints[:, _MCPS]], axis=1).mean(axis=1)
    pq = np.column_stack([palm @ right, palm @ down]) / L
    v = np.nan_to_num(np.r_[0.0, np.linalg.norm(np.diff(pq, axis=0), axis=1)])
    return np.convolve(v, np.ones(3) / 3, mode="same")


def _whole_movement(v, s0: int, e0: int, slow: float = 0.2) -> tuple[int, int]:
    """The stretch ``s0..e0`` (frame indices) widened to the whole movement of the
    hand: while the palm's speed ``v`` stays above ``slow`` times its peak in the
    stretch, by at most half the stretch's length on each side.

    The palm, not the drawing fingertip: a tracker that loses a finger as the hand
    starts moving (the fingertip jumps, the handshape is not recognised for a few
    frames) still follows the palm, and the movement of a letter is the hand's.
    """
    lim = max(1, (e0 - s0 + 1) // 2)
    thr = slow * float(v[s0:e0 + 1].max())
    a, b = s0, e0
    while a > 0 and s0 - a < lim and v[a - 1] > thr:
        a -= 1
    while b + 1 < len(v) and b - e0 < lim and v[b + 1] > thr:
        b += 1
    return a, b


def find_segments(frames, labels, feats, nll, fits, joints, classifier, view, side="right"):
    """Every dynamic gesture of a sequence, sorted by start.

    Parameters
    ----------
    frames : ndarray of int, shape (F,)
    labels : list of str, length F
        The filtered posture labels.
    feats : ndarray, shape (F, D)
        The features of each frame (NaN rows where not fitted).
    nll : ndarray, shape (F, K)
        The negative log-likelihood of each frame for each posture.
    fits : ndarray, shape (F, K)
        The fit of each frame to each posture.
    joints : ndarray, shape (F, 21, 3)
        World mm, NaN where not fitted.
    classifier : PostureClassifier
    view : ViewFrame
    side : {'right', 'left'}

    Returns
    -------
    list of Segment
    """
    voc = classifier.vocabulary
    frames = np.asarray(frames, int)
    out = []
    if voc.transitions:
        out += _transitions(frames, list(labels), feats, classifier, voc)
    if "wave" in voc.motions or "swipe" in voc.motions:
        out += _sideways(frames, joints, view, voc)
    if voc.dynamic_names:
        out += _letters(frames, nll, fits, joints, classifier, view, side, voc)
    return sorted(out, key=lambda s: (s.start, s.end, s.name))
