"""Labelled synthetic sequences: scripted postures and gestures with their truth.

``handtrack synth --script gestures`` (or ``gestures:point,grab,wave``) and
``--script lsf:WORD`` write a sequence like :func:`handtrack.synth.synthesize.synthesize`
does, whose hand performs a script, and the true labels beside the ground truth:

``SEQ/labels.csv``
    ``frame,posture``: the posture held in each frame, or ``-`` for a frame
    in transition (moving from one posture to the next) or drawing a letter
    with movement. Only held frames are scored (``handtrack eval``).
``SEQ/gesture_truth.csv``
    ``start,end,gesture``: the dynamic gestures, first and last frame
    (inclusive): a transition's segment is the frames in which the hand moves
    from one held posture to the next; a wave's, swipe's or letter's, the
    frames of that movement.

The ``gestures`` script visits every posture of the ``gestures`` vocabulary,
in an order drawn from the seed, and performs the dynamic ones: ``grab``
(open -> fist) and ``release`` (fist -> open), ``pinch`` (``pinch_start``
into it, ``pinch_end`` out of it), ``wave`` (two cycles of the open hand
swinging sideways) and ``swipes`` (the open hand moved to the image's right,
swiped left, held, swiped right, moved back). ``lsf:WORD`` spells WORD with the
``lsf`` vocabulary's handshapes, a held letter after each transition; a letter
with movement (J, Z) draws its path; a doubled letter is signed twice with a
small sideways shift between (the LSF rule for two identical letters in a row).

Hold and transition lengths, a slow drift of the whole hand and a variation
of every joint angle of each held posture (5 degrees rms by default) are
drawn from the seed. The transitions are cosine-eased (zero velocity at each held
pose).

>>> script = make_script("lsf:ZOE", seed=1)                  # doctest: +SKIP
>>> script.poses.shape, script.labels[:3], script.segments[0]
((120, 26), ['lsf_z', ...], (14, 49, 'lsf_z'))
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from scipy.spatial.transform import Rotation

from handtrack.errors import InputError
from handtrack.model.hand import JOINT_INDEX
from handtrack.synth.motion import DEFAULT_WRIST, facing_rotation, open_pose

__all__ = ["Script", "make_script", "synthesize_script", "GESTURE_ITEMS", "write_labels",
           "write_gesture_truth", "touching_fingers"]

#: The items of the ``gestures`` script.
GESTURE_ITEMS = ("point", "victory", "three", "four", "thumbs_up", "ok", "pinch",
                 "grab", "wave", "swipes")


@dataclass
class Script:
    """A scripted performance.

    Attributes
    ----------
    poses : ndarray, shape (F, 26)
    labels : list of str, length F
        The held posture of each frame, ``-`` when not held.
    segments : list of (int, int, str)
        The dynamic gestures: first frame, last frame, name.
    """

    poses: np.ndarray
    labels: list = field(default_factory=list)
    segments: list = field(default_factory=list)


#: the fingers' (index, middle, ring, little) MCP abduction and flexion in the 20
#: joint angles (the 26 pose parameters less the 6 of the whole hand)
_ABD = np.array([5, 9, 13, 17])
_FLEX = np.array([4, 8, 12, 16])


def touching_fingers(angles, apart_deg: float = 6.0, flex_deg: float = 30.0) -> np.ndarray:
    """Which of the four fingers touch a neighbour in a pose, (4,) bool.

    Two neighbouring fingers touch when they bend alike (MCP flexions within
    ``flex_deg``) and lie side by side or crossed: the finger nearer the thumb
    less than ``apart_deg`` further toward the thumb than the other (as in a
    fist, B, U, H, or R's crossed fingers; not V's or W's spread ones, nor an
    extended finger beside folded ones).

    Parameters
    ----------
    angles : array_like, shape (26,)
        Pose parameters (radians).
    """
    a = np.degrees(np.asarray(angles, float)[6:])
    abd, flex = a[_ABD], a[_FLEX]
    pair = (np.abs(flex[:-1] - flex[1:]) <= flex_deg) & (abd[:-1] - abd[1:] < apart_deg)
    out = np.zeros(4, bool)
    out[:-1] |= pair
    out[1:] |= pair
    return out


class _Timeline:
    """Frames of (joint angles, translation offset, rotation delta) and labels."""

    def __init__(self, voc, rng, side, hold=(16, 24), variation_deg=0.0, abduction_deg=None):
        from handtrack.model.limits import default_limits
        from handtrack.model.skeleton import PARAM_NAMES

        self.voc, self.rng, self.side = voc, rng, side
        self.hold_range = (int(hold[0]), int(hold[1]))
        abd = variation_deg if abduction_deg is None else abduction_deg
        self.variation = np.radians([abd if n.endswith("_abd") and not n.startswith("thumb")
                                     else variation_deg for n in PARAM_NAMES[6:]])
        self.apart = np.radians(variation_deg)  # a finger touching no neighbour
        self.lo, self.hi = (x[6:] for x in default_limits())
        self.rows: list[np.ndarray] = []
        self.labels: list[str] = []
        self.segments: list[tuple[int, int, str]] = []
        self.current: str | None = None

    def state(self, name, dt=(0.0, 0.0, 0.0)) -> np.ndarray:
        """The posture's row; each joint angle varied by N(0, variation) (a signer
        never makes exactly the same handshape twice), within the limits."""
        p = self.voc.postures[name]
        a = p.angles[6:]
        if np.any(self.variation > 0):
            var = self.variation.copy()
            alone = ~touching_fingers(p.angles)
            var[_ABD[alone]] = self.apart
            a = np.clip(a + self.rng.normal(0.0, 1.0, a.shape) * var, self.lo, self.hi)
        return np.concatenate([a, np.asarray(dt, float), p.orient])

    @property
    def last(self) -> np.ndarray:
        return self.rows[-1]

    def hold(self, n=None, label=None):
        n = int(self.rng.integers(*self.hold_range)) if n is None else n
        for _ in range(n):
            self.rows.append(self.last.copy())
            self.labels.append(label or self.current)

    def move(self, target: np.ndarray, n=None, label="-") -> tuple[int, int]:
        """Ease from the last row to ``target`` over ``n`` frames; (first, last) frame."""
        turn = np.degrees(np.linalg.norm(target[23:26] - self.last[23:26]))
        lo = 12 + int(turn // 10)  # slower for large turns of the whole hand
        n = int(self.rng.integers(lo, lo + 4)) if n is None else n
        a = self.last
        first = len(self.rows)
        for k in range(1, n + 1):
            w = 0.5 - 0.5 * np.cos(np.pi * k / n)
            self.rows.append(a * (1 - w) + target * w)
            self.labels.append(label)
        return first - 1, len(self.rows) - 1

    def go(self, name, dt=(0.0, 0.0, 0.0)):
        """A transition to the posture ``name``; records the vocabulary's transition
        gestures (grab, pinch_start...) that it makes."""
        prev = self.current
        s, e = self.move(self.state(name, dt))
        if prev is not None and prev != name:
            for g, (src, dst) in self.voc.transitions.items():
                if (prev in src or "*" in src) and (name in dst or "*" in dst):
                    self.segments.append((s, e, g))
        self.current = name

    def offsets(self, d: np.ndarray, label, name=None):
        """Frames with the last row's posture and translation offsets ``d`` (n, 3) added."""
        base = self.last.copy()
        first = len(self.rows)
        for v in d:
            r = base.copy()
            r[20:23] = base[20:23] + v
            r[23:26] = base[23:26]
            self.rows.append(r)
            self.labels.append(label)
        if name:
            self.segments.append((first - 1, len(self.rows) - 1, name))


