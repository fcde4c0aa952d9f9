"""A second synthetic hand family, ``pronated``: a skeleton and a shape of its own.

The default synthetic hand (``capsule``, :mod:`handtrack.synth.scene`) is
posed by the tracker's own model kinematics, so whatever its thumb does the
model can follow. This family is not: it has its own forward kinematics
(:class:`PronatedHand`) and its own surface (:class:`PronatedScene`), after
the anatomy the tracker's model simplifies:

* **The thumb's saddle joint** (trapeziometacarpal, CMC) turns about two
  axes that are neither orthogonal (72 degrees apart) nor intersecting: the
  flexion-extension axis passes through the trapezium, 6 mm proximal of the
  joint, the abduction-adduction axis through the metacarpal's base, 4 mm
  distal of it (Hollister et al. 1992, J Orthop Res 10:454; Chang & Pollard
  2008, J Biomech 41:1052). The abduction axis is oblique to the metacarpal
  (it has a component along the bone), so palmar abduction pronates the
  metacarpal: the conjunct rotation of opposition.
* **A pronated thumb column**: the thumb's nail faces
  :data:`THUMB_PRONATION_DEG` from the fingers' nails at rest, so its MCP and
  IP flexion fold it across the palm, toward the little finger.
* **Fingers that converge**: each finger's flexion axes are tilted about the
  bone's dorsal axis (index -2, middle 3, ring 6, little 10 degrees), so a
  flexing finger also moves toward the thumb's side (flexed fingers point to
  the scaphoid).
* **A palm that cups**: the ring and little metacarpals are bones of their
  own, flexing at their CMC joints about oblique axes, coupled to their
  finger's MCP flexion and to the thumb's palmar abduction.

The pose vector has the 26 entries of the model's (same names, same signs:
flexion positive toward the palm, thumb CMC abduction positive away from the
index), but the angles turn about these axes: the same numbers make another
hand. :class:`PronatedHand` offers what :func:`handtrack.synth.motion.make_motion`
and a scene need of a model (``joints``, ``pose``, ``lower``/``upper``,
``arch``), so the motions are solved in its own kinematics.

Its shape: tapered capsules (fingers thicker at the base, rounder tips), a
thenar eminence on the thumb's metacarpal, a palm slab that ends at the ring
finger with the ring and little metacarpals as capsules of their own (they
move when the palm cups), the same wrist and sleeve as the capsule hand.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from scipy.spatial.transform import Rotation

from handtrack.model.hand import FINGERS, JOINT_INDEX, HandMeasurements
from handtrack.model.skeleton import PARAM_INDEX, PARAM_NAMES
from handtrack.synth.scene import (
    TIP_INSET,
    HandShape,
    Scene,
    _cone_row,
    _convex_hull,
    bone_transforms,
)

__all__ = ["FAMILIES", "PronatedHand", "PronatedScene", "PronatedShape", "family_hand",
           "family_kinematics",
           "family_scene", "family_shape", "flat_thumb_model", "THUMB_PRONATION_DEG"]

#: The synthetic hand families: ``capsule`` (the model's kinematics, the
#: default), ``pronated`` (this module) and ``capsule_flat`` (the capsule
#: hand posed by the report's finger-like thumb and its former limits: the
#: synthetic hand of the project before the model's thumb was pronated).
FAMILIES = ("capsule", "pronated", "capsule_flat")

#: The thumb's former CMC limits (degrees), for ``capsule_flat``.
FLAT_THUMB_LIMITS_DEG = {"thumb_cmc_flex": (-20.0, 50.0), "thumb_cmc_abd": (-30.0, 45.0)}

#: Angle (degrees) of the thumb's nail from the fingers' nails at rest,
#: about the thumb's length (the issue's 45-90 degrees).
THUMB_PRONATION_DEG = 60.0
#: Finger flexion axes' tilt toward the hand's dorsal axis (degrees).
CONVERGENCE_DEG = {"index": -2.0, "middle": 3.0, "ring": 6.0, "little": 10.0}
#: Metacarpal flexion at the CMC per unit of (finger MCP flexion, thumb CMC flexion).
CUP_COUPLING = {"ring": (0.06, 0.05), "little": (0.13, 0.12)}
#: Where the CMC axes pass: FE this far proximal of the joint, AA this far distal (mm).
CMC_FE_OFFSET_MM = 6.0
CMC_AA_OFFSET_MM = 4.0

#: Limits of the family's angles (degrees): a real thumb's range (Kapandji;
#: Hume et al. 1990 for MCP/IP; Cooney et al. 1981 for the CMC).
LIMITS_DEG = {
    "thumb_cmc_flex": (-15.0, 70.0), "thumb_cmc_abd": (-35.0, 40.0),
    "thumb_mcp_flex": (-10.0, 70.0), "thumb_ip_flex": (-20.0, 85.0),
    **{f"{f}_mcp_flex": (-25.0, 95.0) for f in FINGERS},
    **{f"{f}_pip_flex": (0.0, 115.0) for f in FINGERS},
    **{f"{f}_dip_flex": (-5.0, 85.0) for f in FINGERS},
    "index_mcp_abd": (-20.0, 25.0), "middle_mcp_abd": (-15.0, 15.0),
    "ring_mcp_abd": (-20.0, 15.0), "little_mcp_abd": (-30.0, 20.0),
}

#: Bones, parents first: the model's 16 and the ring and little metacarpals.
BONES = ("palm", "thumb_meta", "thumb_prox", "thumb_dist",
         *[f"{f}_{s}" for f in FINGERS
           for s in ((("meta",) if f in ("ring", "little") else ()) + ("prox", "mid", "dist"))])

_EZ = np.array([0.0, 0.0, 1.0])


def _unit(v):
    v = np.asarray(v, float)
    return v / np.linalg.norm(v)


def _rot(axis, angle):
    return Rotation.from_rotvec(np.asarray(axis, float) * float(angle)).as_matrix()


@dataclass
class _Turn:
    """A rotation of a bone about ``axis`` (rest frame) through ``point``, of angle
    ``coef @ params`` (radians), clipped below at ``floor``."""

    axis: np.ndarray
    point: np.ndarray
    coef: np.ndarray
    floor: float = -np.inf


@dataclass
class _Arch:
    """What a scene reads of a model's arrays (cf. ArticulatedModel)."""

    bone_names: tuple
    bone_parent: np.ndarray
    bone_origin: np.ndarray
    joint_bone: np.ndarray
    joint_rest: np.ndarray

    @property
    def n_bones(self) -> int:
        return len(self.bone_names)


