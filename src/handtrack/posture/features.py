"""Size- and view-independent features of a hand posture, from its 21 joints.

Every feature is measured in the hand's own palm frame, so a hand seen from
any viewpoint, anywhere, gives the same numbers; lengths are divided by the
hand's palm length, so a small and a large hand give the same numbers too.

The palm frame (from the joints alone):

* ``L``: palm length, the mean distance from the wrist to the four MCPs (mm);
* ``u``: the hand's axis, wrist -> middle MCP;
* ``lat``: across the palm toward the thumb (little MCP -> index MCP, made
  orthogonal to ``u``);
* ``n``: the back of the hand (``u x lat`` for a right hand, its opposite
  for a left one, whose geometry is mirrored).

The features (:data:`FEATURE_NAMES`, in this order; angles in degrees):

``<finger>_mcp``, ``<finger>_pip``, ``<finger>_dip``
    Flexion at each joint of index, middle, ring, little: at the MCP the
    signed angle of the proximal phalanx below the metacarpal (positive toward
    the palm), at the PIP and DIP the bend between consecutive phalanges.
``<finger>_abd``
    Spread of the proximal phalanx in the palm plane, positive toward the
    thumb.
``thumb_mcp``, ``thumb_ip``
    The thumb's bends.
``thumb_tip_u``, ``thumb_tip_lat``, ``thumb_tip_n``
    The thumb tip in the palm frame from the index MCP, over ``L``: where the
    thumb lies (alongside the index, across the palm, in front of it, out).
``d_thumb_<finger>``
    Thumb tip to each fingertip, over ``L`` (pinch, ok, O...).
``d_index_middle``, ``d_middle_ring``
    Neighbouring fingertips, over ``L`` (V versus U, W...).
``pointing``
    Elevation of the hand's axis ``u`` above the viewer's horizontal plane:
    +90 fingers up, 0 sideways, -90 down. The only feature that depends on
    the camera (its up direction, image -y); a vocabulary uses it only when it
    says so (sign-language letters told apart by orientation).

>>> f = posture_features(joints, side="right", up=(0, -1, 0))    # doctest: +SKIP
"""

from __future__ import annotations

import numba
import numpy as np

from handtrack.model.hand import FINGERS, JOINT_INDEX

__all__ = ["FEATURE_NAMES", "FEATURE_KIND", "posture_features", "palm_length", "palm_frame"]

_FINGER_FEATURES = tuple(f"{f}_{k}" for f in FINGERS for k in ("mcp", "pip", "dip", "abd"))
#: The features of :func:`posture_features`, in order.
FEATURE_NAMES: tuple[str, ...] = (
    *_FINGER_FEATURES,
    "thumb_mcp", "thumb_ip", "thumb_tip_u", "thumb_tip_lat", "thumb_tip_n",
    *(f"d_thumb_{f}" for f in FINGERS),
    "d_index_middle", "d_middle_ring",
    "pointing",
)
FEATURE_INDEX = {n: i for i, n in enumerate(FEATURE_NAMES)}

#: The kind of each feature ('angle' in degrees, 'ratio' of the palm length,
#: 'orientation' in degrees): the kind sets the default tolerance.
FEATURE_KIND: dict[str, str] = {
    n: ("orientation" if n == "pointing" else
        "ratio" if n.startswith(("d_", "thumb_tip_")) else "angle")
    for n in FEATURE_NAMES}

_J = JOINT_INDEX
_MCP = np.array([_J[f"{f}_mcp"] for f in FINGERS])
_PIP = np.array([_J[f"{f}_pip"] for f in FINGERS])
_DIP = np.array([_J[f"{f}_dip"] for f in FINGERS])
_TIP = np.array([_J[f"{f}_tip"] for f in FINGERS])
_W = _J["wrist"]


def _unit(v):
    return v / np.maximum(np.linalg.norm(v, axis=-1, keepdims=True), 1e-12)


def palm_length(joints) -> float:
    """Mean wrist-to-MCP distance of the four fingers (mm)."""
    X = np.asarray(joints, float)
    return float(np.mean(np.linalg.norm(X[_MCP] - X[_W], axis=1)))


def palm_frame(joints, side: str = "right"):
    """``(L, u, lat, n)`` of the module docstring: palm length (mm) and unit axes (3,)."""
    X = np.asarray(joints, float)
    L = palm_length(X)
    u = _unit(X[_J["middle_mcp"]] - X[_W])
    lat = X[_J["index_mcp"]] - X[_J["little_mcp"]]
    lat = _unit(lat - (lat @ u) * u)
    n = np.cross(u, lat)
    if side == "left":
        n = -n
    return L, u, lat, n


