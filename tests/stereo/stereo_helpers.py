"""Shared by the stereo tests."""

from handtrack.camera.projection import project as _project


def project(cam, X):
    """Pixel (u, v) of world points X (N, 3) in ``cam``: the report's model, with skew."""
    return _project(X, cam)