def _ease(n):
    return 0.5 - 0.5 * np.cos(np.pi * np.arange(1, n + 1) / n)


def _gesture_script(tl: _Timeline, items):
    def ensure_open():
        if tl.current != "open":
            tl.go("open")
            tl.hold()

    tl.current = "open"
    tl.hold()
    for it in items:
        if it == "grab":
            ensure_open()
            tl.go("fist")
            tl.hold()
            tl.go("open")
            tl.hold()
        elif it == "wave":
            ensure_open()
            period = int(tl.rng.integers(28, 34))
            n = 2 * period
            t = np.arange(1, n + 1)
            c = 0.5 - 0.5 * np.cos(2 * np.pi * t / period)
            base = tl.last.copy()
            first = len(tl.rows)
            amp, roll = tl.rng.uniform(25, 35), np.radians(tl.rng.uniform(15, 22))
            for k in range(n):
                r = base.copy()
                r[20] += amp * c[k]
                r[25] += roll * c[k]
                tl.rows.append(r)
                tl.labels.append("open")
            tl.segments.append((first - 1, len(tl.rows) - 1, "wave"))
            tl.hold()
        elif it == "swipes":
            ensure_open()
            dist = tl.rng.uniform(60, 70)
            slow = 44
            tl.offsets(np.outer(_ease(slow), [dist, 0, 0]), "open")
            tl.hold()
            fast = int(tl.rng.integers(12, 16))
            tl.offsets(np.outer(_ease(fast), [-2 * dist, 0, 0]), "open", "swipe_left")
            tl.hold()
            tl.offsets(np.outer(_ease(fast), [2 * dist, 0, 0]), "open", "swipe_right")
            tl.hold()
            tl.offsets(np.outer(_ease(slow), [-dist, 0, 0]), "open")
            tl.hold()
        elif it in tl.voc.postures:
            tl.go(it)
            tl.hold()
        else:
            raise InputError(f"unknown gestures script item {it!r} (items: "
                             f"{', '.join(GESTURE_ITEMS)})", field="--script")
    if tl.current != "open":
        tl.go("open")
        tl.hold()


