"""BVH motion export of a tracked hand, and a small BVH reader with forward kinematics.

The hierarchy is the hand's skeleton, in the sequence's world frame and in
millimetres:

* ``ROOT wrist`` (the palm bone), 6 channels
  ``Xposition Yposition Zposition Zrotation Xrotation Yrotation``;
* one ``JOINT`` per finger bone, named by the joint at its proximal end
  (``thumb_cmc thumb_mcp thumb_ip``, ``index_mcp index_pip index_dip``, ...,
  the shared joint names), 3 channels ``Zrotation Xrotation Yrotation``;
* the fingertips are the ``End Site`` of each chain's last joint
  (``thumb_ip``'s end site is ``thumb_tip``, ``index_dip``'s is ``index_tip``);
* a hand whose palm cups (``palm_cup_ring`` / ``palm_cup_little`` in its
  hand.yaml) has a joint ``ring_cmc`` / ``little_cmc`` at the metacarpal's
  pivot between the wrist and that finger's MCP, turned by the coupled angle.

A joint's channels give its rotation relative to its parent,
``R = Rz(z) Rx(x) Ry(y)`` (degrees), and world positions follow the usual
BVH forward kinematics ``p_j = p_parent + G_parent offset_j``,
``G_j = G_parent R_j`` (root: ``p = offset + position channels``). All
rotations are the identity at the model's zero pose of a right hand, so the
offsets are the rest skeleton of ``hand.yaml``.

Left hands: the model's root carries the mirror ``S = diag(1, 1, -1)``
(``R_root = exp([r]x) S``), which BVH cannot express. Writing every bone's
orientation as ``Rb = Q S`` with ``Q`` a proper rotation, the model's
``c_b = c_parent + Rb_parent (o_b - o_parent)`` equals
``c_parent + Q_parent S (o_b - o_parent)``: the file holds the mirrored rest
offsets ``S (o_b - o_parent)`` and the rotations ``Q``, and its forward
kinematics gives the model's joints exactly.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from handtrack.errors import InputError
from handtrack.model.hand import JOINT_INDEX, JOINT_NAMES

__all__ = ["ROTATION_ORDER", "Bvh", "bvh_skeleton", "pose_to_channels", "bvh_text",
           "write_bvh", "read_bvh", "bvh_forward_kinematics", "bvh_hand_joints"]

#: The order of the rotation channels of every joint (``R = Rz Rx Ry``).
ROTATION_ORDER = "ZXY"

# bone name -> BVH joint name (the joint at the bone's proximal end)
_BONE_JOINT = {"palm": "wrist", "thumb_meta": "thumb_cmc", "thumb_prox": "thumb_mcp",
               "thumb_dist": "thumb_ip"}
for _f in ("index", "middle", "ring", "little"):
    _BONE_JOINT.update({f"{_f}_prox": f"{_f}_mcp", f"{_f}_mid": f"{_f}_pip",
                        f"{_f}_dist": f"{_f}_dip"})


@dataclass
class Bvh:
    """A parsed BVH file.

    Attributes
    ----------
    names : list of str, length J
        Joints in file order (the root first); an ``End Site`` is named
        ``<parent>_end``.
    parents : ndarray of int, shape (J,)
        Parent index (-1 for a root).
    offsets : ndarray, shape (J, 3)
    channels : list of list of str
        Each joint's channels (empty for an end site).
    frame_time : float
        Seconds per frame.
    motion : ndarray, shape (F, C)
        The channel values, C = total number of channels.
    """

    names: list
    parents: np.ndarray
    offsets: np.ndarray
    channels: list
    frame_time: float
    motion: np.ndarray
    end_site: list = field(default_factory=list)

    @property
    def n_frames(self) -> int:
        return self.motion.shape[0]


# --- writing ---------------------------------------------------------------------------

def _nodes(model):
    """The BVH joints of a full model: ``(name, parent node, bone, cup)`` each, in
    order (parents first). A bone that cups (``arch.bone_cup``) hangs from a
    joint of its own at its pivot, ``ring_cmc`` or ``little_cmc``, whose
    rotation is the coupled turn (``cup`` True)."""
    arch = model.arch
    try:
        names = [_BONE_JOINT[b] for b in arch.bone_names]
    except KeyError as exc:
        raise ValueError(f"BVH export needs the full hand model; bone {exc} unknown") from None
    nodes, node_of = [], {}
    for b, name in enumerate(names):
        p = int(arch.bone_parent[b])
        parent = -1 if p < 0 else node_of[p]
        if arch.bone_cup[b] >= 0:
            nodes.append((name.split("_")[0] + "_cmc", parent, b, True))
            parent = len(nodes) - 1
        node_of[b] = len(nodes)
        nodes.append((name, parent, b, False))
    return nodes


def bvh_skeleton(model):
    """The BVH hierarchy of a full hand model.

    Returns
    -------
    names : list of str
        BVH joint names: each bone's (model bone order), with ``ring_cmc`` /
        ``little_cmc`` before a finger whose palm cups (its CMC pivot).
    parents : ndarray of int, shape (N,)
    offsets : ndarray, shape (N, 3)
        Rest offset of each joint from its parent (root: 0), mirrored for a
        left hand (mm).
    ends : dict of int to (str, ndarray (3,))
        For each joint ending a chain: the tip joint's name and its offset.
    """
    arch = model.arch
    nodes = _nodes(model)
    S = np.diag([1.0, 1.0, -1.0]) if arch.mirror else np.eye(3)

    def rest_point(k):  # where joint k sits in the rest hand
        _, _, b, cup = nodes[k]
        return arch.cup_pivot[b] if cup else arch.bone_origin[b]

    names = [n[0] for n in nodes]
    parents = np.array([n[1] for n in nodes], dtype=np.int64)
    offsets = np.zeros((len(nodes), 3))
    for k in range(1, len(nodes)):
        offsets[k] = S @ (rest_point(k) - rest_point(int(parents[k])))
    has_child = set(int(p) for p in parents if p >= 0)
    ends = {}
    for k, (name, _, b, _) in enumerate(nodes):
        if k in has_child:
            continue
        tip = name.split("_")[0] + "_tip"
        ends[k] = (tip, S @ (arch.joint_rest[JOINT_INDEX[tip]] - arch.bone_origin[b]))
    return names, parents, offsets, ends


def pose_to_channels(model, params) -> np.ndarray:
    """The BVH channel values of one pose, shape (3 + 3 N,).

    Root position (mm), then each joint's ``Z X Y`` rotation (degrees) relative
    to its parent, in :func:`bvh_skeleton`'s order.
    """
    from scipy.spatial.transform import Rotation

    arch = model.arch
    st = model.pose(params)
    S = np.diag([1.0, 1.0, -1.0]) if arch.mirror else np.eye(3)
    nodes = _nodes(model)
    Q = np.empty((len(nodes), 3, 3))           # proper rotations
    for k, (_, parent, b, cup) in enumerate(nodes):
        if cup:  # the parent bone's frame turned by the coupled angle
            turn = Rotation.from_rotvec(arch.cup_axis[b] * arch.cup_gain[b]
                                        * st.params[arch.bone_cup[b]]).as_matrix()
            Q[k] = st.Rb[nodes[parent][2]] @ turn @ S
        else:
            Q[k] = st.Rb[b] @ S
    local = Q.copy()
    for k in range(1, len(nodes)):
        local[k] = Q[nodes[k][1]].T @ Q[k]
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)  # gimbal lock: still exact as a matrix
        eul = Rotation.from_matrix(local).as_euler(ROTATION_ORDER, degrees=True)
    return np.concatenate([st.cb[0], eul.ravel()])


def _fmt(v: float) -> str:
    s = f"{v:.6f}"
    return "0.000000" if s == "-0.000000" else s


def bvh_text(model, params, frame_time: float) -> str:
    """The BVH file of a tracked sequence, as text.

    Parameters
    ----------
    model : HandModel
        The full model of the tracked hand.
    params : array_like, shape (F, 26)
        One pose per frame; a NaN row (a frame not fitted) repeats the last
        fitted pose (the first fitted one before it).
    frame_time : float
        Seconds per frame (1 / fps).

    Raises
    ------
    ValueError
        When no frame is fitted.
    """
    A = np.asarray(params, dtype=float).reshape(-1, model.n_params)
    good = np.all(np.isfinite(A), axis=1)
    if not good.any():
        raise ValueError("no fitted frame to export")
    names, parents, offsets, ends = bvh_skeleton(model)
    children = {b: [c for c in range(len(names)) if parents[c] == b] for b in range(len(names))}
    rot = " ".join(f"{a}rotation" for a in ROTATION_ORDER)
    lines = ["HIERARCHY"]

    def emit(b, depth):
        ind = "  " * depth
        o = offsets[b]
        if parents[b] < 0:
            lines.append(f"ROOT {names[b]}")
        else:
            lines.append(f"{ind}JOINT {names[b]}")
        lines.append(f"{ind}{{")
        lines.append(f"{ind}  OFFSET {_fmt(o[0])} {_fmt(o[1])} {_fmt(o[2])}")
        if parents[b] < 0:
            lines.append(f"{ind}  CHANNELS 6 Xposition Yposition Zposition {rot}")
        else:
            lines.append(f"{ind}  CHANNELS 3 {rot}")
        for c in children[b]:
            emit(c, depth + 1)
        if b in ends:
            e = ends[b][1]
            lines.append(f"{ind}  End Site")
            lines.append(f"{ind}  {{")
            lines.append(f"{ind}    OFFSET {_fmt(e[0])} {_fmt(e[1])} {_fmt(e[2])}")
            lines.append(f"{ind}  }}")
        lines.append(f"{ind}}}")

    for r in [b for b in range(len(names)) if parents[b] < 0]:
        emit(r, 0)
    # channel order of the file = depth-first order of the joints
    order = []

    def walk(b):
        order.append(b)
        for c in children[b]:
            walk(c)

    for r in [b for b in range(len(names)) if parents[b] < 0]:
        walk(r)
    lines += ["MOTION", f"Frames: {len(A)}", f"Frame Time: {frame_time:.8f}"]
    first = int(np.argmax(good))
    last = A[first]
    for a in A:
        if np.all(np.isfinite(a)):
            last = a
        ch = pose_to_channels(model, last)
        vals = list(ch[:3])
        rots = ch[3:].reshape(-1, 3)
        for b in order:
            vals += list(rots[b])
        lines.append(" ".join(_fmt(v) for v in vals))
    return "\n".join(lines) + "\n"


def write_bvh(path, model, params, frame_time: float) -> Path:
    """Write :func:`bvh_text` to ``path`` atomically."""
    from handtrack.io.atomic import atomic_write_text

    return atomic_write_text(path, bvh_text(model, params, frame_time))


# --- reading ---------------------------------------------------------------------------

def read_bvh(path) -> Bvh:
    """Parse a BVH file (any hierarchy, any channel order).

    Raises
    ------
    InputError
        Missing file or a malformed hierarchy or motion block; the message
        names the line.
    """
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise InputError("file not found", path) from None
    except (OSError, UnicodeDecodeError) as exc:
        raise InputError(f"cannot read: {exc}", path) from None
    lines = text.splitlines()
    names, parents, offsets, channels, end_site = [], [], [], [], []
    stack: list[int] = []
    pending = None  # (name, is_end) waiting for its "{"
    i = 0
    if not lines or lines[0].strip() != "HIERARCHY":
        raise InputError("does not start with HIERARCHY", path, "line 1")
    i = 1
    while i < len(lines):
        ln = lines[i].strip()
        where = f"line {i + 1}"
        i += 1
        if not ln:
            continue
        tok = ln.split()
        key = tok[0]
        if key in ("ROOT", "JOINT"):
            if len(tok) < 2:
                raise InputError(f"{key} without a name", path, where)
            pending = (" ".join(tok[1:]), False)
        elif key == "End":
            if not stack:
                raise InputError("End Site outside a joint", path, where)
            pending = (f"{names[stack[-1]]}_end", True)
        elif key == "{":
            if pending is None:
                raise InputError("'{' without ROOT, JOINT or End Site", path, where)
            names.append(pending[0])
            parents.append(stack[-1] if stack else -1)
            offsets.append(None)
            channels.append([])
            end_site.append(pending[1])
            stack.append(len(names) - 1)
            pending = None
        elif key == "}":
            if not stack:
                raise InputError("unbalanced '}'", path, where)
            stack.pop()
        elif key == "OFFSET":
            if not stack or len(tok) != 4:
                raise InputError("OFFSET needs 3 numbers inside a joint", path, where)
            try:
                offsets[stack[-1]] = [float(t) for t in tok[1:]]
            except ValueError:
                raise InputError(f"bad OFFSET {ln!r}", path, where) from None
        elif key == "CHANNELS":
            if not stack:
                raise InputError("CHANNELS outside a joint", path, where)
            try:
                n = int(tok[1])
            except (IndexError, ValueError):
                raise InputError(f"bad CHANNELS {ln!r}", path, where) from None
            ch = tok[2:]
            ok = {f"{a}{k}" for a in "XYZ" for k in ("position", "rotation")}
            if len(ch) != n or any(c not in ok for c in ch):
                raise InputError(f"bad CHANNELS {ln!r}", path, where)
            channels[stack[-1]] = ch
        elif key == "MOTION":
            break
        else:
            raise InputError(f"unexpected {key!r} in the hierarchy", path, where)
    else:
        raise InputError("no MOTION section", path)
    if stack or not names:
        raise InputError("unbalanced braces in the hierarchy", path)
    for k, o in enumerate(offsets):
        if o is None:
            raise InputError(f"joint {names[k]} has no OFFSET", path)

    def header(prefix):
        nonlocal i
        while i < len(lines) and not lines[i].strip():
            i += 1
        if i >= len(lines) or not lines[i].strip().startswith(prefix):
            raise InputError(f"expected '{prefix}'", path, f"line {i + 1}")
        val = lines[i].strip()[len(prefix):].strip()
        i += 1
        return val

    try:
        n_frames = int(header("Frames:"))
        frame_time = float(header("Frame Time:"))
    except ValueError:
        raise InputError("bad Frames or Frame Time", path, f"line {i}") from None
    n_ch = sum(len(c) for c in channels)
    rows = []
    for k in range(i, len(lines)):
        if not lines[k].strip():
            continue
        try:
            vals = [float(t) for t in lines[k].split()]
        except ValueError:
            raise InputError("not numbers", path, f"line {k + 1}") from None
        if len(vals) != n_ch:
            raise InputError(f"{len(vals)} values, expected {n_ch} channels", path,
                             f"line {k + 1}")
        rows.append(vals)
    if len(rows) != n_frames:
        raise InputError(f"Frames: {n_frames} but {len(rows)} motion lines", path, "MOTION")
    motion = np.asarray(rows, dtype=float).reshape(len(rows), n_ch)
    return Bvh(names, np.asarray(parents, dtype=np.int64), np.asarray(offsets, float),
               channels, frame_time, motion, end_site)


def _axis_rotation(axis: str, angle_deg: np.ndarray) -> np.ndarray:
    """Elementary rotations about x, y or z, shape (F, 3, 3)."""
    t = np.radians(angle_deg)
    c, s = np.cos(t), np.sin(t)
    R = np.zeros(t.shape + (3, 3))
    i = "XYZ".index(axis)
    j, k = (i + 1) % 3, (i + 2) % 3
    R[..., i, i] = 1.0
    R[..., j, j] = c
    R[..., k, k] = c
    R[..., k, j] = s
    R[..., j, k] = -s
    return R


def bvh_forward_kinematics(bvh: Bvh):
    """World positions of every joint and end site of every frame.

    Returns
    -------
    names : list of str
        ``bvh.names``.
    positions : ndarray, shape (F, J, 3)
    """
    F = bvh.n_frames
    J = len(bvh.names)
    pos = np.zeros((F, J, 3))
    rot = np.zeros((F, J, 3, 3))
    col = 0
    for j in range(J):
        local_t = np.broadcast_to(bvh.offsets[j], (F, 3)).copy()
        R = np.broadcast_to(np.eye(3), (F, 3, 3)).copy()
        for ch in bvh.channels[j]:
            v = bvh.motion[:, col]
            col += 1
            axis, kind = ch[0], ch[1:]
            if kind == "position":
                local_t[:, "XYZ".index(axis)] += v
            else:
                R = R @ _axis_rotation(axis, v)
        p = bvh.parents[j]
        if p < 0:
            pos[:, j] = local_t
            rot[:, j] = R
        else:
            pos[:, j] = pos[:, p] + np.einsum("fik,fk->fi", rot[:, p], local_t)
            rot[:, j] = rot[:, p] @ R
    return list(bvh.names), pos


def bvh_hand_joints(bvh: Bvh) -> np.ndarray:
    """The 21 hand joints (JOINT_NAMES order) of every frame, shape (F, 21, 3).

    The joints are found by name; a fingertip is the end site of its chain's
    last joint (``index_dip_end`` is ``index_tip``).

    Raises
    ------
    ValueError
        When a joint is missing from the file.
    """
    names, pos = bvh_forward_kinematics(bvh)
    where = {n: k for k, n in enumerate(names)}
    for k, n in enumerate(names):
        if n.endswith("_end") and bvh.end_site[k]:
            parent = n[: -len("_end")]
            where.setdefault(parent.split("_")[0] + "_tip", k)
    missing = [n for n in JOINT_NAMES if n not in where]
    if missing:
        raise ValueError(f"BVH lacks joints {missing}")
    return pos[:, [where[n] for n in JOINT_NAMES], :]

