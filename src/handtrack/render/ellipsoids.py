"""The fast display of the report (5.1): draw the model's ellipsoids directly.

Two views of the same ellipsoids, both cheap:

* 3D meshes: a unit icosphere scaled by the half axes and turned by the axes
  of each ellipsoid (:func:`ellipsoid_mesh`).
* 2D drawings: each ellipsoid projected into a camera image as a filled
  silhouette and an outline, plus the skeleton (:func:`draw_model`), and the
  same in an orthographic view (:class:`OrthoView`, :func:`render_ortho`).

Projection of an ellipsoid into a camera (the exact silhouette)
----------------------------------------------------------------
An ellipsoid with centre ``c``, unit axis directions ``A`` (columns) and half
lengths ``h`` is the quadric whose dual is ``Q* = H diag(h^2, -1) H^T`` with
``H = [[A, c], [0, 1]]``. Through the pinhole ``P = [R | T]`` (normalised image
coordinates, before distortion and K) its outline is the conic whose dual is
``C* = P Q* P^T``. Scaled so that ``C*[2, 2] = -1`` it reads
``[[M - m m^T, -m], [-m^T, -1]]``: the ellipse ``(x - m)^T M^-1 (x - m) = 1``
(``C*[2, 2] < 0`` exactly when the ellipsoid lies wholly in front of the
camera; an ellipsoid reaching behind it is not drawn). The outline is
sampled as a polygon in normalised coordinates, and each vertex then goes
through the lens distortion and K. Distortion is a one-to-one map of the
image plane, so this is the exact distorted silhouette up to the polygon's
sampling (48 vertices: under 0.1 px for a hand-sized ellipse), not an
approximation of it.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from handtrack.model.hand import JOINT_INDEX, JOINT_NAMES

__all__ = [
    "SKELETON_EDGES", "JOINT_COLORS", "ellipsoid_colors",
    "icosphere", "ellipsoid_mesh", "projected_ellipses", "ellipse_polygons",
    "ellipsoid_outlines", "silhouette_mask", "draw_model", "draw_skeleton",
    "OrthoView", "ortho_view", "render_ortho",
]


def _joint_parent(name: str) -> str | None:
    if name == "wrist":
        return None
    finger, j = name.split("_")
    chain = ("cmc", "mcp", "ip", "tip") if finger == "thumb" else ("mcp", "pip", "dip", "tip")
    k = chain.index(j)
    return "wrist" if k == 0 else f"{finger}_{chain[k - 1]}"


#: The bones of the skeleton as (parent, child) joint indices (JOINT_NAMES order).
SKELETON_EDGES: tuple[tuple[int, int], ...] = tuple(
    (JOINT_INDEX[_joint_parent(n)], JOINT_INDEX[n]) for n in JOINT_NAMES if n != "wrist")

_FINGER_RGB = {
    "palm": (170, 170, 170), "thumb": (230, 90, 60), "index": (240, 200, 40),
    "middle": (80, 200, 80), "ring": (60, 160, 240), "little": (190, 90, 220),
}


def _part(name: str) -> str:
    return name.split("_")[0] if name != "wrist" else "palm"


#: RGB colour of each joint (by finger).
JOINT_COLORS: tuple[tuple[int, int, int], ...] = tuple(_FINGER_RGB[_part(n)] for n in JOINT_NAMES)


def ellipsoid_colors(model) -> list[tuple[int, int, int]]:
    """RGB colour of each of the model's ellipsoids (by the finger of its bone)."""
    names = model.arch.bone_names
    out = []
    for b in model.arch.ell_bone:
        n = names[int(b)]
        key = n.split("_")[0]
        out.append(_FINGER_RGB.get(key, _FINGER_RGB["palm"]))
    return out


# --- 3D meshes -------------------------------------------------------------------------