#: In LSF scripts, how far below the wrist's usual height (mm) a held letter's
#: fingertips may reach; a letter pointing down is raised by the rest.
FRAMED_DROP_MM = 60.0
_TIPS = [JOINT_INDEX[f"{d}_tip"] for d in ("thumb", "index", "middle", "ring", "little")]


def _lsf_script(tl: _Timeline, word: str):
    from handtrack.io.hand_file import default_hand
    from handtrack.model.hand_model import HandModel
    from handtrack.posture.dynamic import letter_path_world
    from handtrack.posture.features import palm_length

    model = HandModel.full(default_hand())
    L = palm_length(model.joints(tl.voc.pose("lsf_a")))
    tl.current = None
    tl.rows.append(np.concatenate([open_pose()[6:], np.zeros(6)]))  # the tracker's start
    tl.labels.append("-")
    tl.hold(n=8, label="-")
    prev = None
    for ch in word:
        name = f"lsf_{ch.lower()}"
        if name not in tl.voc.postures:
            raise InputError(f"no LSF letter {ch!r} (letters a-z)", field="--script")
        p = tl.voc.postures[name]
        dt = (0.0, 0.0, 0.0)
        if name == prev:  # a doubled letter: a small sideways shift between the two
            dt = tuple(tl.last[20:23] + np.array([-35.0 if tl.side == "right" else 35.0, 0, 0]))
        else:
            # a letter pointing down (M, N, P, Q) is signed higher, as a signer keeps the
            # hand in the camera's view: no fingertip more than FRAMED_DROP_MM below the
            # wrist's usual height (from the wrist low in the view, fingers pointing down
            # left the depth sensor's image)
            J = model.joints(tl.voc.pose(name, wrist=(0.0, 0.0, 0.0), side="right"))
            drop = float(J[_TIPS, 1].max() - J[JOINT_INDEX["wrist"], 1])  # world y: down
            if drop > FRAMED_DROP_MM:
                dt = (0.0, -(drop - FRAMED_DROP_MM), 0.0)
        tl.go(name, dt)
        if p.motion is None:
            tl.hold(label=name)
        else:
            path = letter_path_world(p.motion, np.zeros(3), L, tl.side)
            seg = np.linalg.norm(np.diff(path, axis=0), axis=1)
            s = np.r_[0.0, np.cumsum(seg)]
            u = _ease(p.motion.frames) * s[-1]
            d = np.column_stack([np.interp(u, s, path[:, k]) for k in range(3)])
            tl.offsets(d, "-", name)
            tl.hold(n=int(tl.rng.integers(3, 6)), label="-")
        prev = name
    tl.go("lsf_b")
    tl.labels[-1] = "-"


