"""Skin colour filter in (r, g) chromaticity (report 2.3, after Terrillon et al. [10]).

A colour (R, G, B) is projected to ``r = R / (R + G + B)``,
``g = G / (R + G + B)``, which drops the brightness. Skin occupies the inside
of an ellipse in that plane. The ellipse is learnt from manually segmented
images taken under the tracking's lighting: the mean and covariance of the skin
pixels' (r, g) give its centre, axes and orientation, and its global size is a
Mahalanobis radius, ``scale``, that the user can change to tune the filter.

The file format, ``handtrack-skin/1`` (YAML)::

    format: handtrack-skin/1
    space: rg                 # r = R/(R+G+B), g = G/(R+G+B)
    centre: [0.396, 0.328]    # (r, g)
    axes: [0.0392, 0.0087]    # standard deviations along the two principal axes
    angle: -0.12              # radians, first axis measured from +r toward +g
    scale: 2.5                # Mahalanobis radius of the ellipse's boundary
    min_chroma: 0.01          # optional: reject colours this close to grey (1/3, 1/3)
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numba import njit

from handtrack.errors import InputError
from handtrack.io.atomic import atomic_write_text

__all__ = [
    "SkinEllipse",
    "chromaticity",
    "learn_skin",
    "skin_mask",
    "DEFAULT_SKIN",
    "REFERENCE_SKIN_TONES",
    "read_skin",
    "write_skin",
    "FORMAT",
]

FORMAT = "handtrack-skin/1"


def chromaticity(colours) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(r, g) chromaticity of RGB colours.

    Parameters
    ----------
    colours : array_like, shape (..., 3)
        RGB values (any numeric dtype).

    Returns
    -------
    r, g : ndarray, shape (...)
        ``R / (R + G + B)`` and ``G / (R + G + B)``; 1/3 where the sum is 0.
    total : ndarray, shape (...)
        ``R + G + B``.
    """
    c = np.asarray(colours, dtype=np.float64)
    if c.shape[-1] != 3:
        raise ValueError(f"colours must have 3 channels (RGB), got shape {c.shape}")
    total = c[..., 0] + c[..., 1] + c[..., 2]
    safe = np.where(total > 0, total, 1.0)
    r = np.where(total > 0, c[..., 0] / safe, 1.0 / 3.0)
    g = np.where(total > 0, c[..., 1] / safe, 1.0 / 3.0)
    return r, g, total


