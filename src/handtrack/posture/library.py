"""Posture vocabularies: named hand poses as YAML data files.

Two vocabularies ship with the package (``handtrack/posture/data``):
``gestures`` (the default: open, fist, point, victory, three, four,
thumbs_up, pinch, ok) and ``lsf`` (the French Sign Language fingerspelling
handshapes ``lsf_a`` ... ``lsf_z``). A user's file (``--postures FILE``)
adds postures to the chosen vocabulary or replaces some, or, with
``extends: none``, is a vocabulary of its own. The format is described in
``docs/postures.md``; in short::

    format: handtrack-postures/1
    vocabulary: gestures
    source: where the handshapes come from
    features: [index_mcp, ...]      # optional: the features compared (default all but pointing)
    tolerance: {angle: 15, ratio: 0.12, orientation: 25}   # defaults, by kind or feature
    recognition: {min_score: 0.2, max_z: 4, margin: 1.0, hysteresis: 3.0, min_frames: 3}
    postures:
      point:
        description: index only extended
        pose:                        # joint angles (degrees); groups of four or parameter names
          thumb: [35, -5, 40, 35]    # cmc_flex, cmc_abd, mcp_flex, ip_flex
          index: [4, 7, 6, 4]        # mcp_flex, mcp_abd, pip_flex, dip_flex
          middle: [80, 0, 95, 55]
          ring: [80, 0, 95, 55]
          little: [80, 0, 95, 55]
        orient: [0, 0, 0]            # optional: rotation vector (degrees, camera frame) from facing
        tolerance: {thumb_ip: 30}    # optional: per-feature tolerance (glob patterns allowed)
        ignore: [thumb_*]            # optional: features not compared
        base: other                  # optional: start from another posture's pose
        motion:                      # optional: a letter with movement (dynamic)
          tip: index_tip
          path: [[0, 0], [0.9, 0], [0, 0.8], [0.9, 0.8]]   # signer's view, palm lengths
          frames: 30
    transitions:                     # dynamic gestures between held postures
      grab: {from: [open], to: [fist]}
    motions:                         # trajectory gestures' thresholds
      wave: {...}
      swipe: {...}

>>> voc = load_vocabulary("gestures")                     # doctest: +SKIP
>>> voc.static_names[:3]
('open', 'fist', 'point')
"""

from __future__ import annotations

import fnmatch
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path

import numpy as np

from handtrack.errors import InputError
from handtrack.model.hand import FINGERS, JOINT_INDEX
from handtrack.model.skeleton import PARAM_INDEX, PARAM_NAMES
from handtrack.posture.features import FEATURE_KIND, FEATURE_NAMES, posture_features

__all__ = ["VOCABULARIES", "Motion", "Posture", "Vocabulary", "load_vocabulary",
           "read_postures", "FORMAT"]

FORMAT = "handtrack-postures/1"
#: The vocabularies shipped with the package.
VOCABULARIES = ("gestures", "lsf")

_GROUPS = {
    "thumb": ("thumb_cmc_flex", "thumb_cmc_abd", "thumb_mcp_flex", "thumb_ip_flex"),
    **{f: tuple(f"{f}_{j}" for j in ("mcp_flex", "mcp_abd", "pip_flex", "dip_flex"))
       for f in FINGERS},
}
_DEFAULT_TOL = {"angle": 15.0, "ratio": 0.12, "orientation": 25.0}
_DEFAULT_RECOGNITION = {"min_score": 0.2, "max_z": 4.0, "margin": 1.0, "hysteresis": 3.0,
                        "min_frames": 3}
DEFAULT_MOTIONS = {
    # wave: at least `swings` alternating sideways swings of the middle fingertip, each at
    # least `amplitude` palm lengths and at most `max_frames` frames long
    "wave": {"swings": 3, "amplitude": 0.3, "max_frames": 30, "joint": "middle_tip"},
    # swipe: one sideways move of the palm of at least `amplitude` palm lengths within
    # `max_frames` frames, not part of a wave
    "swipe": {"amplitude": 1.0, "max_frames": 30, "joint": "palm"},
    # letters with movement: the tip's path matched within `tolerance` palm lengths (rms)
    "letter": {"tolerance": 0.3, "min_score": 0.4, "min_path": 0.5},
    # transitions: the progress thresholds that start and end the segment; both postures
    # held at least `min_hold` frames (a posture passed through on the way between two
    # others is not held: thumb on index tip for 5-6 frames between ok and point)
    "transition": {"start": 0.1, "end": 0.9, "max_gap": 40, "min_hold": 8},
}