def make_script(script: str, seed: int = 0, side: str = "right", vocabulary=None,
                wrist=DEFAULT_WRIST, hold=(16, 24), variation_deg: float = 5.0,
                abduction_deg: float | None = None) -> Script:
    """The poses, labels and gesture segments of a script.

    Parameters
    ----------
    script : str
        ``'gestures'`` (every item of :data:`GESTURE_ITEMS`, in an order drawn
        from ``seed``), ``'gestures:ITEM,ITEM,...'`` (those items in that order)
        or ``'lsf:WORD'``.
    seed : int
    side : {'right', 'left'}
    vocabulary : Vocabulary, optional
        Default: the shipped ``gestures`` or ``lsf``.
    wrist : (3,)
        Where the wrist is at rest (world mm).
    hold : (int, int)
        Range of the frames a posture is held (drawn per hold, upper bound
        excluded).
    variation_deg : float
        Standard deviation (degrees) of a random change of every joint angle
        of each held posture (0: exactly the vocabulary's pose).
    abduction_deg : float, optional
        The same for the abduction of the fingers that touch a neighbour
        (:func:`touching_fingers`; default ``variation_deg``): fingers held
        together or crossed press on each other, and vary less; the others'
        abductions vary by ``variation_deg``.

    Raises
    ------
    InputError
        An unknown script, item or letter.
    """
    from handtrack.posture.library import load_vocabulary

    rng = np.random.default_rng(seed)
    kind, _, arg = script.partition(":")
    if kind == "gestures":
        voc = vocabulary or load_vocabulary("gestures")
        if arg:
            items = [s.strip() for s in arg.split(",") if s.strip()]
        else:
            items = list(GESTURE_ITEMS)
            rng.shuffle(items)
        tl = _Timeline(voc, rng, side, hold, variation_deg, abduction_deg)
        tl.rows.append(tl.state("open"))
        tl.labels.append("open")
        _gesture_script(tl, items)
    elif kind == "lsf":
        if not arg or not arg.isalpha() or not arg.isascii():
            raise InputError(f"lsf:WORD needs a word of letters a-z, got {script!r}",
                             field="--script")
        voc = vocabulary or load_vocabulary("lsf")
        tl = _Timeline(voc, rng, side, hold, variation_deg, abduction_deg)
        _lsf_script(tl, arg)
    else:
        raise InputError(f"unknown script {script!r}: expected gestures, gestures:ITEMS or "
                         "lsf:WORD", field="--script")
    rows = np.array(tl.rows)
    F = len(rows)
    # a slow drift of the whole hand (mm, radians), zero at frame 0
    t = np.arange(F, dtype=float)
    drift_t = np.zeros((F, 3))
    drift_r = np.zeros((F, 3))
    for k in range(3):
        for out, amp in ((drift_t, 6.0), (drift_r, np.radians(3.0))):
            w = 2 * np.pi * rng.uniform(0.2, 0.5) / 30.0
            ph = rng.uniform(0, 2 * np.pi)
            out[:, k] = amp * (np.sin(w * t + ph) - np.sin(ph))
    poses = np.zeros((F, 26))
    poses[:, 6:] = rows[:, :20]
    poses[:, 0:3] = np.asarray(wrist, float) + rows[:, 20:23] + drift_t
    rot = Rotation.from_rotvec(rows[:, 23:26] + drift_r) * \
        Rotation.from_matrix(facing_rotation(side))
    poses[:, 3:6] = rot.as_rotvec()
    return Script(poses, list(tl.labels), list(tl.segments))


def write_labels(path, labels) -> Path:
    """Write ``labels.csv`` (frame, posture; ``-`` for frames not held)."""
    from handtrack.io.poses import write_table_csv

    return write_table_csv(path, ["frame", "posture"], [[f, lab] for f, lab in
                                                        enumerate(labels)])