@dataclass(frozen=True)
class SkinEllipse:
    """An ellipse of skin chromaticities in the (r, g) plane.

    Attributes
    ----------
    centre : tuple of float
        ``(r, g)`` of the centre.
    axes : tuple of float
        Standard deviations (r, g units) along the ellipse's first and second
        principal axes; the boundary's semi-axes are ``scale * axes``.
    angle : float
        Direction of the first axis, radians from +r toward +g.
    scale : float
        Mahalanobis radius of the boundary: the filter's global size.
    min_chroma : float
        Colours whose (r, g) lies closer than this to grey (1/3, 1/3) are not
        skin (0: no such test); black (R + G + B = 0) never is.

    A :class:`SkinEllipse` is a colour filter: ``ellipse(colours)`` is
    ``skin_mask(colours, ellipse)``.
    """

    centre: tuple[float, float]
    axes: tuple[float, float]
    angle: float
    scale: float = 3.0
    min_chroma: float = 0.0

    def __post_init__(self):
        object.__setattr__(self, "centre", (float(self.centre[0]), float(self.centre[1])))
        object.__setattr__(self, "axes", (float(self.axes[0]), float(self.axes[1])))
        object.__setattr__(self, "angle", float(self.angle))
        object.__setattr__(self, "scale", float(self.scale))
        object.__setattr__(self, "min_chroma", float(self.min_chroma))
        vals = (*self.centre, *self.axes, self.angle, self.scale, self.min_chroma)
        if not all(math.isfinite(v) for v in vals):
            raise ValueError("SkinEllipse values must be finite")
        if min(self.axes) <= 0 or self.scale <= 0 or self.min_chroma < 0:
            raise ValueError("SkinEllipse axes and scale must be positive, min_chroma >= 0")

    @classmethod
    def from_moments(cls, mean, cov, scale: float = 3.0, min_chroma: float = 0.0
                     ) -> SkinEllipse:
        """The ellipse of a mean (2,) and covariance (2, 2) of (r, g)."""
        cov = np.asarray(cov, dtype=np.float64).reshape(2, 2)
        vals, vecs = np.linalg.eigh(0.5 * (cov + cov.T))
        vals = np.maximum(vals, 1e-12)
        first = vecs[:, 1]  # largest eigenvalue first
        angle = math.atan2(first[1], first[0])
        # an axis has no sign: keep the angle in (-pi/2, pi/2]
        if angle <= -math.pi / 2:
            angle += math.pi
        elif angle > math.pi / 2:
            angle -= math.pi
        return cls(centre=tuple(np.asarray(mean, float).reshape(2)),
                   axes=(math.sqrt(vals[1]), math.sqrt(vals[0])), angle=angle, scale=scale,
                   min_chroma=min_chroma)

    @property
    def covariance(self) -> np.ndarray:
        """The (2, 2) covariance of (r, g) this ellipse stands for."""
        c, s = math.cos(self.angle), math.sin(self.angle)
        U = np.array([[c, -s], [s, c]])
        return U @ np.diag(np.square(self.axes)) @ U.T

    def mahalanobis(self, r, g) -> np.ndarray:
        """Mahalanobis distance of chromaticities (r, g) to the centre."""
        c, s = math.cos(self.angle), math.sin(self.angle)
        dr = np.asarray(r, float) - self.centre[0]
        dg = np.asarray(g, float) - self.centre[1]
        u = (c * dr + s * dg) / self.axes[0]
        v = (-s * dr + c * dg) / self.axes[1]
        return np.sqrt(u * u + v * v)

    def with_scale(self, scale: float) -> SkinEllipse:
        """The same ellipse with another global size."""
        return SkinEllipse(self.centre, self.axes, self.angle, scale, self.min_chroma)

    def __call__(self, colours) -> np.ndarray:
        return skin_mask(colours, self)


def skin_mask(colours, ellipse: SkinEllipse, scale: float | None = None) -> np.ndarray:
    """Which colours are skin.

    Parameters
    ----------
    colours : array_like, shape (N, 3) (or (..., 3))
        RGB colours (uint8 or any numeric type).
    ellipse : SkinEllipse
    scale : float, optional
        Overrides ``ellipse.scale`` (the Mahalanobis radius).

    Returns
    -------
    ndarray of bool, shape (N,) (or (...))
    """
    c = np.asarray(colours)
    if c.shape[-1] != 3:
        raise ValueError(f"colours must have 3 channels (RGB), got shape {c.shape}")
    flat = np.ascontiguousarray(c.reshape(-1, 3))
    if flat.dtype.kind not in "uif":
        flat = flat.astype(np.float64)
    k = ellipse.scale if scale is None else float(scale)
    ca, sa = math.cos(ellipse.angle), math.sin(ellipse.angle)
    out = _skin_kernel(flat, ellipse.centre[0], ellipse.centre[1], ca, sa,
                       1.0 / ellipse.axes[0], 1.0 / ellipse.axes[1], k * k,
                       ellipse.min_chroma ** 2)
    return out.reshape(c.shape[:-1])