@dataclass
class Motion:
    """The movement of a letter with movement.

    Attributes
    ----------
    tip : str
        The joint that draws the path (a JOINT_NAMES name).
    path : ndarray, shape (K, 2)
        The path's corners in the signer's view (x to the signer's right,
        y down), in palm lengths, from its start.
    frames : int
        How long the synthesiser takes to draw it (frames).
    """

    tip: str
    path: np.ndarray
    frames: int = 30


@dataclass
class Posture:
    """One named posture.

    Attributes
    ----------
    name, description : str
    angles : ndarray, shape (26,)
        The pose's joint angles (radians; the global six are 0).
    orient : ndarray, shape (3,)
        Rotation vector (radians, camera frame: x right, y down, z away) of the
        hand from the open hand facing the camera.
    tolerance : dict of str to float
        Per-feature tolerance overrides (feature units).
    ignore : tuple of str
        Features not compared.
    motion : Motion or None
        Set for a letter with movement (a dynamic entry, not a per-frame label).
    """

    name: str
    description: str
    angles: np.ndarray
    orient: np.ndarray
    tolerance: dict = field(default_factory=dict)
    ignore: tuple = ()
    motion: Motion | None = None

    @property
    def dynamic(self) -> bool:
        return self.motion is not None


@dataclass
class Vocabulary:
    """A set of postures and the settings that recognise them.

    Attributes
    ----------
    name, description, source : str
    postures : dict of str to Posture
        In file order.
    features : tuple of str
        The features compared.
    tolerance : dict of str to float
        Default tolerance by feature kind ('angle', 'ratio', 'orientation')
        or by feature name.
    recognition : dict
        ``min_score`` (below it: unknown), ``max_z`` (a feature further than
        this many tolerances off: unknown), ``margin`` (the best must beat the
        second by this many log-likelihood units, else unknown),
        ``hysteresis`` (the current label is kept while within this many units
        of the best), ``min_frames`` (a new label must win this many frames in
        a row).
    transitions : dict of str to (tuple, tuple)
        Dynamic gestures from one held posture to another: name -> (from, to),
        ``'*'`` meaning any posture.
    motions : dict of str to dict
        The trajectory gestures looked for (``wave``, ``swipe``) and the
        thresholds of all (also ``letter``, ``transition``); defaults in
        :data:`DEFAULT_MOTIONS`.
    paths : list of Path
        The files it was read from.
    """

    name: str
    description: str = ""
    source: str = ""
    postures: dict = field(default_factory=dict)
    features: tuple = ()
    tolerance: dict = field(default_factory=lambda: dict(_DEFAULT_TOL))
    recognition: dict = field(default_factory=lambda: dict(_DEFAULT_RECOGNITION))
    transitions: dict = field(default_factory=dict)
    motions: dict = field(default_factory=dict)
    paths: list = field(default_factory=list)
    _cache: dict = field(default_factory=dict, repr=False)

    @property
    def names(self) -> tuple:
        return tuple(self.postures)

    @property
    def static_names(self) -> tuple:
        """The postures labelled frame by frame (those without motion)."""
        return tuple(n for n, p in self.postures.items() if not p.dynamic)

    @property
    def dynamic_names(self) -> tuple:
        """The letters with movement (found as segments)."""
        return tuple(n for n, p in self.postures.items() if p.dynamic)

    def pose(self, name: str, wrist=(0.0, 90.0, 450.0), side: str = "right") -> np.ndarray:
        """The full 26-parameter pose of a posture, facing a camera that looks
        along world +z (image y down) with ``orient`` applied, shape (26,)."""
        from scipy.spatial.transform import Rotation

        p = self.postures[name]
        a = p.angles.copy()
        fingers = np.array([0.0, -1.0, 0.0])
        back = np.array([0.0, 0.0, 1.0]) if side == "right" else np.array([0.0, 0.0, -1.0])
        R0 = np.column_stack([fingers, np.cross(back, fingers), back])
        R = Rotation.from_rotvec(p.orient) * Rotation.from_matrix(R0)
        a[0:3] = wrist
        a[3:6] = R.as_rotvec()
        return a

    def templates(self):
        """``(names, T, S, W)``: every posture's features (K, D), tolerances
        (K, D) and weights (K, D; 0 where not compared), over the default hand
        in the posture's pose. Cached."""
        if "t" not in self._cache:
            from handtrack.io.hand_file import default_hand
            from handtrack.model.hand_model import HandModel

            model = HandModel.full(default_hand())
            names = self.names
            D = len(FEATURE_NAMES)
            T = np.zeros((len(names), D))
            S = np.ones((len(names), D))
            W = np.zeros((len(names), D))
            used = np.array([n in self.features for n in FEATURE_NAMES])
            for k, n in enumerate(names):
                p = self.postures[n]
                T[k] = posture_features(model.joints(self.pose(n)), "right", up=(0, -1, 0))
                for d, fn in enumerate(FEATURE_NAMES):
                    S[k, d] = self.tolerance.get(fn, self.tolerance[FEATURE_KIND[fn]])
                    for pat, v in p.tolerance.items():
                        if fnmatch.fnmatchcase(fn, pat):
                            S[k, d] = v
                    W[k, d] = float(used[d] and not any(fnmatch.fnmatchcase(fn, pat)
                                                        for pat in p.ignore))
            self._cache["t"] = (names, T, S, W)
        return self._cache["t"]


