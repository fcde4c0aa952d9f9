"""A soft DIP-PIP coupling: a finger's last joint bends with its middle one.

A real finger's DIP cannot be moved on its own: its flexion follows the
PIP's (the report's 21-DOF model makes it ``DIP = 2/3 PIP``, a hard
constraint). The tracker's 26-DOF fit leaves it free, which is right while
the fingertip is seen; a fingertip hidden in a fist (under the thumb, against
the palm) gives E1 no point and E2 no visible model point, so nothing holds
its DIP, which stays straight or goes to its limit: the pronated hand's middle
fingertip 27-30 mm off through a fist from stereo (benchmarks/bench_thumb.py,
count_thumb).

The term is one residual per coupled finger (:data:`COUPLED_FINGERS`)::

    r = max(0, |DIP - ratio PIP| - slack) / sigma

zero for every DIP within ``slack`` of its coupled value (the natural spread:
a tip pressed on a surface, a hook), growing beyond. It plugs into
:class:`handtrack.fit.energy.Objective` beside E1 and E2 (its rows added to
the shared normal equations).
"""

from __future__ import annotations

import numpy as np

from handtrack.fit.hinge import hinge_rows
from handtrack.model.hand import FINGERS
from handtrack.model.names import PARAM_INDEX

#: The coupled DIP flexion per unit of PIP flexion (the report's 21-DOF constraint).
DIP_PIP_RATIO = 2.0 / 3.0
#: The fingers coupled: all four. Measured against index and middle alone
#: (bench_thumb.py, frames with every joint within 20 mm / mean mm): with the
#: pronated hand's hand.yaml (its cupping palm) all four meet every bar (fist_wrap
#: stereo 100 % against 82, count_thumb depth 94 against 89); on that hand tracked
#: with a rigid palm (a hand.yaml without its ``palm_cup_*``) the ring and little
#: bases sit 5-17 mm off in a fist and a free DIP hides part of it: fist_wrap and
#: count_thumb from depth 70 and 34 % of frames within 20 mm with all four coupled,
#: 95 and 80 with index and middle, 98 and 70 with none, though the mean errors
#: differ less (4.4 / 3.9 / 4.2 and 6.1 / 5.7 / 6.0 mm).
COUPLED_FINGERS = FINGERS
#: Departure from the coupled value that costs nothing (degrees).
COUPLING_SLACK_DEG = 25.0
#: Departure beyond the slack per unit of residual (degrees).
COUPLING_SIGMA_DEG = 10.0

__all__ = ["DIP_PIP_RATIO", "COUPLED_FINGERS", "COUPLING_SLACK_DEG", "COUPLING_SIGMA_DEG",
           "DipPipCoupling"]


class DipPipCoupling:
    """Penalty on a DIP far from ``ratio`` times its PIP.

    Parameters
    ----------
    ratio : float
    slack_deg, sigma_deg : float
        Free departure, and the departure beyond it per unit of residual (degrees).
    fingers : sequence of str, optional
        Default :data:`COUPLED_FINGERS`.
    """

    name = "dip_pip"

    def __init__(self, ratio: float = DIP_PIP_RATIO, slack_deg: float = COUPLING_SLACK_DEG,
                 sigma_deg: float = COUPLING_SIGMA_DEG, fingers=None):
        fingers = COUPLED_FINGERS if fingers is None else fingers
        if sigma_deg <= 0:
            raise ValueError("sigma_deg must be positive")
        self.ratio = float(ratio)
        self.slack = float(np.radians(slack_deg))
        self.sigma = float(np.radians(sigma_deg))
        self._pip = np.array([PARAM_INDEX[f"{f}_pip_flex"] for f in fingers], np.int64)
        self._dip = np.array([PARAM_INDEX[f"{f}_dip_flex"] for f in fingers], np.int64)

    def __len__(self) -> int:
        return len(self._pip)

    def departure(self, params) -> np.ndarray:
        """Each finger's signed ``DIP - ratio PIP`` (radians), shape (fingers,)."""
        a = np.asarray(params, dtype=float)
        return a[self._dip] - self.ratio * a[self._pip]

    def residuals(self, model, state, jacobian: bool = True):
        """Residuals (fingers,) and their Jacobian (fingers, P) wrt the full parameters."""
        a = model.pose(state).params
        return hinge_rows(a, self._dip, self._pip, self.ratio, self.slack, self.sigma,
                          two_sided=True, jacobian=jacobian)