@njit(cache=True, fastmath=True, nogil=True)
def _skin_kernel(c, r0, g0, ca, sa, ia, ib, k2, minc2):
    n = c.shape[0]
    out = np.zeros(n, np.bool_)
    third = 1.0 / 3.0
    for i in range(n):
        R = np.float64(c[i, 0])
        G = np.float64(c[i, 1])
        t = R + G + np.float64(c[i, 2])
        if t > 0:
            r = R / t
            g = G / t
            dr = r - r0
            dg = g - g0
            u = (ca * dr + sa * dg) * ia
            v = (-sa * dr + ca * dg) * ib
            if u * u + v * v <= k2:
                wr = r - third
                wg = g - third
                out[i] = wr * wr + wg * wg >= minc2
    return out


def learn_skin(images, masks, scale: float = 3.0, min_sum: float = 30.0,
               min_chroma: float = 0.0) -> SkinEllipse:
    """Fit the skin ellipse to the skin pixels of segmented images.

    Parameters
    ----------
    images : sequence of ndarray, shape (h, w, 3)
        RGB images (8-bit, or any scale: only ratios matter).
    masks : sequence of ndarray, shape (h, w)
        Nonzero where the pixel is skin; paired with ``images`` in order.
    scale : float
        Mahalanobis radius of the learnt ellipse (3: about 99% of a Gaussian
        cloud of skin chromaticities).
    min_sum : float
        Skin pixels darker than this (R + G + B, 8-bit levels) are ignored:
        their chromaticity is mostly noise.
    min_chroma : float
        Stored in the result (see :class:`SkinEllipse`).

    Returns
    -------
    SkinEllipse
        Centre = mean (r, g) of the skin pixels, axes and angle from their
        covariance.

    Raises
    ------
    InputError
        Counts or sizes that do not match, or fewer than 3 usable skin pixels.
    """
    images = list(images)
    masks = list(masks)
    if len(images) != len(masks):
        raise InputError(f"{len(images)} images but {len(masks)} masks", field="masks")
    if not images:
        raise InputError("no images to learn the skin colour from", field="images")
    rs, gs = [], []
    for i, (img, m) in enumerate(zip(images, masks, strict=True)):
        img = np.asarray(img)
        m = np.asarray(m)
        if m.ndim == 3:
            m = m.any(axis=2)
        if img.ndim != 3 or img.shape[2] < 3:
            raise InputError(f"image {i} is not an RGB image (shape {img.shape})",
                             field="images")
        if img.shape[:2] != m.shape:
            raise InputError(f"image {i} is {img.shape[1]}x{img.shape[0]} but its mask is "
                             f"{m.shape[1]}x{m.shape[0]}", field="masks")
        px = img[m.astype(bool)][:, :3]
        r, g, total = chromaticity(px)
        ok = total >= min_sum
        rs.append(r[ok])
        gs.append(g[ok])
    r = np.concatenate(rs)
    g = np.concatenate(gs)
    if len(r) < 3:
        raise InputError(f"only {len(r)} usable skin pixels in the masks (need 3)",
                         field="masks")
    rg = np.stack([r, g])
    return SkinEllipse.from_moments(rg.mean(axis=1), np.cov(rg), scale=scale,
                                    min_chroma=min_chroma)


#: sRGB skin-tone references: the 10 tones of the Monk Skin Tone Scale
#: (E. Monk / Google, 2022: #f6ede4 ... #292420) and the "dark skin" and
#: "light skin" patches of the Macbeth ColorChecker (sRGB 115 82 68 and
#: 194 150 130), i.e. skin under daylight-white light as an sRGB camera sees it.
REFERENCE_SKIN_TONES = np.array([
    (246, 237, 228), (243, 231, 219), (247, 234, 208), (234, 218, 186), (215, 189, 150),
    (160, 126, 86), (130, 92, 67), (96, 65, 52), (58, 49, 42), (41, 36, 32),
    (115, 82, 68), (194, 150, 130),
], dtype=np.uint8)


def _default_skin() -> SkinEllipse:
    r, g, _ = chromaticity(REFERENCE_SKIN_TONES)
    rg = np.stack([r, g])
    return SkinEllipse.from_moments(rg.mean(axis=1), np.cov(rg), scale=2.5, min_chroma=0.01)


