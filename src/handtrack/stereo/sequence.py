"""A sequence's images to clouds, frame by frame (report 2: the acquisition line).

Each stereo pair of the sequence (``stereo_pairs`` of ``sequence.yaml``) is
rectified once; each frame's raw images are reconstructed pair by pair
(:func:`handtrack.stereo.pipeline.pair_to_cloud`) and the pairs' clouds are
merged into one denser cloud (report 2.1, [11]).
"""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np

from handtrack.errors import InputError
from handtrack.stereo.pipeline import cached_rectify_pair, pair_to_cloud
from handtrack.stereo.triangulate import merge_clouds


def read_image(path: Path) -> np.ndarray | None:
    """An 8-bit PNG as stored (one channel for a raw mosaic, RGB otherwise).

    Returns None when the file is missing (a dropped frame).

    Raises
    ------
    InputError
        When the file exists but cannot be decoded.
    """
    path = Path(path)
    if not path.exists():
        return None
    img = cv2.imread(str(path), cv2.IMREAD_UNCHANGED)
    if img is None:
        raise InputError("not a readable image", path)
    if img.ndim == 3:
        img = cv2.cvtColor(img[..., :3], cv2.COLOR_BGR2RGB)
    if img.dtype != np.uint8:
        raise InputError(f"expected an 8-bit image, got {img.dtype}", path)
    return img


class SequenceReconstructor:
    """Clouds from a sequence's images, reusing each pair's rectification.

    Parameters
    ----------
    seq : handtrack.io.sequence.Sequence
    method : {'ncc', 'sgbm'}
        Disparity backend.
    depth_range_mm : (float, float)
        Depths searched (mm).
    colour_filter : callable, optional
        Keeps the points whose colours it accepts (a skin ellipse).
    merge_voxel_mm : float, optional
        Voxel size of the pairs' merge (None: concatenate).
    """

    def __init__(self, seq, method: str = "sgbm", depth_range_mm=(250.0, 1000.0),
                 colour_filter=None, merge_voxel_mm: float | None = None):
        self.seq = seq
        self.method = method
        self.depth_range_mm = depth_range_mm
        self.colour_filter = colour_filter
        self.merge_voxel_mm = merge_voxel_mm
        if not seq.cameras:
            raise InputError("the sequence has no cameras to reconstruct from",
                             seq.yaml_path, "cameras")
        self.pairs = [(seq.cameras[a], seq.cameras[b]) for a, b in seq.stereo_pairs]
        self.rect = [cached_rectify_pair(cl, cr) for cl, cr in self.pairs]

    def frame(self, frame: int):
        """The merged cloud of one frame.

        Returns
        -------
        points : ndarray, shape (N, 3) or None
            None when a frame's image is missing (a dropped frame).
        colours : ndarray of uint8, shape (N, 3) or None
        """
        clouds = []
        for (cl, cr), rp in zip(self.pairs, self.rect, strict=True):
            left = read_image(self.seq.image_path(cl.name, frame))
            right = read_image(self.seq.image_path(cr.name, frame))
            if left is None or right is None:
                continue
            clouds.append(pair_to_cloud(left, right, cl, cr, method=self.method,
                                        depth_range_mm=self.depth_range_mm,
                                        colour_filter=self.colour_filter, pair=rp))
        if not clouds:
            return None, None
        return merge_clouds(clouds, voxel_mm=self.merge_voxel_mm)
