"""The tracking plot over time (``OUT/tracking.png``, matplotlib Agg)."""

from __future__ import annotations

import contextlib
import io
import warnings
from pathlib import Path

import numpy as np

__all__ = ["joint_errors", "plot_tracking"]


def joint_errors(joints, truth) -> np.ndarray:
    """Per-frame, per-joint Euclidean error (mm), shape (F, 21); NaN where either is missing.

    Parameters
    ----------
    joints, truth : ndarray, shape (F, 21, 3)
    """
    d = np.asarray(joints, float) - np.asarray(truth, float)
    return np.sqrt(np.einsum("fjk,fjk->fj", d, d))


def plot_tracking(path, frames, stats: dict, errors=None, fitted=None, size=(1200, 900),
                  dpi: int = 100, title: str = "") -> Path:
    """Plot a tracked sequence over time and write it as a PNG, atomically.

    Panels, sharing the frame axis: the joint error (mean and max over the
    21 joints, mm) when ``errors`` is given, then the energy, the
    Levenberg-Marquardt iterations and the confidence per frame. Frames not
    fitted are shaded.

    Parameters
    ----------
    path : str or os.PathLike
    frames : array_like of int, shape (F,)
    stats : dict of str to array_like (F,)
        ``energy``, ``iterations``, ``confidence`` (missing keys or NaN: gaps).
    errors : ndarray, shape (F, 21), optional
        From :func:`joint_errors`.
    fitted : array_like of bool, shape (F,), optional
        Frames with a fit; default: those with an energy.
    size : (int, int)
        Image (width, height) in pixels.
    dpi : int

    Returns
    -------
    Path
    """
    import matplotlib

    matplotlib.use("Agg", force=False)
    from matplotlib.figure import Figure

    from handtrack.io.atomic import atomic_write_bytes

    fr = np.asarray(frames, dtype=float)
    F = len(fr)
    nan = np.full(F, np.nan)
    panels = []
    if errors is not None:
        e = np.asarray(errors, float).reshape(F, -1)
        with _quiet():
            mean = np.nanmean(e, axis=1)
            mx = np.nanmax(e, axis=1)
        panels.append(("joint error (mm)", [(mean, "mean"), (mx, "max")]))
    panels.append(("energy", [(np.asarray(stats.get("energy", nan), float), None)]))
    panels.append(("iterations", [(np.asarray(stats.get("iterations", nan), float), None)]))
    panels.append(("confidence", [(np.asarray(stats.get("confidence", nan), float), None)]))
    fig = Figure(figsize=(size[0] / dpi, size[1] / dpi), dpi=dpi)
    axes = fig.subplots(len(panels), 1, sharex=True, squeeze=False)[:, 0]
    if fitted is None:
        fitted = np.isfinite(np.asarray(stats.get("energy", nan), float))
    unfitted = ~np.asarray(fitted, bool)
    for ax, (name, series) in zip(axes, panels, strict=True):
        for y, lab in series:
            ax.plot(fr, y, marker="." if F < 60 else None, lw=1.2, label=lab)
        ax.set_ylabel(name)
        ax.grid(True, alpha=0.3)
        if any(lab for _, lab in series):
            ax.legend(loc="upper right", fontsize=8)
        for f in fr[unfitted]:
            ax.axvspan(f - 0.5, f + 0.5, color="0.85", lw=0)
    if errors is not None:
        with _quiet():
            m = float(np.nanmean(errors)) if np.isfinite(errors).any() else float("nan")
        axes[0].set_title(f"mean joint error {m:.1f} mm", fontsize=9)
    axes[-1].set_xlabel("frame")
    if title:
        fig.suptitle(title)
    fig.tight_layout()
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=dpi)
    return atomic_write_bytes(path, buf.getvalue())



@contextlib.contextmanager
def _quiet():
    """Silence the all-NaN warnings of nanmean / nanmax."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        yield