#: A default skin ellipse for white light: the mean and covariance of the (r, g)
#: of :data:`REFERENCE_SKIN_TONES`, at Mahalanobis radius 2.5 (the farthest
#: reference tone is at 2.3), rejecting near-grey colours (``min_chroma``
#: 0.01: the palest tones sit 0.013 from grey). Colours such as wood or
#: cardboard share skin's chromaticity; learn an ellipse from your own images
#: (:func:`learn_skin`, ``handtrack skin``) for a tighter filter.
DEFAULT_SKIN = _default_skin()


def write_skin(ellipse: SkinEllipse, path) -> None:
    """Write ``ellipse`` to ``path`` as ``handtrack-skin/1`` YAML, atomically."""
    import yaml  # noqa: PLC0415

    doc = {
        "format": FORMAT,
        "space": "rg",
        "centre": [float(v) for v in ellipse.centre],
        "axes": [float(v) for v in ellipse.axes],
        "angle": float(ellipse.angle),
        "scale": float(ellipse.scale),
        "min_chroma": float(ellipse.min_chroma),
    }
    text = ("# skin colour ellipse in (r, g) = (R, G) / (R + G + B); axes are standard\n"
            "# deviations, angle in radians from +r toward +g, scale a Mahalanobis radius\n"
            + yaml.safe_dump(doc, sort_keys=False, default_flow_style=None))
    atomic_write_text(path, text)


def _number(doc, key, path, n=None, positive=False):
    if key not in doc:
        raise InputError("missing", path, key)
    v = doc[key]
    vals = v if n is not None else [v]
    if n is not None and (not isinstance(v, list) or len(v) != n):
        raise InputError(f"expected a list of {n} numbers, got {v!r}", path, key)
    out = []
    for x in vals:
        if isinstance(x, bool) or not isinstance(x, (int, float)) or not math.isfinite(x):
            raise InputError(f"expected a finite number, got {x!r}", path, key)
        if positive and x <= 0:
            raise InputError(f"must be positive, got {x!r}", path, key)
        out.append(float(x))
    return out if n is not None else out[0]


def read_skin(path) -> SkinEllipse:
    """Read a ``handtrack-skin/1`` file.

    Raises
    ------
    InputError
        Missing or unreadable file, not YAML, wrong format, or a missing or
        invalid field (one line naming the file and field).
    """
    import yaml  # noqa: PLC0415

    try:
        with open(path, encoding="utf-8") as f:
            doc = yaml.safe_load(f)
    except FileNotFoundError:
        raise InputError("no such file", path) from None
    except (OSError, UnicodeDecodeError) as exc:
        raise InputError(f"cannot read: {exc}", path) from None
    except yaml.YAMLError as exc:
        line = getattr(getattr(exc, "problem_mark", None), "line", None)
        where = f" at line {line + 1}" if line is not None else ""
        raise InputError(f"not valid YAML{where}", path) from None
    if not isinstance(doc, dict):
        raise InputError("expected a mapping of fields", path)
    if doc.get("format") != FORMAT:
        raise InputError(f"expected {FORMAT!r}, got {doc.get('format')!r}", path, "format")
    if doc.get("space", "rg") != "rg":
        raise InputError(f"only the 'rg' chromaticity space is known, got {doc.get('space')!r}",
                         path, "space")
    centre = _number(doc, "centre", path, 2)
    axes = _number(doc, "axes", path, 2, positive=True)
    angle = _number(doc, "angle", path)
    scale = _number(doc, "scale", path, positive=True)
    min_chroma = _number(doc, "min_chroma", path) if "min_chroma" in doc else 0.0
    if min_chroma < 0:
        raise InputError(f"must be >= 0, got {min_chroma}", path, "min_chroma")
    return SkinEllipse(tuple(centre), tuple(axes), angle, scale, min_chroma)
