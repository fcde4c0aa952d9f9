"""The reconstruction stage: each frame's images -> one merged cloud (report 2.1).

:func:`with_clouds` is the one place where frames meet the stereo: frames of
images get their cloud from the rig's
:class:`~handtrack.stereo.sequence.SequenceReconstructor` (arrays in, cloud
out); frames that are clouds already pass through. :func:`reconstruct_sequence`
(``handtrack reconstruct``) writes a sequence's reconstructed clouds as a new
sequence of clouds.
"""

from __future__ import annotations

import shutil
import time

import numpy as np

from handtrack.errors import InputError
from handtrack.io.sequence import Viewpoint, write_sequence
from handtrack.progress import Progress, log_every
from handtrack.stereo.sequence import SequenceReconstructor

__all__ = ["stereo_reconstructor", "with_clouds", "reconstruct_sequence"]


def stereo_reconstructor(source, method: str = "sgbm",
                         depth_range_mm: tuple[float, float] = (250.0, 1000.0),
                         colour_filter=None, **options) -> SequenceReconstructor | None:
    """The stereo worker of a source of images (None for a source of clouds).

    Parameters
    ----------
    source
        A source with ``cameras`` and ``stereo_pairs``: one whose ``kind`` is
        ``'images'``, or without ``kind`` and with cameras.
    method : {'sgbm', 'ncc'}
        Disparity backend.
    depth_range_mm : (float, float)
        Depths searched (mm).
    colour_filter : callable, optional
        Keeps the points whose colours it accepts.
    **options
        Other arguments of :class:`~handtrack.stereo.sequence.SequenceReconstructor`.
    """
    kind = getattr(source, "kind", "images" if getattr(source, "cameras", None) else "clouds")
    if kind != "images":
        return None
    return SequenceReconstructor(source, method=method, depth_range_mm=depth_range_mm,
                                 colour_filter=colour_filter, **options)


def with_clouds(source, reconstructor: SequenceReconstructor | None = None):
    """The source's frames, each with its cloud.

    Parameters
    ----------
    source : iterable of Frame
    reconstructor : SequenceReconstructor, optional
        Makes the cloud of a frame of images (needed when the source gives
        images): anything with ``cloud(images) -> (points, colours)``.

    Yields
    ------
    Frame
        ``points`` and ``colours`` set (None for a dropped frame);
        ``timings['read']``: the source's time on the frame (ms),
        ``timings['reconstruct']``: the stereo's (ms; 0 for clouds), with its
        stages (``colour``, ``rectify``, ``disparity``, ``cloud``) for a
        :class:`SequenceReconstructor`, or another reconstructor's own
        ``timings`` (``reconstruct.<stage>``) when it keeps them.
    """
    it = iter(source)
    while True:
        t0 = time.perf_counter()
        try:
            fr = next(it)
        except StopIteration:
            return
        t1 = time.perf_counter()
        fr.timings["read"] = (t1 - t0) * 1e3
        if fr.points is None and fr.images:
            if reconstructor is None:
                raise ValueError("a frame of images needs a reconstructor")
            if isinstance(reconstructor, SequenceReconstructor):
                # its stages (colour, rectify, disparity, cloud), as the region path has them
                fr.points, fr.colours = reconstructor.cloud(fr.images, timings=fr.timings)
            else:
                fr.points, fr.colours = reconstructor.cloud(fr.images)
                for k, v in (getattr(reconstructor, "timings", None) or {}).items():
                    fr.timings[f"reconstruct.{k}"] = v
        fr.timings["reconstruct"] = (time.perf_counter() - t1) * 1e3
        yield fr


def reconstruct_sequence(seq_path, out, method: str = "sgbm", depth_range_mm=(250.0, 1000.0),
                         colour_filter=None, progress: bool | None = None) -> dict:
    """Reconstruct every frame's cloud from a sequence's images into a new sequence.

    The output folder is a sequence in the shared format holding clouds only
    (``clouds/NNNNNN.ply``, coloured) and a ``sequence.yaml`` without cameras,
    whose ``viewpoint`` is the first camera's centre and viewing direction;
    the source's ``hand.yaml`` and ``ground_truth.csv`` are copied so the
    result can be tracked and evaluated like any cloud sequence.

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
        ``frames``, ``frames_written``, ``median_points``, ``median_ms``
        (reading and reconstructing, per frame).
    """
    from handtrack.io.sequence import read_sequence
    from handtrack.pipeline.sinks import CloudWriter
    from handtrack.pipeline.sources import SequenceSource, stereo_views

    seq = read_sequence(seq_path)
    if not seq.has_images:
        raise InputError("has no images to reconstruct", seq.yaml_path, "cameras")
    from handtrack.pipeline.outputs import check_output_folder

    out = check_output_folder(out, seq.path)
    source = SequenceSource(seq, "images")
    rec = stereo_reconstructor(source, method, depth_range_mm, colour_filter)
    clouds = CloudWriter(out / "clouds")
    times = []
    with Progress(seq.frames, "reconstructing", enabled=progress,
                  log_every=log_every()) as prog:
        for fr in with_clouds(source, rec):
            times.append(fr.timings["read"] + fr.timings["reconstruct"])
            clouds.write(fr)
            prog.advance()
    out.mkdir(parents=True, exist_ok=True)
    for name in ("hand.yaml", "ground_truth.csv"):
        if (seq.path / name).exists():
            shutil.copyfile(seq.path / name, out / name)
    cam0 = next(iter(seq.cameras.values()))
    write_sequence({"fps": seq.fps, "frames": seq.frames, "side": seq.side,
                    "viewpoint": Viewpoint(cam0.center, cam0.R[2]),
                    "extra": {"reconstructed_from": str(seq.path), "stereo_method": method,
                              "stereo_views": stereo_views(seq.cameras, seq.stereo_pairs)
                              .tolist()}},
                   out)
    return {"frames": seq.frames, "frames_written": len(clouds.counts),
            "median_points": float(np.median(clouds.counts)) if clouds.counts else 0.0,
            "median_ms": float(np.median(times)) if times else 0.0}