def _data_file(name: str):
    return resources.files("handtrack.posture").joinpath("data").joinpath(f"{name}.yaml")


def load_vocabulary(vocabulary: str = "gestures", postures=None) -> Vocabulary:
    """A shipped vocabulary, optionally extended by a user's file.

    Parameters
    ----------
    vocabulary : str
        ``'gestures'`` or ``'lsf'``, or the path of a vocabulary file.
    postures : str or os.PathLike, optional
        A user's posture file: its postures are added to ``vocabulary`` (same
        names replace), its settings override; with ``extends: none`` it
        replaces the vocabulary altogether.

    Raises
    ------
    InputError
        An unknown vocabulary or a bad file (the message names the file and
        the field).
    """
    if vocabulary in VOCABULARIES:
        with resources.as_file(_data_file(vocabulary)) as p:
            voc = read_postures(p)
    elif Path(str(vocabulary)).suffix in (".yaml", ".yml") or Path(str(vocabulary)).exists():
        voc = read_postures(vocabulary)
    else:
        raise InputError(f"unknown vocabulary {vocabulary!r}: expected "
                         f"{' or '.join(VOCABULARIES)} or a YAML file", field="--vocabulary")
    if postures is not None:
        voc = read_postures(postures, base=voc)
    return voc


def _tol_value(v, path, fld):
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not v > 0:
        raise InputError(f"a tolerance must be a positive number, got {v!r}", path, fld)
    return float(v)


def _pose_angles(spec, path, fld, start: np.ndarray) -> np.ndarray:
    a = start.copy()
    if not isinstance(spec, dict):
        raise InputError("pose must be a mapping of joint angles (degrees)", path, fld)
    for key, v in spec.items():
        f = f"{fld}.{key}"
        if key in _GROUPS:
            if (not isinstance(v, list) or len(v) != 4
                    or not all(isinstance(x, (int, float)) and not isinstance(x, bool)
                               for x in v)):
                raise InputError(f"{key} must be a list of 4 angles (degrees): "
                                 + ", ".join(n.removeprefix(key + "_") for n in _GROUPS[key]),
                                 path, f)
            for n, x in zip(_GROUPS[key], v, strict=True):
                a[PARAM_INDEX[n]] = np.radians(float(x))
        elif key in PARAM_INDEX and PARAM_INDEX[key] >= 6:
            if isinstance(v, bool) or not isinstance(v, (int, float)):
                raise InputError(f"must be an angle in degrees, got {v!r}", path, f)
            a[PARAM_INDEX[key]] = np.radians(float(v))
        else:
            raise InputError("unknown joint angle: expected thumb, index, middle, ring, "
                             "little or a joint parameter name (index_pip_flex...)", path, f)
    return a


def _patterns(v, path, fld) -> tuple:
    if isinstance(v, str):
        v = [v]
    if not isinstance(v, list) or not all(isinstance(x, str) for x in v):
        raise InputError("must be a list of feature names", path, fld)
    for pat in v:
        if not any(fnmatch.fnmatchcase(n, pat) for n in FEATURE_NAMES):
            raise InputError(f"{pat!r} matches no feature (features: "
                             f"{', '.join(FEATURE_NAMES)})", path, fld)
    return tuple(v)


