"""The articulated skeleton: bones, degrees of freedom, attached ellipsoids.

A model is a kinematic tree of rigid bones. The root bone (the palm) carries
the global pose: translation ``t`` (mm) and rotation vector ``r`` (radians,
axis times angle, ``R = exp([r]x)``; no gimbal lock: the map is smooth and
invertible for ``|r| < pi`` and the tracker re-wraps ``r`` into that ball).
Every other bone turns about fixed axes of its rest frame at its origin (a
revolute joint, one or two angles). A point ``x`` of the rest hand (hand
frame of ``hand.yaml``) attached to bone ``b`` goes to the world as::

    X = c_b + R_b (x - o_b),    R_b = R_parent(b) Rot(axis_1, theta_1) ...
    c_b = c_parent + R_parent (o_b - o_parent),   R_root = exp([r]x) S,
    c_root = t + R_root o_root

with ``S = diag(1, 1, -1)`` for a left hand (the spec's mirrored hand frame)
and the identity for a right hand. At zero pose a right hand's points are
exactly their rest positions.

Axes of a finger bone, from its origin joint ``o`` toward its child joint
``c``: ``x_b = (c - o) / |c - o|``, ``z_b`` = the hand's +z made orthogonal
to ``x_b``, ``y_b = z_b x x_b``. Flexion turns about ``y_b`` (positive bends
toward the palm, -z), abduction about ``z_b`` (positive toward the thumb side,
+y); at the MCP and the thumb's CMC abduction comes first, then flexion.

The thumb is not built like a finger (a real thumb's column is pronated
and its saddle CMC couples a rotation about its length with opposition;
Hollister et al. 1992, Cooney et al. 1981, Chang & Pollard 2008). Its CMC
abduction turns about ``z_b`` (in the palm's plane, positive away from the
index) and its CMC flexion (palmar abduction, toward -z) about
``y_b - tan(THUMB_CMC_CONJUNCT_DEG) x_b``: an axis oblique to the
metacarpal, so flexing it also pronates the column (the conjunct rotation of
opposition). Its MCP and IP flex about the ``y`` of a frame turned about the
bone by ``THUMB_PRONATION_DEG`` (``z' = cos(p) z_b + sin(p) (z_b x x_b)``,
``y' = z' x x_b``): the nail faces that far from the fingers' nails, toward
the thumb's radial side, and flexion folds the thumb across the palm toward
the little finger instead of toward the palm's face. A ``hand.yaml`` may
give its own ``thumb_pronation_deg`` (optional; default
:data:`THUMB_PRONATION_DEG`; 0 with ``thumb_cmc_conjunct_deg: 0`` is the
finger-like thumb of the report).

The palm may cup (optional, off by default: the report's palm is rigid): a
``hand.yaml`` with ``palm_cup_ring`` / ``palm_cup_little`` (:func:`palm_cup`)
turns the ring and little fingers, with their MCP flexion, about their
metacarpals' CMC joints (:data:`CMC_FRACTION` of the way from the wrist to
the MCP, about the metacarpal's flexion axis) by that many degrees per degree:
a coupled joint, no added DOF (:func:`handtrack.model.kernels.forward`).

This module builds the three models of the report: the full 26-DOF hand
(16 ellipsoids, report 3.1-3.2), the 9-DOF glove and the 6-DOF single
ellipsoid (report 3.5).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from handtrack.model.hand import FINGERS, JOINT_INDEX, JOINT_NAMES, SEGMENT_CHILD, HandMeasurements
from handtrack.model.limits import default_limits
from handtrack.model.names import PARAM_INDEX, PARAM_NAMES

#: The 16 bones (and ellipsoids) of the full model.
BONE_NAMES: tuple[str, ...] = (
    "palm", "thumb_meta", "thumb_prox", "thumb_dist",
    *[f"{f}_{s}" for f in FINGERS for s in ("prox", "mid", "dist")],
)

#: Overlap of neighbouring finger ellipsoids past each joint, as a fraction
#: of the segment radius, so the metaball surface does not pinch at joints.
JOINT_OVERLAP = 0.6

#: How far a finger's proximal phalanx ellipsoid reaches back into the palm
#: past the MCP, as a fraction of its radius: the palm's single ellipsoid is
#: rounded and does not cover the outer knuckles, so without this a bent
#: index or little finger would come apart from the palm.
PROXIMAL_BACK = 1.5

#: Scale ``s`` (mm) of the metaball blend ``d = -s log sum exp(-d_e / s)``.
#: The report's form is ``s = 1`` in its units; in millimetres a blend of a
#: few mm smooths the joints without fattening the fingers.
DEFAULT_BLEND_MM = 2.0

_EZ = np.array([0.0, 0.0, 1.0])

#: Angle (degrees) of the thumb's MCP/IP flexion frame about the thumb's
#: length from a finger's (the nail facing partly sideways: 45-90 degrees in
#: real hands).
THUMB_PRONATION_DEG = 60.0
#: Obliquity (degrees) of the thumb's CMC flexion axis toward the metacarpal:
#: each degree of CMC flexion pronates the column by tan(this) degrees.
THUMB_CMC_CONJUNCT_DEG = 15.0


def _extra_number(hand, key: str, default: float, lo: float, hi: float, unit: str,
                  what: str) -> float:
    """The optional hand.yaml field ``key`` of ``hand`` (else ``default``), checked
    to be a number in ``lo .. hi``; ``what`` names the number in the error."""
    extra = getattr(hand, "extra", None) or {}
    v = extra.get(key, default)
    try:
        v = float(v)
    except (TypeError, ValueError):
        raise ValueError(f"{key} must be {what}, got {v!r}") from None
    if not lo <= v <= hi:
        span = f"+-{hi:g}" if lo == -hi else f"{lo:g}..{hi:g}"
        raise ValueError(f"{key} must be within {span} {unit}, got {v:g}")
    return v


def thumb_angles(hand) -> tuple[float, float]:
    """The thumb's pronation and CMC obliquity (degrees) for ``hand``: its
    optional ``hand.yaml`` fields ``thumb_pronation_deg`` and
    ``thumb_cmc_conjunct_deg``, else the defaults."""
    return tuple(_extra_number(hand, key, default, -lim, lim, "degrees", "a number of degrees")
                 for key, default, lim in (("thumb_pronation_deg", THUMB_PRONATION_DEG, 120.0),
                                           ("thumb_cmc_conjunct_deg", THUMB_CMC_CONJUNCT_DEG,
                                            60.0)))


#: The palm's cupping: degrees of flexion of the ring and little metacarpals at
#: their carpometacarpal (CMC) joints per degree of their finger's MCP flexion
#: (a fist cups the palm's ulnar side; the index and middle metacarpals hardly
#: move). A ``hand.yaml`` may give its own ``palm_cup_ring`` and
#: ``palm_cup_little`` (optional; 0 and 0 is the report's rigid palm).
PALM_CUP = {"ring": 0.0, "little": 0.0}
#: Where the ring and little CMC joints lie: this fraction of the way from the
#: wrist to the finger's MCP (the carpus is about a quarter of the palm's length).
CMC_FRACTION = 0.25


def palm_cup(hand) -> dict:
    """The ring and little metacarpals' flexion per degree of MCP flexion for
    ``hand``: its optional ``hand.yaml`` fields ``palm_cup_ring`` and
    ``palm_cup_little`` (0 to 0.5), else :data:`PALM_CUP`."""
    return {f: _extra_number(hand, f"palm_cup_{f}", default, 0.0, 0.5, "degrees per degree",
                             "a number (degrees per degree)")
            for f, default in PALM_CUP.items()}


def _pronated(frame, degrees: float):
    """``frame`` (columns x, y, z) turned about x by ``degrees`` toward ``z x x``."""
    p = np.radians(degrees)
    x, _, z = frame.T
    z2 = np.cos(p) * z + np.sin(p) * np.cross(z, x)
    return np.column_stack([x, np.cross(z2, x), z2])


@dataclass
class ArticulatedModel:
    """An articulated model of ellipsoids, as arrays for the kernels.

    Attributes
    ----------
    param_names : tuple of str, length P
    lower, upper : ndarray, shape (P,)
        Min/max of each parameter (mm or radians; +-inf when free).
    bone_names : tuple of str, length B
    bone_parent : ndarray of int, shape (B,)
        Parent of each bone (-1 for the root, bone 0); parents come first.
    bone_origin : ndarray, shape (B, 3)
        Rest position of each bone's origin (its proximal joint), hand frame.
    bone_dofs : ndarray of int, shape (B, 2)
        Parameter index of each of the bone's revolute angles, in order of
        application; -1 pads. The root's six global parameters are 0..5.
    dof_axis : ndarray, shape (P, 3)
        Rest-frame axis of each revolute parameter (unused for 0..5).
    ell_bone : ndarray of int, shape (E,)
    ell_center : ndarray, shape (E, 3)
        Rest centre of each ellipsoid, hand frame.
    ell_axes : ndarray, shape (E, 3, 3)
        Rest orientation: column k is the direction of half axis k.
    ell_half : ndarray, shape (E, 3)
        Half axis lengths (mm).
    ell_links : ndarray of int, shape (E, L)
        Ellipsoids linked to each one by a bone (-1 pads): the metaball's
        selection is the closest ellipsoid and these (report 3.2).
    ell_params : ndarray of int, shape (E, Q)
        Every parameter that moves each ellipsoid (-1 pads).
    bone_params : ndarray of int, shape (B, Q)
        Every parameter that moves each bone (-1 pads).
    joint_bone : ndarray of int, shape (J,)
    joint_rest : ndarray, shape (J, 3)
        The joints reported by the model (the 21 of the spec for the full
        model), each fixed to a bone.
    mirror : bool
        True for a left hand (``S = diag(1, 1, -1)``).
    blend : float
        Metaball blend scale ``s`` (mm).
    bone_cup : ndarray of int, shape (B,)
        The parameter (one of the bone's own) whose angle, times
        ``cup_gain``, first turns the bone and everything below it about
        ``cup_axis`` through ``cup_pivot`` (the palm's cupping: a ring or
        little metacarpal flexing at its CMC with the finger's MCP); -1: none.
    cup_gain : ndarray, shape (B,)
    cup_axis : ndarray, shape (B, 3)
        Rest-frame unit axis of the coupled turn.
    cup_pivot : ndarray, shape (B, 3)
        Rest position of a point on that axis (a point of the parent bone).
    """

    param_names: tuple
    lower: np.ndarray
    upper: np.ndarray
    bone_names: tuple
    bone_parent: np.ndarray
    bone_origin: np.ndarray
    bone_dofs: np.ndarray
    dof_axis: np.ndarray
    ell_bone: np.ndarray
    ell_center: np.ndarray
    ell_axes: np.ndarray
    ell_half: np.ndarray
    ell_links: np.ndarray
    ell_params: np.ndarray
    bone_params: np.ndarray
    joint_bone: np.ndarray
    joint_rest: np.ndarray
    mirror: bool = False
    blend: float = DEFAULT_BLEND_MM
    bone_cup: np.ndarray | None = None
    cup_gain: np.ndarray | None = None
    cup_axis: np.ndarray | None = None
    cup_pivot: np.ndarray | None = None

    def __post_init__(self):
        B = len(self.bone_names)
        if self.bone_cup is None:
            self.bone_cup = np.full(B, -1, dtype=np.int64)
            self.cup_gain = np.zeros(B)
            self.cup_axis = np.zeros((B, 3))
            self.cup_pivot = np.zeros((B, 3))
        for b in np.flatnonzero(self.bone_cup >= 0):
            if int(self.bone_cup[b]) not in [int(a) for a in self.bone_dofs[b]]:
                raise ValueError(f"bone {self.bone_names[b]}: a coupled turn must be driven "
                                 "by one of the bone's own angles")

    @property
    def n_params(self) -> int:
        return len(self.param_names)

    @property
    def n_bones(self) -> int:
        return len(self.bone_names)

    @property
    def n_ellipsoids(self) -> int:
        return len(self.ell_bone)


def _bone_frame(origin, child):
    """Rest axes (columns x_b, y_b, z_b) of a bone from ``origin`` to ``child``."""
    x = child - origin
    x = x / np.linalg.norm(x)
    z = _EZ - (_EZ @ x) * x
    nz = np.linalg.norm(z)
    if nz < 1e-6:  # bone along z: pick any perpendicular
        z = np.array([1.0, 0.0, 0.0]) - x[0] * x
        nz = np.linalg.norm(z)
    z = z / nz
    y = np.cross(z, x)
    return np.column_stack([x, y, z])


def _segment_ellipsoid(o, c, radius, distal, back=None):
    """Centre, axes and half lengths of the ellipsoid of a segment ``o -> c``.

    The ellipsoid overlaps its neighbours by ``JOINT_OVERLAP * radius`` past
    each joint (only backward for a fingertip segment); ``back`` (mm), when
    given, is how far it reaches back past ``o`` instead (a proximal phalanx
    reaching into the palm, so the knuckle does not open a gap when it bends).
    """
    frame = _bone_frame(o, c)
    length = np.linalg.norm(c - o)
    ov = JOINT_OVERLAP * radius
    behind = ov if back is None else back
    ahead = 0.0 if distal else ov
    half = length / 2 + (behind + ahead) / 2
    centre = (o + c) / 2 + frame[:, 0] * (ahead - behind) / 2
    return centre, frame, np.array([max(half, radius), radius, radius])


def _palm_ellipsoid(hand: HandMeasurements):
    """The palm: from the wrist to the MCPs, across the four MCPs."""
    wrist = hand.joint("wrist")
    mcps = np.array([hand.joint(f"{f}_mcp") for f in FINGERS])
    frame = _bone_frame(wrist, mcps.mean(axis=0))
    local = (mcps - wrist) @ frame  # MCPs in the palm frame
    radii = np.array([hand.segment_radius[f"{f}_mcp"] for f in FINGERS])
    x_hi = local[:, 0].max()
    y_lo = (local[:, 1] - radii).min()
    y_hi = (local[:, 1] + radii).max()
    half = np.array([x_hi / 2, (y_hi - y_lo) / 2, hand.palm_thickness / 2])
    centre_local = np.array([x_hi / 2, (y_hi + y_lo) / 2, local[:, 2].mean()])
    centre = wrist + frame @ centre_local
    return centre, frame, half


def _finish(param_names, lower, upper, bone_names, parent, origin, bone_dofs, dof_axis,
            ell_bone, ell_center, ell_axes, ell_half, links, joint_bone, joint_rest,
            mirror, blend, cup=None):
    """Assemble an :class:`ArticulatedModel`, deriving the per-ellipsoid parameter lists."""
    n_b = len(bone_names)
    bone_params = []
    for b in range(n_b):
        own = [int(a) for a in bone_dofs[b] if a >= 0]
        above = list(range(6)) if parent[b] < 0 else bone_params[parent[b]]
        bone_params.append(above + own)
    q = max(len(p) for p in bone_params)
    bone_table = np.full((n_b, q), -1, dtype=np.int64)
    for b, bp in enumerate(bone_params):
        bone_table[b, : len(bp)] = bp
    ell_params = bone_table[np.asarray(ell_bone)]
    n_l = max(1, max(len(x) for x in links))
    ell_links = np.full((len(ell_bone), n_l), -1, dtype=np.int64)
    for e, lk in enumerate(links):
        ell_links[e, : len(lk)] = lk
    return ArticulatedModel(
        param_names=tuple(param_names), lower=np.asarray(lower, float),
        upper=np.asarray(upper, float), bone_names=tuple(bone_names),
        bone_parent=np.asarray(parent, np.int64), bone_origin=np.asarray(origin, float),
        bone_dofs=np.asarray(bone_dofs, np.int64), dof_axis=np.asarray(dof_axis, float),
        ell_bone=np.asarray(ell_bone, np.int64), ell_center=np.asarray(ell_center, float),
        ell_axes=np.asarray(ell_axes, float), ell_half=np.asarray(ell_half, float),
        ell_links=ell_links, ell_params=ell_params, bone_params=bone_table,
        joint_bone=np.asarray(joint_bone, np.int64), joint_rest=np.asarray(joint_rest, float),
        mirror=bool(mirror), blend=float(blend),
        **({} if cup is None else dict(
            bone_cup=np.asarray(cup[0], np.int64), cup_gain=np.asarray(cup[1], float),
            cup_axis=np.asarray(cup[2], float), cup_pivot=np.asarray(cup[3], float))),
    )


def build_full_model(hand: HandMeasurements, blend: float = DEFAULT_BLEND_MM,
                     limits: tuple[np.ndarray, np.ndarray] | None = None,
                     palm_ellipsoids: int = 1) -> ArticulatedModel:
    """The report's full hand: 26 DOF, 16 ellipsoids (report 3.1-3.2).

    Parameters
    ----------
    hand : HandMeasurements
        Rest joints, segment radii and palm thickness.
    blend : float, optional
        Metaball blend scale (mm).
    limits : (lower, upper), optional
        Per-parameter limits, shape (26,) each; default
        :func:`handtrack.model.limits.default_limits`.
    palm_ellipsoids : {1, 3}
        1: the report's single palm ellipsoid. 3: the palm as three
        ellipsoids side by side on the palm bone (report 3.2: "it is possible
        to attach more ellipsoids to the skeleton in order to have a better
        model"), each as long and thick as the single one and half as wide,
        at the middle and half a palm-width either side. A palm is nearly as
        thick at its sides as in its middle; one ellipsoid is not, and a fit
        slides and sinks the model to make up for it (see the tracker).
        Ellipsoids 16 and 17 are the radial and ulnar ones.
    """
    if palm_ellipsoids not in (1, 3):
        raise ValueError(f"palm_ellipsoids must be 1 or 3, got {palm_ellipsoids}")
    P = len(PARAM_NAMES)
    rest = hand.rest_joints
    bone_names = list(BONE_NAMES)
    parent = np.full(16, -1)
    origin = np.zeros((16, 3))
    bone_dofs = np.full((16, 2), -1)
    dof_axis = np.zeros((P, 3))
    ell_center = np.zeros((16, 3))
    ell_axes = np.zeros((16, 3, 3))
    ell_half = np.zeros((16, 3))
    joint_bone = np.zeros(21, dtype=int)

    origin[0] = rest[JOINT_INDEX["wrist"]]
    ell_center[0], ell_axes[0], ell_half[0] = _palm_ellipsoid(hand)

    pron, conj = thumb_angles(hand)
    chains = [("thumb", ("cmc", "mcp", "ip"), ("meta", "prox", "dist"))] + [
        (f, ("mcp", "pip", "dip"), ("prox", "mid", "dist")) for f in FINGERS]
    for finger, joints, segs in chains:
        prev = 0
        for k, (jn, sn) in enumerate(zip(joints, segs, strict=True)):
            b = bone_names.index(f"{finger}_{sn}")
            seg = f"{finger}_{jn}"
            o = rest[JOINT_INDEX[seg]]
            c = rest[JOINT_INDEX[SEGMENT_CHILD[seg]]]
            frame = _bone_frame(o, c)
            parent[b] = prev
            origin[b] = o
            if k == 0:  # two angles: abduction about z_b, then flexion about y_b
                if finger == "thumb":
                    flex, abd = PARAM_INDEX["thumb_cmc_flex"], PARAM_INDEX["thumb_cmc_abd"]
                else:
                    flex, abd = PARAM_INDEX[f"{seg}_flex"], PARAM_INDEX[f"{seg}_abd"]
                bone_dofs[b] = [abd, flex]
                dof_axis[abd] = frame[:, 2]
                dof_axis[flex] = frame[:, 1]
                if finger == "thumb":  # oblique: flexion pronates the column
                    ax = frame[:, 1] - np.tan(np.radians(conj)) * frame[:, 0]
                    dof_axis[flex] = ax / np.linalg.norm(ax)
            else:
                a = PARAM_INDEX[f"{seg}_flex"]
                bone_dofs[b, 0] = a
                fr = _pronated(frame, pron) if finger == "thumb" else frame
                dof_axis[a] = fr[:, 1]
            r = hand.segment_radius[seg]
            back = PROXIMAL_BACK * r if (k == 0 and finger != "thumb") else None
            ell_center[b], ell_axes[b], ell_half[b] = _segment_ellipsoid(
                o, c, r, distal=(k == 2), back=back)
            # a joint belongs to the bone it starts; the tip to the last bone
            joint_bone[JOINT_INDEX[seg]] = b
            joint_bone[JOINT_INDEX[SEGMENT_CHILD[seg]]] = b
            prev = b
    joint_bone[JOINT_INDEX["wrist"]] = 0
    # links: the palm with each chain's first bone, each bone with its parent and child
    links = [[] for _ in range(16)]
    for b in range(1, 16):
        links[b].append(int(parent[b]))
        links[int(parent[b])].append(b)
    ell_bone = np.arange(16)
    if palm_ellipsoids == 3:
        c, axes, half = ell_center[0].copy(), ell_axes[0], ell_half[0].copy()
        side = half * np.array([1.0, 0.5, 1.0])
        offset = axes[:, 1] * 0.5 * half[1]  # the palm frame's y: toward the thumb
        ell_bone = np.r_[ell_bone, 0, 0]
        ell_center = np.vstack([ell_center, c + offset, c - offset])
        ell_axes = np.concatenate([ell_axes, axes[None], axes[None]])
        ell_half = np.vstack([ell_half, side, side])
        ell_half[0] = side
        chains = list(links[0])  # each palm part blends with the others and every chain
        links += [[], []]
        for e in (0, 16, 17):
            links[e] = chains + [x for x in (0, 16, 17) if x != e]
        for b in chains:
            links[b] = links[b] + [16, 17]
    # the palm's cupping: the ring and little fingers turn about their metacarpals' CMC
    n_b = len(bone_names)
    cup = (np.full(n_b, -1, dtype=np.int64), np.zeros(n_b), np.zeros((n_b, 3)),
           np.zeros((n_b, 3)))
    wrist = rest[JOINT_INDEX["wrist"]]
    for finger, gain in palm_cup(hand).items():
        if gain <= 0.0:
            continue
        b = bone_names.index(f"{finger}_prox")
        mcp = rest[JOINT_INDEX[f"{finger}_mcp"]]
        pivot = wrist + CMC_FRACTION * (mcp - wrist)
        cup[0][b] = PARAM_INDEX[f"{finger}_mcp_flex"]
        cup[1][b] = gain
        cup[2][b] = _bone_frame(pivot, mcp)[:, 1]  # the metacarpal's flexion axis
        cup[3][b] = pivot
    lower, upper = default_limits() if limits is None else limits
    return _finish(PARAM_NAMES, lower, upper, bone_names, parent, origin, bone_dofs, dof_axis,
                   ell_bone, ell_center, ell_axes, ell_half, links, joint_bone, rest,
                   hand.side == "left", blend, cup)


GLOVE_PARAM_NAMES = ("tx", "ty", "tz", "rx", "ry", "rz", "fingers_flex", "thumb_flex",
                     "thumb_abd")


def build_glove_model(hand: HandMeasurements, blend: float = DEFAULT_BLEND_MM) -> ArticulatedModel:
    """The report's three-ellipsoid glove (report 3.5, Fig. 16): 9 DOF.

    Palm, the four fingers as one ellipsoid bending at the MCP line, and the
    thumb (its CMC's flexion and abduction). Its joints are the 21 of the full
    hand with the four fingers straight and bent together at the MCP.
    """
    lo26, hi26 = default_limits()
    rest = hand.rest_joints
    fingers_mcp = np.array([hand.joint(f"{f}_mcp") for f in FINGERS])
    fingers_tip = np.array([hand.joint(f"{f}_tip") for f in FINGERS])
    base, tip = fingers_mcp.mean(axis=0), fingers_tip.mean(axis=0)
    fframe = _bone_frame(base, tip)
    spread = (fingers_tip - base) @ fframe
    radius = np.mean([hand.segment_radius[f"{f}_mcp"] for f in FINGERS])
    f_half = np.array([np.linalg.norm(tip - base) / 2 + radius / 2,
                       (spread[:, 1].max() - spread[:, 1].min()) / 2 + radius,
                       radius])
    f_centre = (base + tip) / 2
    t_o, t_c = hand.joint("thumb_cmc"), hand.joint("thumb_tip")
    tframe = _bone_frame(t_o, t_c)
    t_r = hand.segment_radius["thumb_mcp"]
    t_half = np.array([np.linalg.norm(t_c - t_o) / 2, t_r, t_r])
    palm = _palm_ellipsoid(hand)
    dof_axis = np.zeros((9, 3))
    dof_axis[6] = fframe[:, 1]
    dof_axis[7] = tframe[:, 1]
    dof_axis[8] = tframe[:, 2]
    joint_bone = np.zeros(21, dtype=int)
    for n in JOINT_NAMES:
        if n.startswith("thumb"):
            joint_bone[JOINT_INDEX[n]] = 2
        elif n != "wrist":
            joint_bone[JOINT_INDEX[n]] = 1
    joint_bone[JOINT_INDEX["thumb_cmc"]] = 2
    lower = np.r_[np.full(6, -np.inf), lo26[PARAM_INDEX["middle_mcp_flex"]],
                  lo26[PARAM_INDEX["thumb_cmc_flex"]], lo26[PARAM_INDEX["thumb_cmc_abd"]]]
    upper = np.r_[np.full(6, np.inf), hi26[PARAM_INDEX["middle_mcp_flex"]],
                  hi26[PARAM_INDEX["thumb_cmc_flex"]], hi26[PARAM_INDEX["thumb_cmc_abd"]]]
    return _finish(
        GLOVE_PARAM_NAMES, lower, upper, ("palm", "fingers", "thumb"), [-1, 0, 0],
        [rest[0], base, t_o], [[-1, -1], [6, -1], [8, 7]], dof_axis, [0, 1, 2],
        [palm[0], f_centre, (t_o + t_c) / 2], [palm[1], fframe, tframe],
        [palm[2], f_half, t_half], [[1, 2], [0], [0]], joint_bone, rest,
        hand.side == "left", blend)


SINGLE_PARAM_NAMES = ("tx", "ty", "tz", "rx", "ry", "rz")


def build_single_model(hand: HandMeasurements, blend: float = DEFAULT_BLEND_MM) -> ArticulatedModel:
    """The report's simplest model (report 3.5): one ellipsoid, 6 DOF.

    The ellipsoid spans the open hand: along the wrist -> middle fingertip
    axis, across the fingers and thumb, and the palm's thickness.
    """
    rest = hand.rest_joints
    frame = _bone_frame(hand.joint("wrist"), hand.joint("middle_tip"))
    local = (rest - hand.joint("wrist")) @ frame
    lo, hi = local.min(axis=0), local.max(axis=0)
    half = np.maximum((hi - lo) / 2, hand.palm_thickness / 2)
    half[2] = hand.palm_thickness / 2
    centre = hand.joint("wrist") + frame @ ((hi + lo) / 2 * np.array([1, 1, 0]))
    return _finish(
        SINGLE_PARAM_NAMES, np.full(6, -np.inf), np.full(6, np.inf), ("hand",), [-1],
        [rest[0]], [[-1, -1]], np.zeros((6, 3)), [0], [centre], [frame], [half], [[]],
        np.zeros(21, dtype=int), rest, hand.side == "left", blend)
