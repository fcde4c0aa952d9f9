"""Small tracker outputs and sequences for the render tests (written to tmp_path).

Nothing here depends on the tracker: poses are made up, the "tracked" joints
are the model's joints of those poses, the true joints those of slightly
different poses, the clouds points on the true model's ellipsoids, and the
camera images the true ellipsoids ray-cast in skin colour, as a Bayer mosaic.
"""

from __future__ import annotations

import json

import numpy as np

from handtrack.camera.camera import Camera
from handtrack.cloud.ply import write_cloud
from handtrack.io.hand_file import default_hand, write_hand
from handtrack.io.joints import write_joints
from handtrack.io.poses import write_table_csv
from handtrack.io.sequence import Sequence, write_sequence
from handtrack.model.hand_model import HandModel
from handtrack.model.skeleton import PARAM_INDEX, PARAM_NAMES

STATS = ("energy", "iterations", "time_ms", "confidence")


def camera(size=(160, 120), f=None, dist=(0.0, 0.0, 0.0, 0.0, 0.0), bayer="RGGB",
           R=None, T=(0.0, 0.0, 0.0), name="cam0") -> Camera:
    w, h = size
    R = np.eye(3) if R is None else R
    f = 0.95 * w if f is None else f
    return Camera(K=[[f, 0, (w - 1) / 2], [0, f, (h - 1) / 2], [0, 0, 1]], dist=list(dist),
                  R=R, T=list(T), image_size=size, bayer=bayer, name=name)


def hand_pose(model, k: int = 0, depth: float = 400.0) -> np.ndarray:
    """A pose facing the camera at the origin (palm toward -z), fingers bent a little."""
    a = model.zero_pose(translation=(-95.0, 0.0, depth), rotvec=(0.0, 0.0, 0.05 * k))
    a[PARAM_INDEX["index_mcp_flex"]] = 0.3 + 0.1 * k
    a[PARAM_INDEX["index_pip_flex"]] = 0.5
    a[PARAM_INDEX["middle_pip_flex"]] = 0.3 * k
    a[PARAM_INDEX["thumb_cmc_abd"]] = 0.2
    a[PARAM_INDEX["little_mcp_abd"]] = -0.15
    return a


def ray_ellipsoids(origins, dirs, centers, axes, half):
    """Nearest hit of rays on a set of ellipsoids (analytic), inf when missed.

    Solves |diag(1/h) A^T (o + t d - c)|^2 = 1 for each ellipsoid.
    """
    o = np.asarray(origins, float)
    d = np.asarray(dirs, float)
    best = np.full(len(d), np.inf)
    for c, A, h in zip(centers, axes, half, strict=True):
        lo = ((o - c) @ A) / h
        ld = (d @ A) / h
        qa = np.einsum("ij,ij->i", ld, ld)
        qb = 2 * np.einsum("ij,ij->i", lo, ld)
        qc = np.einsum("ij,ij->i", lo, lo) - 1
        disc = qb * qb - 4 * qa * qc
        hit = disc >= 0
        t = np.full(len(d), np.inf)
        s = np.sqrt(np.where(hit, disc, 0))
        t1 = (-qb - s) / (2 * qa)
        t2 = (-qb + s) / (2 * qa)
        tt = np.where(t1 > 0, t1, t2)
        ok = hit & (tt > 0)
        t[ok] = tt[ok]
        best = np.minimum(best, t)
    return best


def pixel_rays(cam: Camera):
    """Camera-centre origins and unit world directions of every pixel (OpenCV undistortion)."""
    import cv2

    w, h = cam.image_size
    u, v = np.meshgrid(np.arange(w, dtype=float), np.arange(h, dtype=float))
    uv = np.stack([u.ravel(), v.ravel()], axis=1)
    xy = cv2.undistortPoints(uv.reshape(-1, 1, 2), cam.K, cam.dist,
                             criteria=(cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 50, 1e-12)
                             ).reshape(-1, 2)
    d = np.concatenate([xy, np.ones((len(xy), 1))], axis=1) @ cam.R  # camera -> world
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    o = np.broadcast_to(-cam.R.T @ cam.T, d.shape)
    return o, d