def icosphere(subdivisions: int = 1) -> tuple[np.ndarray, np.ndarray]:
    """A unit sphere of triangles: the icosahedron subdivided ``subdivisions`` times.

    Returns
    -------
    verts : ndarray, shape (V, 3)
        Unit vectors (V = 10 * 4**s + 2: 12, 42, 162, 642).
    faces : ndarray of int, shape (F, 3)
        Counter-clockwise seen from outside (F = 20 * 4**s).
    """
    t = (1.0 + 5 ** 0.5) / 2.0
    v = [(-1, t, 0), (1, t, 0), (-1, -t, 0), (1, -t, 0), (0, -1, t), (0, 1, t),
         (0, -1, -t), (0, 1, -t), (t, 0, -1), (t, 0, 1), (-t, 0, -1), (-t, 0, 1)]
    f = [(0, 11, 5), (0, 5, 1), (0, 1, 7), (0, 7, 10), (0, 10, 11), (1, 5, 9), (5, 11, 4),
         (11, 10, 2), (10, 7, 6), (7, 1, 8), (3, 9, 4), (3, 4, 2), (3, 2, 6), (3, 6, 8),
         (3, 8, 9), (4, 9, 5), (2, 4, 11), (6, 2, 10), (8, 6, 7), (9, 8, 1)]
    verts = [np.array(p, float) / np.linalg.norm(p) for p in v]
    faces = f
    for _ in range(int(subdivisions)):
        cache: dict[tuple[int, int], int] = {}

        def mid(i, j, cache=cache):
            key = (i, j) if i < j else (j, i)
            if key not in cache:
                p = verts[i] + verts[j]
                verts.append(p / np.linalg.norm(p))
                cache[key] = len(verts) - 1
            return cache[key]

        new = []
        for a, b, c in faces:
            ab, bc, ca = mid(a, b), mid(b, c), mid(c, a)
            new += [(a, ab, ca), (b, bc, ab), (c, ca, bc), (ab, bc, ca)]
        faces = new
    return np.array(verts), np.array(faces, dtype=np.int64)


def ellipsoid_mesh(model, params, subdivisions: int = 1, sphere=None):
    """Triangle meshes of the model's ellipsoids at a pose (one mesh, all parts).

    Parameters
    ----------
    model : HandModel
    params : array_like, shape (P,) or PoseState
    subdivisions : int
        Icosphere level (1: 42 vertices per ellipsoid, 2: 162).
    sphere : (verts, faces), optional
        A precomputed :func:`icosphere`, to save its construction per frame.

    Returns
    -------
    verts : ndarray, shape (E * V, 3)
        World positions (mm).
    faces : ndarray of int, shape (E * F, 3)
        Outward-wound triangles.
    normals : ndarray, shape (E * V, 3)
        Unit outward normals of the ellipsoids.
    part : ndarray of int, shape (E * V,)
        The ellipsoid of each vertex.
    """
    sv, sf = icosphere(subdivisions) if sphere is None else sphere
    C, A, H = model.ellipsoids(params)
    E, V = len(C), len(sv)
    # X = c + A diag(h) u ; normal ~ A diag(1/h) u
    verts = C[:, None, :] + np.einsum("eij,ej,vj->evi", A, H, sv)
    nrm = np.einsum("eij,ej,vj->evi", A, 1.0 / H, sv)
    nrm /= np.linalg.norm(nrm, axis=2, keepdims=True)
    faces = (sf[None, :, :] + (np.arange(E) * V)[:, None, None]).reshape(-1, 3)
    part = np.repeat(np.arange(E), V)
    return verts.reshape(-1, 3), faces, nrm.reshape(-1, 3), part


# --- projection into a camera ----------------------------------------------------------