@numba.njit(cache=True, nogil=True)
def _angle(ax, ay, az, bx, by, bz):
    na = np.sqrt(ax * ax + ay * ay + az * az)
    nb = np.sqrt(bx * bx + by * by + bz * bz)
    c = (ax * bx + ay * by + az * bz) / max(na * nb, 1e-24)
    c = min(1.0, max(-1.0, c))
    return np.degrees(np.arccos(c))


@numba.njit(cache=True, nogil=True)
def _features_kernel(X, left, up, out):
    """The features of one hand into ``out`` (one compiled pass, about 2 us)."""
    w = X[0]
    L = 0.0
    for f in range(4):
        m = X[5 + 4 * f]
        L += np.sqrt(((m - w) ** 2).sum())
    L /= 4.0
    u = X[9] - w
    u = u / max(np.sqrt((u * u).sum()), 1e-12)
    lat = X[5] - X[17]
    lat = lat - (lat * u).sum() * u
    lat = lat / max(np.sqrt((lat * lat).sum()), 1e-12)
    n = np.empty(3)
    n[0] = u[1] * lat[2] - u[2] * lat[1]
    n[1] = u[2] * lat[0] - u[0] * lat[2]
    n[2] = u[0] * lat[1] - u[1] * lat[0]
    if left:
        n = -n
    for f in range(4):
        j = 5 + 4 * f
        mcp, pip, dip, tip = X[j], X[j + 1], X[j + 2], X[j + 3]
        meta = mcp - w
        e1 = meta - (meta * n).sum() * n
        e1 = e1 / max(np.sqrt((e1 * e1).sum()), 1e-12)
        e2 = lat - (e1 * lat).sum() * e1
        e2 = e2 - (e2 * n).sum() * n
        e2 = e2 / max(np.sqrt((e2 * e2).sum()), 1e-12)
        b1, b2, b3 = pip - mcp, dip - pip, tip - dip
        along = (b1 * e1).sum()
        down = -(b1 * n).sum()
        across = (b1 * e2).sum()
        flex = np.degrees(np.arctan2(down, np.sqrt(along * along + across * across)))
        if along < 0:  # flexed past 90 degrees: the phalanx points backward
            flex = (180.0 if flex >= 0 else -180.0) - flex
        out[4 * f] = flex
        out[4 * f + 1] = _angle(b1[0], b1[1], b1[2], b2[0], b2[1], b2[2])
        out[4 * f + 2] = _angle(b2[0], b2[1], b2[2], b3[0], b3[1], b3[2])
        out[4 * f + 3] = np.degrees(np.arctan2(across, max(abs(along), 1e-9)))
    t0, t1, t2 = X[2] - X[1], X[3] - X[2], X[4] - X[3]
    out[16] = _angle(t0[0], t0[1], t0[2], t1[0], t1[1], t1[2])
    out[17] = _angle(t1[0], t1[1], t1[2], t2[0], t2[1], t2[2])
    rel = X[4] - X[5]
    out[18] = (rel * u).sum() / L
    out[19] = (rel * lat).sum() / L
    out[20] = (rel * n).sum() / L
    for f in range(4):
        d = X[8 + 4 * f] - X[4]
        out[21 + f] = np.sqrt((d * d).sum()) / L
    d = X[8] - X[12]
    out[25] = np.sqrt((d * d).sum()) / L
    d = X[12] - X[16]
    out[26] = np.sqrt((d * d).sum()) / L
    nu = np.sqrt((up * up).sum())
    c = (u * up).sum() / max(nu, 1e-12)
    out[27] = np.degrees(np.arcsin(min(1.0, max(-1.0, c))))


def posture_features(joints, side: str = "right", up=(0.0, -1.0, 0.0)) -> np.ndarray:
    """The features of :data:`FEATURE_NAMES` of one hand.

    Parameters
    ----------
    joints : array_like, shape (21, 3)
        The joints (mm, any frame), :data:`handtrack.model.hand.JOINT_NAMES` order.
    side : {'right', 'left'}
    up : array_like, shape (3,)
        The viewer's up direction in the joints' frame (for ``pointing`` only;
        a camera's up is minus its image y, ``-R[1]``).

    Returns
    -------
    ndarray, shape (len(FEATURE_NAMES),)
        Angles in degrees, lengths over the palm length; NaN everywhere when a
        joint is missing.
    """
    X = np.ascontiguousarray(joints, dtype=np.float64).reshape(21, 3)
    out = np.empty(len(FEATURE_NAMES))
    if not np.isfinite(X).all():
        out[:] = np.nan
        return out
    _features_kernel(X, side == "left", np.asarray(up, dtype=np.float64), out)
    return out