@dataclass
class _PoseState:
    params: np.ndarray
    Rb: np.ndarray
    cb: np.ndarray


class PronatedHand:
    """Forward kinematics of the ``pronated`` family for one hand.

    Parameters
    ----------
    hand : HandMeasurements
        Rest joints (flat open hand), radii, palm thickness (the joints at
        zero pose are exactly the rest joints, as the model's).

    Attributes
    ----------
    lower, upper : ndarray, shape (26,)
        Limits (radians; the global six free).
    arch : object
        Bone names, parents, rest origins; the bone of each joint.
    """

    n_params = len(PARAM_NAMES)
    param_names = PARAM_NAMES

    def __init__(self, hand: HandMeasurements):
        self.hand = hand
        rest = hand.rest_joints
        P = self.n_params
        J = JOINT_INDEX
        lo = np.full(P, -np.inf)
        hi = np.full(P, np.inf)
        for n, (a, b) in LIMITS_DEG.items():
            lo[PARAM_INDEX[n]], hi[PARAM_INDEX[n]] = np.radians([a, b])
        self.lower, self.upper = lo, hi

        def c(**w):
            v = np.zeros(P)
            for n, k in w.items():
                v[PARAM_INDEX[n]] = k
            return v

        B = len(BONES)
        bi = {n: i for i, n in enumerate(BONES)}
        parent = np.full(B, -1)
        origin = np.zeros((B, 3))
        turns: list[list[_Turn]] = [[] for _ in range(B)]
        origin[0] = rest[J["wrist"]]

        # -- thumb: saddle CMC, pronated column
        cmc, mcp, ip, tip = (rest[J[f"thumb_{n}"]] for n in ("cmc", "mcp", "ip", "tip"))
        u0 = _unit(mcp - cmc)
        radial = _unit(np.cross(_EZ, u0))  # in the palm plane, away from the index
        fe_axis = _unit(_EZ - 0.3 * u0 + 0.25 * radial)  # + : radial abduction
        aa_axis = _unit(radial - 0.35 * u0)  # + : palmar, with pronation
        b = bi["thumb_meta"]
        parent[b], origin[b] = 0, cmc
        turns[b] = [_Turn(fe_axis, cmc - CMC_FE_OFFSET_MM * u0 - 2.0 * _EZ, c(thumb_cmc_abd=1.0)),
                    _Turn(aa_axis, cmc + CMC_AA_OFFSET_MM * u0, c(thumb_cmc_flex=1.0))]
        beta = np.radians(THUMB_PRONATION_DEG)
        for name, o, ch, prev in (("thumb_prox", mcp, ip, "thumb_meta"),
                                  ("thumb_dist", ip, tip, "thumb_prox")):
            u = _unit(ch - o)
            r = _unit(np.cross(_EZ, u))
            nail = np.cos(beta) * _EZ + np.sin(beta) * r
            nail = _unit(nail - (nail @ u) * u)
            axis = _unit(np.cross(u, -nail))  # + : toward the pad, across the palm
            b = bi[name]
            parent[b], origin[b] = bi[prev], o
            key = "thumb_mcp_flex" if name == "thumb_prox" else "thumb_ip_flex"
            turns[b] = [_Turn(axis, o, c(**{key: 1.0}))]

        # -- fingers (ring and little on metacarpals of their own)
        wrist = rest[J["wrist"]]
        for f in FINGERS:
            m, p, d, t = (rest[J[f"{f}_{n}"]] for n in ("mcp", "pip", "dip", "tip"))
            base = 0
            if f in CUP_COUPLING:
                b = bi[f"{f}_meta"]
                cm = wrist + 0.22 * (m - wrist)  # the CMC joint
                v = _unit(m - cm)
                ax = _unit(np.cross(_EZ, v) + 0.25 * v)  # oblique: cups and turns
                kf, kt = CUP_COUPLING[f]
                parent[b], origin[b] = 0, cm
                turns[b] = [_Turn(ax, cm, c(**{f"{f}_mcp_flex": kf, "thumb_cmc_flex": kt}),
                                  floor=0.0)]
                base = b
            tilt = np.radians(CONVERGENCE_DEG[f])
            prev = base
            for seg, o, ch in (("prox", m, p), ("mid", p, d), ("dist", d, t)):
                x = _unit(ch - o)
                z = _unit(_EZ - (_EZ @ x) * x)
                y = np.cross(z, x)
                k = 1.0 if seg == "prox" else 0.5
                flex_axis = _unit(np.cos(k * tilt) * y + np.sin(k * tilt) * z)
                b = bi[f"{f}_{seg}"]
                parent[b], origin[b] = prev, o
                if seg == "prox":
                    turns[b] = [_Turn(z, o, c(**{f"{f}_mcp_abd": 1.0})),
                                _Turn(flex_axis, o, c(**{f"{f}_mcp_flex": 1.0}))]
                else:
                    key = f"{f}_pip_flex" if seg == "mid" else f"{f}_dip_flex"
                    turns[b] = [_Turn(flex_axis, o, c(**{key: 1.0}))]
                prev = b

        joint_bone = np.zeros(21, dtype=np.int64)
        for f, segs in [("thumb", (("cmc", "meta"), ("mcp", "prox"), ("ip", "dist")))] + [
                (f, (("mcp", "prox"), ("pip", "mid"), ("dip", "dist"))) for f in FINGERS]:
            for jn, sn in segs:
                joint_bone[J[f"{f}_{jn}"]] = bi[f"{f}_{sn}"]
            joint_bone[J[f"{f}_tip"]] = bi[f"{f}_{segs[-1][1]}"]
        self.turns = turns
        self.arch = _Arch(BONES, parent, origin, joint_bone, rest.copy())
        self.mirror = hand.side == "left"

    def pose(self, params) -> _PoseState:
        """World rotation ``Rb`` (B, 3, 3) and origin ``cb`` (B, 3) of every bone."""
        if isinstance(params, _PoseState):
            return params
        a = np.asarray(params, float).reshape(self.n_params)
        arch = self.arch
        B = arch.n_bones
        R = np.zeros((B, 3, 3))
        T = np.zeros((B, 3))  # X = R x + T for rest points x of the bone
        S = np.diag([1.0, 1.0, -1.0]) if self.mirror else np.eye(3)
        R[0] = Rotation.from_rotvec(a[3:6]).as_matrix() @ S
        T[0] = a[0:3]
        for b in range(1, B):
            p = arch.bone_parent[b]
            Rl, Tl = np.eye(3), np.zeros(3)
            for t in self.turns[b]:  # first turn outermost: R = R1 R2 ...
                ang = max(float(t.coef @ a), t.floor)
                Rk = _rot(t.axis, ang)
                Tk = t.point - Rk @ t.point
                Tl = Tl + Rl @ Tk
                Rl = Rl @ Rk
            R[b] = R[p] @ Rl
            T[b] = R[p] @ Tl + T[p]
        cb = np.einsum("bij,bj->bi", R, arch.bone_origin) + T
        return _PoseState(a, R, cb)

    def joints(self, params) -> np.ndarray:
        """World positions of the 21 joints, shape (21, 3) (mm)."""
        st = self.pose(params)
        jb = self.arch.joint_bone
        x = self.arch.joint_rest - self.arch.bone_origin[jb]
        return st.cb[jb] + np.einsum("nij,nj->ni", st.Rb[jb], x)

    def world(self, st, b, x):
        """Rest point ``x`` of bone ``b`` in the world at pose state ``st``."""
        return st.cb[b] + st.Rb[b] @ (np.asarray(x, float) - self.arch.bone_origin[b])