def write_gesture_truth(path, segments) -> Path:
    """Write ``gesture_truth.csv`` (start, end, gesture)."""
    from handtrack.io.poses import write_table_csv

    return write_table_csv(path, ["start", "end", "gesture"], [list(s) for s in segments])


def synthesize_script(out, script: str, seed: int = 0, images: bool = True,
                      clouds: bool = False, hand=None, n_cameras: int = 2,
                      image_size=(640, 480), masks: bool = True, cloud_size=(320, 240),
                      progress: bool | None = None, hold=(16, 24),
                      variation_deg: float = 5.0, abduction_deg: float | None = None) -> Path:
    """Write a labelled synthetic sequence (the files of
    :func:`handtrack.synth.synthesize.synthesize`, plus labels.csv and
    gesture_truth.csv).

    Parameters are those of :func:`~handtrack.synth.synthesize.synthesize`,
    with ``script``, ``hold``, ``variation_deg`` and ``abduction_deg`` (see
    :func:`make_script`) in place of the motion.
    """
    import cv2

    from handtrack.cloud.ply import write_cloud
    from handtrack.imaging.bayer import mosaic
    from handtrack.io.atomic import atomic_write_bytes
    from handtrack.io.hand_file import write_hand
    from handtrack.io.joints import write_joints
    from handtrack.io.sequence import Viewpoint, write_sequence
    from handtrack.progress import Progress
    from handtrack.synth.synthesize import FPS, Synthesizer

    out = Path(out)
    if out.exists() and not out.is_dir():
        raise InputError("exists and is not a folder", out)
    synth = Synthesizer("open_close", 1, seed, images=images, clouds=clouds, hand=hand,
                        n_cameras=n_cameras, image_size=image_size, cloud_size=cloud_size)
    sc = make_script(script, seed=seed, side=synth.hand.side, hold=hold,
                     variation_deg=variation_deg, abduction_deg=abduction_deg)
    synth.poses, synth.frames = sc.poses, len(sc.poses)
    out.mkdir(parents=True, exist_ok=True)
    fields = {"fps": FPS, "frames": synth.frames, "side": synth.hand.side,
              "cameras": synth.cameras,
              "extra": {"synthetic": {"generator": "handtrack synth", "script": script,
                                      "seed": int(seed)}}}
    if synth.sensor is not None:
        from handtrack.io.depth_images import depth_camera_dict
        from handtrack.synth.synthesize import sensor_depth_camera

        fields["viewpoint"] = Viewpoint(synth.sensor.position, synth.sensor.direction)
        # the sensor that made the clouds (the tracker counts the model inside its image)
        fields["extra"]["depth_camera"] = depth_camera_dict(sensor_depth_camera(synth.sensor))
    write_hand(synth.hand, out / "hand.yaml")
    bayer = {c.name: c.bayer for c in synth.cameras}

    def png(path, img):
        ok, buf = cv2.imencode(".png", img, [cv2.IMWRITE_PNG_COMPRESSION, 1])
        atomic_write_bytes(path, buf.tobytes())

    truth = np.empty((synth.frames, 21, 3))
    with Progress(synth.frames, f"synth {script}", enabled=progress) as bar:
        for fr in synth:
            truth[fr.index] = fr.joints
            name = f"{fr.index:06d}.png"
            for cam, rgb in fr.images.items():
                png(out / cam / name, mosaic(rgb, bayer[cam]))
                if masks:
                    png(out / "masks" / cam / name, fr.masks[cam].astype(np.uint8) * 255)
            if fr.cloud is not None:
                write_cloud(out / "clouds" / f"{fr.index:06d}.ply", *fr.cloud)
            bar.advance()
    write_joints(out / "ground_truth.csv", np.arange(synth.frames), truth)
    write_labels(out / "labels.csv", sc.labels)
    write_gesture_truth(out / "gesture_truth.csv", sc.segments)
    write_sequence(fields, out)
    return out