def projected_ellipses(centers, axes, half, R, T):
    """Outlines of ellipsoids through a pinhole, in normalised image coordinates.

    Parameters
    ----------
    centers : ndarray, shape (E, 3)
    axes : ndarray, shape (E, 3, 3)
        Unit half-axis directions as columns.
    half : ndarray, shape (E, 3)
        Half axis lengths (mm).
    R, T : ndarray, shape (3, 3), (3,)
        World -> camera, ``X_cam = R X + T``.

    Returns
    -------
    m : ndarray, shape (E, 2)
        Centre of each outline ellipse ``(x - m)^T M^-1 (x - m) = 1`` (not the
        image of the ellipsoid's centre).
    M : ndarray, shape (E, 2, 2)
        Its shape matrix (symmetric positive definite where ``ok``).
    ok : ndarray of bool, shape (E,)
        False for an ellipsoid not wholly in front of the camera.
    """
    C = np.asarray(centers, float)
    A = np.asarray(axes, float)
    h = np.asarray(half, float)
    E = len(C)
    P = np.concatenate([np.asarray(R, float), np.asarray(T, float).reshape(3, 1)], axis=1)
    # Q* = H diag(h^2, -1) H^T ;  P H = [R A, R c + T]
    PA = np.einsum("ij,ejk->eik", P[:, :3], A)            # (E, 3, 3)
    pc = C @ P[:, :3].T + P[:, 3]                         # (E, 3)
    Cs = np.einsum("eik,ek,ejk->eij", PA, h ** 2, PA) - pc[:, :, None] * pc[:, None, :]
    w = Cs[:, 2, 2]
    # w < 0: the ellipsoid does not cross the camera's plane z = 0; then it is in
    # front when its centre is (one behind gives the same conic, point-reflected)
    ok = (w < 0) & (pc[:, 2] > 0)
    scale = np.where(ok, -1.0 / np.where(ok, w, -1.0), 0.0)
    Cs = Cs * scale[:, None, None]
    m = -Cs[:, :2, 2]
    M = Cs[:, :2, :2] + m[:, :, None] * m[:, None, :]
    det = M[:, 0, 0] * M[:, 1, 1] - M[:, 0, 1] * M[:, 1, 0]
    ok &= (M[:, 0, 0] > 0) & (det > 0)
    if E:
        m[~ok] = 0.0
        M[~ok] = np.eye(2)
    return m, M, ok


def ellipse_polygons(m, M, n: int = 48) -> np.ndarray:
    """Points on ellipses ``(x - m)^T M^-1 (x - m) = 1``, shape (E, n, 2).

    The polygon's vertices lie on the ellipse; it is counter-clockwise in
    (x, y) (clockwise on screen, v down).
    """
    m = np.asarray(m, float).reshape(-1, 2)
    M = np.asarray(M, float).reshape(-1, 2, 2)
    # L L^T = M by the symmetric square root (stable for thin ellipses)
    lam, vec = np.linalg.eigh(M)
    L = vec * np.sqrt(np.maximum(lam, 0.0))[:, None, :]
    th = np.linspace(0.0, 2.0 * np.pi, n, endpoint=False)
    u = np.stack([np.cos(th), np.sin(th)], axis=1)        # (n, 2)
    return m[:, None, :] + np.einsum("eij,nj->eni", L, u)


def _to_pixels(xy, cam) -> np.ndarray:
    """Normalised undistorted coordinates (..., 2) -> pixels through distortion and K."""
    from handtrack.camera.projection import distort

    shp = xy.shape
    xd = distort(xy.reshape(-1, 2), cam.dist)
    K = cam.K
    u = K[0, 0] * xd[:, 0] + K[0, 1] * xd[:, 1] + K[0, 2]
    v = K[1, 1] * xd[:, 1] + K[1, 2]
    return np.stack([u, v], axis=1).reshape(shp)