def true_mask(model, a, cam: Camera) -> np.ndarray:
    """Pixels whose ray hits one of the model's ellipsoids (ray-cast), bool (h, w)."""
    w, h = cam.image_size
    o, d = pixel_rays(cam)
    C, A, H = model.ellipsoids(a)
    return np.isfinite(ray_ellipsoids(o, d, C, A, H)).reshape(h, w)


def mosaic(rgb, pattern="RGGB"):
    """The raw Bayer mosaic of an RGB image (pattern = colours of the top-left 2x2)."""
    out = np.zeros(rgb.shape[:2], np.uint8)
    ch = {"R": 0, "G": 1, "B": 2}
    for k, (dy, dx) in enumerate([(0, 0), (0, 1), (1, 0), (1, 1)]):
        out[dy::2, dx::2] = rgb[dy::2, dx::2, ch[pattern[k]]]
    return out


def make_output(root, frames: int = 3, side: str = "right", unfitted=(1,), size=(160, 120),
                images: bool = True, clouds: bool = True, truth: bool = True):
    """A sequence SEQ/ and a tracker output OUT/ under ``root``.

    Returns
    -------
    dict
        ``seq``, ``out`` (paths), ``model``, ``params`` (F, 26) with NaN rows for
        the unfitted frames, ``truth`` (F, 21, 3), ``cam``.
    """
    import cv2

    seq_dir, out = root / "SEQ", root / "OUT"
    hand = default_hand(side)
    model = HandModel.full(hand)
    cam = camera(size)
    true_params = np.array([hand_pose(model, k) for k in range(frames)])
    params = true_params.copy()
    params[:, PARAM_INDEX["tx"]] += 3.0          # the "tracker" is 3 mm off in x
    params[:, PARAM_INDEX["middle_pip_flex"]] += 0.05
    for k in unfitted:
        params[k] = np.nan
    write_sequence(Sequence(path=seq_dir, fps=25.0, frames=frames, side=side,
                            cameras={"cam0": cam} if images else {}), seq_dir)
    truths = np.array([model.joints(a) for a in true_params])
    if truth:
        write_joints(seq_dir / "ground_truth.csv", np.arange(frames), truths)
    rng = np.random.default_rng(0)
    for k, a in enumerate(true_params):
        if clouds:
            from handtrack.render.ellipsoids import ellipsoid_mesh

            v, _, _, _ = ellipsoid_mesh(model, a, subdivisions=2)
            keep = model.distance(v, a) > -0.5  # the outer surface only
            pts = v[keep] + rng.normal(0, 0.5, (int(keep.sum()), 3))
            write_cloud(seq_dir / "clouds" / f"{k:06d}.ply", pts)
        if images:
            m = true_mask(model, a, cam)
            rgb = np.full(m.shape + (3,), (40, 60, 90), np.uint8)
            rgb[m] = (210, 160, 130)
            (seq_dir / "cam0").mkdir(parents=True, exist_ok=True)
            cv2.imwrite(str(seq_dir / "cam0" / f"{k:06d}.png"), mosaic(rgb))
    joints = np.array([model.joints(a) if np.all(np.isfinite(a)) else np.full((21, 3), np.nan)
                       for a in params])
    fitted = np.all(np.isfinite(params), axis=1)
    conf = np.where(fitted, 0.9, np.nan)[:, None].repeat(21, axis=1)
    write_joints(out / "joints.csv", np.arange(frames), joints, extra={"confidence": conf})
    rows = []
    for k, a in enumerate(params):
        ok = fitted[k]
        rows.append([k, "26", *(a if ok else [None] * 26), 12.5 + k if ok else None,
                     7 if ok else 0, 31.0, 0.9 if ok else 0.0])
    write_table_csv(out / "poses.csv", ["frame", "model", *PARAM_NAMES, *STATS], rows)
    write_hand(hand, out / "hand.yaml")
    (out / "summary.json").write_text(json.dumps({"sequence": str(seq_dir),
                                                  "frames": frames}) + "\n")
    return {"seq": seq_dir, "out": out, "model": model, "params": params,
            "true_params": true_params, "truth": truths, "cam": cam, "joints": joints}
