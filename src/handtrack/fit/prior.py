"""A temporal prior: an energy term pulling the pose toward its prediction.

The report's conclusion asks for "a certain continuity from a frame to the
next one (by filtering or smoothing)" to bridge badly tracked frames. This is
that continuity as one more term of the least-squares system (it plugs into
:class:`handtrack.fit.energy.Objective` beside E1 and E2): a residual per
parameter, ``(a_k - a_pred_k) / sigma_k``, with ``a_pred`` the tracker's
constant-velocity prediction and ``sigma`` the motion one expects between
frames (mm for the translation, radians for the angles).
"""

from __future__ import annotations

import numpy as np

#: Expected frame-to-frame deviation from a constant-velocity motion: 5 mm of
#: translation, 0.1 rad (6 deg) of rotation and of every joint angle.
SIGMA_TRANSLATION_MM = 5.0
SIGMA_ANGLE_RAD = 0.1


def default_sigma(n_params: int) -> np.ndarray:
    """``sigma`` of every parameter of a model whose first three are translations."""
    sigma = np.full(n_params, SIGMA_ANGLE_RAD)
    sigma[:3] = SIGMA_TRANSLATION_MM
    return sigma


class TemporalPrior:
    """The pose's deviation from a predicted pose, in units of ``sigma``.

    Parameters
    ----------
    predicted : array_like, shape (P,)
        The predicted pose (the model's full parameters).
    sigma : array_like, shape (P,), optional
        Expected deviation of each parameter; :func:`default_sigma` when None.
    """

    name = "prior"

    def __init__(self, predicted, sigma=None):
        self.predicted = np.asarray(predicted, dtype=np.float64).reshape(-1)
        P = self.predicted.shape[0]
        self.sigma = default_sigma(P) if sigma is None else np.asarray(sigma, float).reshape(P)
        if np.any(self.sigma <= 0):
            raise ValueError("sigma must be positive")

    def __len__(self) -> int:
        return self.predicted.shape[0]

    def residuals(self, model, state, jacobian: bool = True):
        """``(a - a_pred) / sigma`` (P,) and its Jacobian ``diag(1 / sigma)`` (P, P)."""
        a = model.pose(state).params
        d = a - self.predicted
        # the same rotation may differ by a full turn of the rotation vector: compare the
        # nearest representative
        n = float(np.linalg.norm(a[3:6]))
        if n > 0:
            alt = a[3:6] * (1.0 - 2.0 * np.pi / n)
            if np.linalg.norm(alt - self.predicted[3:6]) < np.linalg.norm(d[3:6]):
                d[3:6] = alt - self.predicted[3:6]
        r = d / self.sigma
        J = np.diag(1.0 / self.sigma) if jacobian else None
        return r, J