def ellipsoid_outlines(model, params, cam, n: int = 48):
    """The projected outline of every ellipsoid in a camera image.

    Parameters
    ----------
    model : HandModel
    params : array_like, shape (P,) or PoseState
    cam : Camera
        With K, dist, R, T.
    n : int
        Vertices per outline.

    Returns
    -------
    polys : ndarray, shape (E, n, 2)
        Outline polygons in pixels (u, v) (garbage where not ``ok``).
    depth : ndarray, shape (E,)
        Depth of each centre in the camera (mm), for drawing far to near.
    ok : ndarray of bool, shape (E,)
        The ellipsoid lies wholly in front of the camera.
    """
    C, A, H = model.ellipsoids(params)
    m, M, ok = projected_ellipses(C, A, H, cam.R, cam.T)
    polys = _to_pixels(ellipse_polygons(m, M, n), cam)
    depth = C @ cam.R[2] + cam.T[2]
    ok &= np.all(np.isfinite(polys), axis=(1, 2))
    return polys, depth, ok


_SHIFT = 4
_ONE = 1 << _SHIFT
_LIM = 1 << 14  # keep the fixed-point pixels inside int32 after the shift


def _fixed(poly) -> np.ndarray:
    return np.round(np.clip(poly, -_LIM, _LIM) * _ONE).astype(np.int32)


def silhouette_mask(model, params, cam, n: int = 48, supersample: int = 4) -> np.ndarray:
    """Pixels covered by the projected ellipsoids, bool (h, w).

    The image size is ``cam.image_size``. The union of the exact silhouettes
    of the ellipsoids (see the module's notes), not of the metaball surface,
    which is a little fatter where ellipsoids blend. A pixel is in when more
    than half of it is covered, measured on a ``supersample`` times finer grid
    (OpenCV's filled polygons include every pixel their edges touch, half a
    pixel too fat at ``supersample=1``).
    """
    w, h = cam.image_size
    s = int(supersample)
    polys, _, ok = ellipsoid_outlines(model, params, cam, n)
    mask = np.zeros((h * s, w * s), np.uint8)
    # pixel centres: (i + 0.5) s - 0.5 on the fine grid
    for poly in _fixed((polys[ok] + 0.5) * s - 0.5):  # one by one: several would be even-odd
        cv2.fillPoly(mask, [poly], 255, lineType=cv2.LINE_8, shift=_SHIFT)
    if s > 1:
        mask = cv2.resize(mask, (w, h), interpolation=cv2.INTER_AREA)
    return mask > 127


def draw_skeleton(image, uv, visible=None, color=None, thickness: int = 2,
                  radius: int = 3) -> np.ndarray:
    """Draw the 21 joints and their bones, in place.

    Parameters
    ----------
    image : ndarray, shape (h, w, 3), uint8
        RGB image, modified.
    uv : ndarray, shape (21, 2)
        Joint pixels (NaN: not drawn).
    visible : ndarray of bool, shape (21,), optional
    color : tuple, optional
        One RGB colour for everything; default by finger.
    """
    uv = np.asarray(uv, float)
    vis = np.all(np.isfinite(uv), axis=1) & (np.abs(uv) < _LIM).all(axis=1)
    if visible is not None:
        vis &= np.asarray(visible, bool)
    p = np.zeros(uv.shape, np.int32)
    p[vis] = _fixed(uv[vis])
    for i, j in SKELETON_EDGES:
        if vis[i] and vis[j]:
            c = color or JOINT_COLORS[j]
            cv2.line(image, tuple(p[i]), tuple(p[j]), c, thickness, cv2.LINE_AA, _SHIFT)
    for j in np.nonzero(vis)[0]:
        c = color or JOINT_COLORS[j]
        cv2.circle(image, tuple(p[j]), radius * _ONE, c, -1, cv2.LINE_AA, _SHIFT)
        cv2.circle(image, tuple(p[j]), radius * _ONE, (20, 20, 20), 1, cv2.LINE_AA, _SHIFT)
    return image