def _motion(spec, path, fld) -> Motion:
    if not isinstance(spec, dict):
        raise InputError("motion must be a mapping with tip, path, frames", path, fld)
    tip = spec.get("tip", "index_tip")
    if tip not in JOINT_INDEX:
        raise InputError(f"tip must be a joint name (index_tip...), got {tip!r}", path,
                         f"{fld}.tip")
    pts = spec.get("path")
    try:
        arr = np.asarray(pts, dtype=float)
    except (TypeError, ValueError):
        arr = np.zeros((0,))
    if arr.ndim != 2 or arr.shape[1] != 2 or len(arr) < 2 or not np.all(np.isfinite(arr)):
        raise InputError("path must be a list of at least 2 [x, y] points (palm lengths)",
                         path, f"{fld}.path")
    frames = spec.get("frames", 30)
    if isinstance(frames, bool) or not isinstance(frames, int) or frames < 4:
        raise InputError(f"frames must be an integer >= 4, got {frames!r}", path,
                         f"{fld}.frames")
    return Motion(tip, arr - arr[0], frames)


def read_postures(path, base: Vocabulary | None = None) -> Vocabulary:
    """Read a posture file (the format of the module docstring).

    Parameters
    ----------
    path : str or os.PathLike
    base : Vocabulary, optional
        The vocabulary the file extends (unless it says ``extends: none``).

    Raises
    ------
    InputError
        With the file, the field and what is wrong.
    """
    from handtrack.io._yaml import load_yaml

    path = Path(path)
    data = load_yaml(path, "posture")
    fmt = data.get("format", FORMAT)
    if fmt != FORMAT:
        raise InputError(f"unknown format {fmt!r}, expected {FORMAT}", path, "format")
    known = {"format", "vocabulary", "description", "source", "extends", "features",
             "tolerance", "recognition", "postures", "transitions", "motions"}
    for k in data:
        if k not in known:
            raise InputError(f"unknown field (expected one of {', '.join(sorted(known))})",
                             path, str(k))
    if data.get("extends") in ("none", False) or base is None:
        name = data.get("vocabulary", path.stem)
        voc = Vocabulary(name=str(name))
        voc.features = tuple(n for n in FEATURE_NAMES if n != "pointing")
    else:
        voc = Vocabulary(name=base.name, description=base.description, source=base.source,
                         postures=dict(base.postures), features=base.features,
                         tolerance=dict(base.tolerance), recognition=dict(base.recognition),
                         transitions=dict(base.transitions),
                         motions={k: dict(v) for k, v in base.motions.items()},
                         paths=list(base.paths))
    voc.paths.append(path)
    if "description" in data:
        voc.description = str(data["description"])
    if "source" in data:
        voc.source = str(data["source"]).strip()
    if "features" in data:
        f = data["features"]
        if f == "all":
            voc.features = FEATURE_NAMES
        else:
            voc.features = tuple(n for n in FEATURE_NAMES
                                 if any(fnmatch.fnmatchcase(n, p)
                                        for p in _patterns(f, path, "features")))
    if "tolerance" in data:
        t = data["tolerance"]
        if not isinstance(t, dict):
            raise InputError("must be a mapping of kind or feature to tolerance", path,
                             "tolerance")
        for k, v in t.items():
            if k not in _DEFAULT_TOL and k not in FEATURE_NAMES:
                raise InputError("unknown feature kind or feature (kinds: angle, ratio, "
                                 "orientation)", path, f"tolerance.{k}")
            voc.tolerance[k] = _tol_value(v, path, f"tolerance.{k}")
    if "recognition" in data:
        r = data["recognition"]
        if not isinstance(r, dict):
            raise InputError("must be a mapping", path, "recognition")
        for k, v in r.items():
            if k not in _DEFAULT_RECOGNITION:
                raise InputError(f"unknown setting (expected {', '.join(_DEFAULT_RECOGNITION)})",
                                 path, f"recognition.{k}")
            if isinstance(v, bool) or not isinstance(v, (int, float)) or v < 0:
                raise InputError(f"must be a number >= 0, got {v!r}", path, f"recognition.{k}")
            voc.recognition[k] = int(v) if k == "min_frames" else float(v)
        if voc.recognition["min_frames"] < 1:
            raise InputError("must be >= 1", path, "recognition.min_frames")
    posts = data.get("postures", {} if base is not None else None)
    if not isinstance(posts, dict) or (base is None and not posts):
        raise InputError("must be a mapping of posture names to postures", path, "postures")
    zero = np.zeros(len(PARAM_NAMES))
    for name, spec in posts.items():
        fld = f"postures.{name}"
        if not isinstance(name, str) or not name or name in ("unknown", "-") or "," in name:
            raise InputError("a posture name must be a non-empty word, not unknown or -",
                             path, fld)
        if not isinstance(spec, dict):
            raise InputError("must be a mapping (description, pose, ...)", path, fld)
        for k in spec:
            if k not in ("description", "pose", "orient", "tolerance", "ignore", "base",
                         "motion"):
                raise InputError("unknown field (expected description, pose, orient, "
                                 "tolerance, ignore, base, motion)", path, f"{fld}.{k}")
        start, orient, tol, ignore = zero, np.zeros(3), {}, ()
        if "base" in spec:
            b = spec["base"]
            if b not in voc.postures:
                raise InputError(f"no posture {b!r} defined before this one", path,
                                 f"{fld}.base")
            bp = voc.postures[b]
            start, orient, tol, ignore = bp.angles, bp.orient, dict(bp.tolerance), bp.ignore
        elif "pose" not in spec:
            raise InputError("missing (or give a base)", path, f"{fld}.pose")
        angles = _pose_angles(spec.get("pose", {}), path, f"{fld}.pose", start)
        if "orient" in spec:
            try:
                o = np.asarray(spec["orient"], dtype=float)
            except (TypeError, ValueError):
                o = np.zeros(0)
            if o.shape != (3,) or not np.all(np.isfinite(o)):
                raise InputError("must be a rotation vector [x, y, z] in degrees", path,
                                 f"{fld}.orient")
            orient = np.radians(o)
        if "tolerance" in spec:
            t = spec["tolerance"]
            if not isinstance(t, dict):
                raise InputError("must be a mapping of feature to tolerance", path,
                                 f"{fld}.tolerance")
            for k, v in t.items():
                _patterns([k], path, f"{fld}.tolerance")
                tol[k] = _tol_value(v, path, f"{fld}.tolerance.{k}")
        if "ignore" in spec:
            ignore = _patterns(spec["ignore"], path, f"{fld}.ignore")
        motion = _motion(spec["motion"], path, f"{fld}.motion") if "motion" in spec else None
        voc.postures[name] = Posture(name, str(spec.get("description", "")), angles, orient,
                                     tol, ignore, motion)
    if "transitions" in data:
        tr = data["transitions"]
        if not isinstance(tr, dict):
            raise InputError("must be a mapping of gesture to {from, to}", path, "transitions")
        for g, spec in tr.items():
            fld = f"transitions.{g}"
            if not isinstance(spec, dict) or "from" not in spec or "to" not in spec:
                raise InputError("must be a mapping with from and to (lists of postures)",
                                 path, fld)
            ends = []
            for side in ("from", "to"):
                v = spec[side]
                v = [v] if isinstance(v, str) else v
                if not isinstance(v, list) or not v:
                    raise InputError("must be a list of posture names", path, f"{fld}.{side}")
                for x in v:
                    if x != "*" and x not in voc.postures:
                        raise InputError(f"no posture {x!r}", path, f"{fld}.{side}")
                ends.append(tuple(v))
            voc.transitions[str(g)] = (ends[0], ends[1])
    if "motions" in data:
        m = data["motions"]
        if not isinstance(m, dict):
            raise InputError("must be a mapping", path, "motions")
        for k, v in m.items():
            if k not in DEFAULT_MOTIONS or not isinstance(v, dict):
                raise InputError(f"unknown motion settings (expected "
                                 f"{', '.join(DEFAULT_MOTIONS)})", path, f"motions.{k}")
            voc.motions.setdefault(k, dict(DEFAULT_MOTIONS[k]))
            for kk, vv in v.items():
                if kk not in DEFAULT_MOTIONS[k]:
                    raise InputError(f"unknown setting (expected "
                                     f"{', '.join(DEFAULT_MOTIONS[k])})", path,
                                     f"motions.{k}.{kk}")
                voc.motions[k][kk] = vv
    if not voc.static_names:
        raise InputError("defines no posture without motion", path, "postures")
    voc._cache = {}
    return voc
