"""``handtrack reconstruct``: a sequence's images to a sequence of clouds.

The output folder is a sequence in the shared format holding clouds only
(``clouds/NNNNNN.ply``, coloured) and a ``sequence.yaml`` without cameras,
whose ``viewpoint`` is the first camera's centre and viewing direction; the
source's ``hand.yaml`` and ``ground_truth.csv`` are copied so the result can be
tracked and evaluated like any cloud sequence.
"""

from __future__ import annotations

import shutil
import time
from pathlib import Path

import numpy as np

from handtrack.cloud.ply import write_cloud
from handtrack.errors import InputError
from handtrack.io.sequence import Viewpoint, read_sequence, write_sequence
from handtrack.progress import Progress


def reconstruct_sequence(seq_path, out, method: str = "sgbm", depth_range_mm=(250.0, 1000.0),
                         colour_filter=None, progress: bool | None = None) -> dict:
    """Reconstruct every frame's cloud from the sequence's images.

    Parameters
    ----------
    seq_path : path
        A sequence with cameras and images.
    out : path
        Output sequence folder (created).
    method : {'sgbm', 'ncc'}
        Disparity backend.
    depth_range_mm : (float, float)
        Depths searched (mm).
    colour_filter : callable, optional
        Keeps the points whose colours it accepts.
    progress : bool, optional

    Returns
    -------
    dict
        ``frames``, ``frames_written``, ``median_points``, ``median_ms``.
    """
    from handtrack.stereo.sequence import SequenceReconstructor

    seq = read_sequence(seq_path)
    if not seq.has_images:
        raise InputError("has no images to reconstruct", seq.yaml_path, "cameras")
    out = Path(out)
    if out.resolve() == seq.path.resolve():
        raise InputError("the output folder must differ from the sequence", out)
    rec = SequenceReconstructor(seq, method=method, depth_range_mm=depth_range_mm,
                                colour_filter=colour_filter)
    cam0 = next(iter(seq.cameras.values()))
    counts, times = [], []
    with Progress(seq.frames, "reconstructing", enabled=progress) as prog:
        for f in range(seq.frames):
            t0 = time.perf_counter()
            P, C = rec.frame(f)
            times.append((time.perf_counter() - t0) * 1e3)
            if P is not None:
                write_cloud(out / "clouds" / f"{f:06d}.ply", P, C)
                counts.append(len(P))
            prog.advance()
    for name in ("hand.yaml", "ground_truth.csv"):
        if (seq.path / name).exists():
            shutil.copyfile(seq.path / name, out / name)
    write_sequence({"fps": seq.fps, "frames": seq.frames, "side": seq.side,
                    "viewpoint": Viewpoint(cam0.center, cam0.R[2]),
                    "extra": {"reconstructed_from": str(seq.path), "stereo_method": method}},
                   out)
    return {"frames": seq.frames, "frames_written": len(counts),
            "median_points": float(np.median(counts)) if counts else 0.0,
            "median_ms": float(np.median(times)) if times else 0.0}