@dataclass
class PronatedShape:
    """The ``pronated`` family's geometry in the rest frame.

    Attributes
    ----------
    capsules : list of (int, ndarray, ndarray, float, float, int)
        Bone, rest ends a and b, radii at a and b, group (0 thumb, 1-4 index..little).
        Ends named by a joint are taken from the posed joints (so a capsule
        ends exactly at them); the others move rigidly with their bone.
    joint_ends : list of (str or None, str or None)
        For each capsule, the joint names its ends sit on (None: rigid).
    poly, palm_r, palm_z0, wrist, sleeve, side
        As :class:`HandShape`.
    """

    capsules: list
    joint_ends: list
    poly: np.ndarray
    palm_r: float
    palm_z0: float
    wrist: list
    sleeve: tuple
    side: str = "right"
    extra: dict = field(default_factory=dict)

    @classmethod
    def from_hand(cls, hand: HandMeasurements, kin: PronatedHand | None = None
                  ) -> "PronatedShape":
        kin = kin or PronatedHand(hand)
        base = HandShape.from_hand(hand)
        R = hand.segment_radius
        bi = {n: i for i, n in enumerate(BONES)}
        caps, ends = [], []

        def add(bone, a, b, r1, r2, g, ja=None, jb=None):
            caps.append((bone, np.asarray(a, float), np.asarray(b, float), float(r1),
                         float(r2), g))
            ends.append((ja, jb))

        rest = hand.rest_joints
        J = JOINT_INDEX
        # thumb: a thicker metacarpal and a thenar eminence
        cmc, mcp = rest[J["thumb_cmc"]], rest[J["thumb_mcp"]]
        add(bi["thumb_meta"], cmc, mcp, 1.1 * R["thumb_cmc"], R["thumb_mcp"], 0,
            "thumb_cmc", "thumb_mcp")
        palmar = np.array([0.0, 0.0, -1.0])
        inward = _unit(np.cross(_unit(mcp - cmc), _EZ))  # toward the palm's middle
        add(bi["thumb_meta"], cmc + 0.1 * (mcp - cmc) + 3.0 * palmar + 4.0 * inward,
            cmc + 0.7 * (mcp - cmc) + 3.0 * palmar + 3.0 * inward, 13.0, 10.0, 0)
        segs = [("thumb", ("cmc", "mcp", "ip", "tip"))] + [
            (f, ("mcp", "pip", "dip", "tip")) for f in FINGERS]
        for g, (f, names) in enumerate(segs):
            for k in range(3):
                if f == "thumb" and k == 0:
                    continue
                j0, j1 = f"{f}_{names[k]}", f"{f}_{names[k + 1]}"
                r1 = R[j0] * (1.06 if k == 0 else 1.0)
                r2 = R[f"{f}_{names[k + 1]}"] if k < 2 else 0.75 * R[j0]
                add(int(kin.arch.joint_bone[J[j0]]), rest[J[j0]], rest[J[j1]], r1, r2, g,
                    j0, j1)
        # the ulnar palm: the ring and little metacarpals
        rp = 0.5 * hand.palm_thickness
        for f, g in (("ring", 3), ("little", 4)):
            b = bi[f"{f}_meta"]
            m = rest[J[f"{f}_mcp"]]
            cm = kin.arch.bone_origin[b]
            add(b, cm + 0.3 * (m - cm), m - 0.15 * rp * _unit(m - cm),
                0.8 * rp, (0.85 if f == "ring" else 0.78) * rp, g)
        # palm slab: the capsule hand's polygon, cut off past the ring metacarpal
        ring_y = rest[J["ring_mcp"]][1]
        poly = base.poly.copy()
        poly[:, 1] = np.maximum(poly[:, 1], ring_y + 2.0)
        poly = _convex_hull(np.unique(np.round(poly, 6), axis=0))
        return cls(caps, ends, poly, base.palm_r, base.palm_z0, base.wrist, base.sleeve,
                   hand.side)