def draw_model(image, model, params, cam, alpha: float = 0.4, outline: bool = True,
               skeleton: bool = True, colors=None, n: int = 48) -> np.ndarray:
    """The fast display: the projected model over a camera image.

    Parameters
    ----------
    image : ndarray, shape (h, w, 3), uint8
        RGB camera image (not modified).
    model : HandModel
    params : array_like, shape (P,) or PoseState
    cam : Camera
    alpha : float
        Opacity of the filled silhouettes (0: outlines only).
    outline, skeleton : bool
        Also draw each ellipsoid's outline, and the joints and bones.
    colors : list of RGB tuples, optional
        One per ellipsoid; default :func:`ellipsoid_colors`.
    n : int
        Vertices per outline.

    Returns
    -------
    ndarray, shape (h, w, 3), uint8
        A new image.
    """
    st = model.pose(params)
    polys, depth, ok = ellipsoid_outlines(model, st, cam, n)
    colors = ellipsoid_colors(model) if colors is None else colors
    order = [e for e in np.argsort(-depth) if ok[e]]  # far to near
    fixed = _fixed(polys)
    out = np.array(image, dtype=np.uint8, copy=True)
    if alpha > 0 and order:
        layer = out.copy()
        for e in order:
            cv2.fillPoly(layer, [fixed[e]], colors[e], cv2.LINE_AA, _SHIFT)
        cv2.addWeighted(layer, alpha, out, 1.0 - alpha, 0.0, dst=out)
    if outline:
        for e in order:
            cv2.polylines(out, [fixed[e]], True, colors[e], 1, cv2.LINE_AA, _SHIFT)
    if skeleton:
        from handtrack.camera.projection import project

        X = model.joints(st)
        uv = project(X, cam)
        front = (X @ cam.R[2] + cam.T[2]) > 0
        draw_skeleton(out, uv, visible=front)
    return out


# --- orthographic view -----------------------------------------------------------------

@dataclass
class OrthoView:
    """An orthographic view: pixels ``uv = scale * R[:2] (X - center) + size / 2``.

    Attributes
    ----------
    R : ndarray, shape (3, 3)
        World -> view rotation; rows: image right, image down, away from the
        viewer (depth).
    center : ndarray, shape (3,)
        World point at the image centre (mm).
    scale : float
        Pixels per mm.
    size : (int, int)
        Image (width, height).
    """

    R: np.ndarray
    center: np.ndarray
    scale: float
    size: tuple[int, int]

    def project(self, points) -> tuple[np.ndarray, np.ndarray]:
        """Pixels (N, 2) and depths (N,) (mm, larger = farther) of world points."""
        p = (np.asarray(points, float).reshape(-1, 3) - self.center) @ self.R.T
        uv = self.scale * p[:, :2] + np.array(self.size, float) / 2.0
        return uv, p[:, 2]


def ortho_view(points, size=(480, 480), direction=(0.0, 0.0, 1.0), down=(0.0, 1.0, 0.0),
               fill: float = 0.85) -> OrthoView:
    """An orthographic view looking along ``direction`` that frames ``points``.

    Parameters
    ----------
    points : array_like, shape (N, 3)
        What must fit in the image (mm); NaN rows are ignored.
    size : (int, int)
        Image (width, height).
    direction : array_like, shape (3,)
        Viewing direction (world).
    down : array_like, shape (3,)
        World direction that should point down the image (made orthogonal to
        ``direction``).
    fill : float
        Fraction of the image the points' extent takes.
    """
    f = np.asarray(direction, float)
    f = f / np.linalg.norm(f)
    d = np.asarray(down, float)
    d = d - (d @ f) * f
    if np.linalg.norm(d) < 1e-9:
        d = np.array([0.0, 1.0, 0.0]) if abs(f[1]) < 0.9 else np.array([1.0, 0.0, 0.0])
        d = d - (d @ f) * f
    d = d / np.linalg.norm(d)
    r = np.cross(d, f)
    R = np.stack([r, d, f])
    P = np.asarray(points, float).reshape(-1, 3)
    P = P[np.all(np.isfinite(P), axis=1)]
    if len(P) == 0:
        return OrthoView(R, np.zeros(3), 1.0, (int(size[0]), int(size[1])))
    q = P @ R.T
    lo, hi = q.min(axis=0), q.max(axis=0)
    centre = R.T @ ((lo + hi) / 2.0)
    ext = np.maximum(hi[:2] - lo[:2], 1.0)
    scale = fill * min(size[0] / ext[0], size[1] / ext[1])
    return OrthoView(R, centre, float(scale), (int(size[0]), int(size[1])))


