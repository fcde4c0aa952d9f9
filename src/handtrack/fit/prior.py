"""Temporal priors: energy terms tying a frame's pose to the frames before.

The report's conclusion asks for "a certain continuity from a frame to the
next one (by filtering or smoothing)" to bridge badly tracked frames. Each
prior here is one more term of the least-squares system (it plugs into
:class:`handtrack.fit.energy.Objective` beside E1 and E2):

* :class:`TemporalPrior` (``TrackerSettings.smoothing``): a residual per
  parameter, ``(a_k - a_pred_k) / sigma_k``, with ``a_pred`` the tracker's
  constant-velocity prediction and ``sigma`` the motion one expects between
  frames (mm for the translation, radians for the angles): it smooths.
* :class:`PoseHold` (``TrackerSettings.hold``): each joint angle's change
  since the last frame, with a bounded pull: it keeps the angles the data
  cannot see where they were last seen.
"""

from __future__ import annotations

import numpy as np

#: Expected frame-to-frame deviation from a constant-velocity motion: 5 mm of
#: translation, 0.1 rad (6 deg) of rotation and of every joint angle.
SIGMA_TRANSLATION_MM = 5.0
SIGMA_ANGLE_RAD = 0.1
#: :class:`PoseHold`'s departure (in sigmas) beyond which its pull stops growing.
HOLD_HUBER = 1.0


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


class PoseHold:
    """The joint angles' departure from the last frame's, in units of ``sigma``, robust.

    Where the data say nothing of an angle (a thumb whose last phalanx is
    hidden behind the palm), the fit is free to drift along it toward
    whatever points of other parts pull it; this term keeps such an angle
    where it was last seen. Its residual is quadratic up to ``huber`` sigmas
    and grows as the square root beyond (Huber's loss), so that its pull is
    bounded: a finger that really moves fast is not held back (a quadratic
    hold of the same weight held an opening index finger 33 mm behind in a
    stereo sequence). Unlike :class:`TemporalPrior` it compares with the
    last pose, not with a constant-velocity prediction (which carries a
    drift on), and leaves the global pose (the first six parameters) free.

    Parameters
    ----------
    previous : array_like, shape (P,)
        The last frame's pose (the model's full parameters; the first three
        a translation and the next three a rotation vector).
    sigma_rad : float
        Change of a joint angle from a frame to the next held at one unit of
        residual (radians).
    huber : float
        Departure (in ``sigma_rad``) beyond which the penalty grows linearly
        instead of quadratically; ``inf``: quadratic everywhere.
    weights : array_like, shape (P - 6,), optional
        Each angle's share of the hold, in [0, 1] (its penalty times the
        weight; 0: that angle is free). None: every angle is held.
    """

    name = "hold"

    def __init__(self, previous, sigma_rad: float = SIGMA_ANGLE_RAD, huber: float = HOLD_HUBER,
                 weights=None):
        self.previous = np.asarray(previous, dtype=np.float64).reshape(-1)
        if not sigma_rad > 0:
            raise ValueError("sigma_rad must be positive")
        if not huber > 0:
            raise ValueError("huber must be positive")
        self.sigma = float(sigma_rad)
        self.huber = float(huber)
        self.root_weights = None
        if weights is not None:
            w = np.asarray(weights, dtype=np.float64).reshape(-1)
            if w.shape[0] != len(self):
                raise ValueError(f"weights: {w.shape[0]} for {len(self)} angles")
            if not np.all((w >= 0) & (w <= 1)):
                raise ValueError("weights must lie in [0, 1]")
            self.root_weights = np.sqrt(w)

    def __len__(self) -> int:
        return max(self.previous.shape[0] - 6, 0)

    def residuals(self, model, state, jacobian: bool = True):
        """Residuals (P - 6,): ``u = (a[6:] - previous[6:]) / sigma`` where ``|u| <= huber``,
        else ``sign(u) sqrt(2 huber |u| - huber^2)``; and their Jacobian (P - 6, P)."""
        a = model.pose(state).params
        u = (a[6:] - self.previous[6:]) / self.sigma
        r = u.copy()
        slope = np.ones_like(u)
        c = self.huber
        big = np.abs(u) > c
        if big.any():
            r[big] = np.sign(u[big]) * np.sqrt(2.0 * c * np.abs(u[big]) - c * c)
            slope[big] = c / np.abs(r[big])
        if self.root_weights is not None:
            r *= self.root_weights
            slope *= self.root_weights
        if not jacobian:
            return r, None
        J = np.zeros((len(r), len(a)))
        J[np.arange(len(r)), np.arange(6, len(a))] = slope / self.sigma
        return r, J