class PronatedScene(Scene):
    """The ``pronated`` hand at one pose, traced as :class:`Scene` is.

    Parameters
    ----------
    shape : PronatedShape
    kin : PronatedHand
    pose : ndarray, shape (26,)
    seed : int
    """

    def __init__(self, shape: PronatedShape, kin: PronatedHand, pose, seed: int = 0):
        self.shape = shape
        self.pose = np.asarray(pose, float)
        st = kin.pose(self.pose)
        X = kin.joints(st)
        arch = kin.arch
        self.xf = bone_transforms(arch, st)
        self.joints = X
        rows, groups, bones = [], [], []
        for (bone, a, b, r1, r2, g), (ja, jb) in zip(shape.capsules, shape.joint_ends,
                                                     strict=True):
            pa = X[JOINT_INDEX[ja]] if ja else kin.world(st, bone, a)
            pb = X[JOINT_INDEX[jb]] if jb else kin.world(st, bone, b)
            if jb and jb.endswith("_tip"):
                pb = pb - TIP_INSET * r2 * _unit(pb - pa)
            rows.append(_cone_row(pa, pb, r1, r2))
            groups.append(g)
            bones.append(int(bone))
        self._assemble(shape, rows, groups, bones, lambda b, x: kin.world(st, b, x), seed)