def render_ortho(view: OrthoView, model=None, params=None, cloud=None, truth=None,
                 background=(255, 255, 255), point_color=(220, 30, 30),
                 model_color=(150, 150, 150), n: int = 32, image=None) -> np.ndarray:
    """A fast 3D picture: cloud in red, the ellipsoids in grey, the skeleton.

    The orthographic outline of an ellipsoid is exactly the ellipse of shape
    ``s^2 (R2 A) diag(h^2) (R2 A)^T`` around the projected centre (``R2`` the
    first two rows of ``view.R``). Ellipsoids are filled far to near and
    shaded by depth; cloud points are drawn under the model and again, faded,
    over it, so points on the visible surface show.

    Parameters
    ----------
    view : OrthoView
    model : HandModel, optional
    params : array_like, shape (P,), optional
        The model pose; no model drawn when None or NaN.
    cloud : ndarray, shape (N, 3), optional
    truth : ndarray, shape (21, 3), optional
        True joints, drawn as green crosses.
    image : ndarray, optional
        Draw onto this RGB image instead of a blank one.

    Returns
    -------
    ndarray, shape (h, w, 3), uint8
    """
    w, h = view.size
    img = np.empty((h, w, 3), np.uint8) if image is None else np.array(image, np.uint8)
    if image is None:
        img[:] = background
    dots = None
    if cloud is not None and len(cloud):
        uv, _ = view.project(cloud)
        inside = np.all((uv >= 0) & (uv < [w, h]), axis=1)
        p0 = uv[inside].astype(np.int64)
        dots = np.zeros((h, w), np.uint8)
        dots.ravel()[p0[:, 1] * w + p0[:, 0]] = 1
        dots = cv2.dilate(dots, np.ones((2, 2), np.uint8)).astype(bool)  # 2 x 2 pixel dots
        img[dots] = point_color
    have_model = model is not None and params is not None and np.all(np.isfinite(params))
    if have_model:
        st = model.pose(params)
        C, A, H = model.ellipsoids(st)
        uvc, dep = view.project(C)
        RA = np.einsum("ij,ejk->eik", view.R[:2], A)
        M = view.scale ** 2 * np.einsum("eik,ek,ejk->eij", RA, H ** 2, RA)
        polys = _fixed(ellipse_polygons(uvc, M, n))
        span = max(float(np.ptp(dep)), 1.0)
        layer = img.copy()
        base = np.array(model_color, float)
        for e in np.argsort(-dep):
            shade = 0.75 + 0.35 * (dep.max() - dep[e]) / span  # nearer is lighter
            c = tuple(int(v) for v in np.clip(base * shade, 0, 255))
            cv2.fillPoly(layer, [polys[e]], c, cv2.LINE_AA, _SHIFT)
            cv2.polylines(layer, [polys[e]], True, (90, 90, 90), 1, cv2.LINE_AA, _SHIFT)
        cv2.addWeighted(layer, 0.85, img, 0.15, 0.0, dst=img)
        if dots is not None:
            over = img[dots].astype(np.int32)
            img[dots] = ((over + np.array(point_color)) // 2).astype(np.uint8)
        X = model.joints(st)
        draw_skeleton(img, view.project(X)[0], color=(40, 40, 200), thickness=1, radius=2)
    if truth is not None:
        t = np.asarray(truth, float)
        good = np.all(np.isfinite(t), axis=1)
        if good.any():
            uv, _ = view.project(t[good])
            for u, v in _fixed(uv):
                cv2.drawMarker(img, (int(u) >> _SHIFT, int(v) >> _SHIFT), (0, 160, 0),
                               cv2.MARKER_CROSS, 7, 1, cv2.LINE_AA)
    return img
