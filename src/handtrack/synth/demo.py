"""The demo's synthetic sequence: made once, cached, with its learned skin colour.

:func:`demo_sequence` writes (or finds cached) the hand that ``handtrack demo``
films (:data:`DEMO_SEQUENCE`: three virtual colour cameras, raw Bayer images,
two side by side and one above) and learns the skin colour from two of its
segmented frames (report 2.3). The demo's run through the stages is
:func:`handtrack.pipeline.demo.run_demo`.
"""

from __future__ import annotations

import json
from pathlib import Path

#: What the demo films: changing any of these (or the demosaicing its skin colour is
#: learnt with, :data:`handtrack.stereo.sequence.RIG_SGBM_DEMOSAIC`) remakes the cached
#: sequence.
DEMO_SEQUENCE = {"motion": "count", "frames": 40, "seed": 7, "n_cameras": 3,
                 "image_size": [640, 480], "version": 2}


def _stamp() -> dict:
    """What a cached demo sequence must have been made with."""
    from handtrack.stereo.sequence import RIG_SGBM_DEMOSAIC

    return {**DEMO_SEQUENCE, "skin_demosaic": RIG_SGBM_DEMOSAIC}


def demo_sequence(seq_dir, progress: bool | None = None) -> tuple[Path, bool]:
    """The demo's synthetic sequence in ``seq_dir``, made unless an identical one is cached.

    Returns
    -------
    (Path, bool)
        The sequence folder, and whether it was cached.
    """
    from handtrack.synth.synthesize import synthesize

    seq_dir = Path(seq_dir)
    stamp = seq_dir / "demo.json"
    if stamp.exists() and (seq_dir / "sequence.yaml").exists():
        try:
            if json.loads(stamp.read_text()) == _stamp():
                return seq_dir, True
        except ValueError:
            pass
    d = DEMO_SEQUENCE
    synthesize(seq_dir, motion=d["motion"], frames=d["frames"], seed=d["seed"], images=True,
               clouds=False, n_cameras=d["n_cameras"], image_size=tuple(d["image_size"]),
               masks=True, progress=progress)
    _learn_skin(seq_dir)
    from handtrack.io.atomic import atomic_write_text

    atomic_write_text(stamp, json.dumps(_stamp()) + "\n")
    return seq_dir, False


def _learn_skin(seq_dir: Path, frames=(0, 20)) -> None:
    """Learn the skin ellipse from two segmented frames (report 2.3) into SEQ/skin.yaml.

    The raw frames are demosaiced as the rig's stereo does
    (:data:`handtrack.stereo.sequence.RIG_SGBM_DEMOSAIC`): the ellipse of the
    colours of another demosaicing (``anisotropic_hq``'s, 40 % narrower on the
    demo's hand) rejected the stereo's edge points, and the palm slid 15 mm
    in 6 of the demo's frames (3.9 mm mean against 3.2).
    """
    import cv2

    from handtrack.cloud.skin import learn_skin, write_skin
    from handtrack.imaging.bayer import demosaic
    from handtrack.io.sequence import read_sequence, write_sequence
    from handtrack.stereo.sequence import RIG_SGBM_DEMOSAIC

    seq = read_sequence(seq_dir)
    cam = next(iter(seq.cameras.values()))
    images, masks = [], []
    for f in frames:
        f = min(f, seq.frames - 1)
        raw = cv2.imread(str(seq.image_path(cam.name, f)), cv2.IMREAD_UNCHANGED)
        mask = cv2.imread(str(seq_dir / "masks" / cam.name / f"{f:06d}.png"),
                          cv2.IMREAD_UNCHANGED)
        images.append(demosaic(raw, cam.bayer, RIG_SGBM_DEMOSAIC) if cam.bayer else raw)
        masks.append(mask > 0)
    write_skin(learn_skin(images, masks), seq_dir / "skin.yaml")
    seq.skin = (seq_dir / "skin.yaml").resolve()
    write_sequence(seq, seq_dir)