def flat_thumb_model(hand: HandMeasurements):
    """The full model with the report's finger-like thumb (no pronation, an
    orthogonal CMC) and the thumb's former limits."""
    from handtrack.model.hand_model import HandModel
    from handtrack.model.limits import default_limits
    from handtrack.model.skeleton import build_full_model

    h = HandMeasurements(hand.rest_joints, hand.segment_radius, hand.palm_thickness, hand.side,
                         extra={**(hand.extra or {}), "thumb_pronation_deg": 0.0,
                                "thumb_cmc_conjunct_deg": 0.0})
    lo, hi = default_limits()
    for n, (a, b) in FLAT_THUMB_LIMITS_DEG.items():
        lo[PARAM_INDEX[n]], hi[PARAM_INDEX[n]] = np.radians([a, b])
    return HandModel(build_full_model(h, limits=(lo, hi)), h)


def family_hand(family: str, hand: HandMeasurements) -> HandMeasurements:
    """The hand file that describes a family's hand to the tracker (its ``hand.yaml``).

    ``pronated``: ``hand`` with the palm's cupping of the family in the model's
    terms, ``palm_cup_ring`` and ``palm_cup_little`` (:data:`CUP_COUPLING`'s
    MCP part: the model couples the metacarpals to their MCP only, about
    their flexion axis; the family's oblique axes and its coupling to the
    thumb it cannot follow). Other families: ``hand`` itself.
    """
    if family != "pronated":
        return hand
    extra = {**(hand.extra or {}),
             **{f"palm_cup_{f}": float(CUP_COUPLING[f][0]) for f in ("ring", "little")}}
    return HandMeasurements(hand.rest_joints, hand.segment_radius, hand.palm_thickness,
                            hand.side, extra=extra)


def family_kinematics(family: str, hand: HandMeasurements):
    """The forward kinematics that poses a family's hand: a HandModel or a PronatedHand."""
    if family == "capsule":
        from handtrack.model.hand_model import HandModel

        return HandModel.full(hand)
    if family == "capsule_flat":
        return flat_thumb_model(hand)
    if family == "pronated":
        return PronatedHand(hand)
    raise ValueError(f"unknown hand family {family!r}; one of {', '.join(FAMILIES)}")


def family_shape(family: str, hand: HandMeasurements, kin=None):
    """The rest geometry of a family's hand."""
    if family in ("capsule", "capsule_flat"):
        return HandShape.from_hand(hand)
    if family == "pronated":
        return PronatedShape.from_hand(hand, kin)
    raise ValueError(f"unknown hand family {family!r}; one of {', '.join(FAMILIES)}")


def family_scene(family: str, shape, kin, pose, seed: int = 0) -> Scene:
    """The scene of a family's hand at ``pose``."""
    if family == "pronated":
        return PronatedScene(shape, kin, pose, seed=seed)
    return Scene(shape, kin, pose, seed=seed)

