"""A finger-crossing term: the middle, ring and little fingers do not cross.

The escape of poor fits (report Fig. 18) relaunches the LM with every finger's
angles moved one finger over. On a hand showing its little finger alone (LSF
"I"), such a start converges to the ring finger extended and pushed to its
ulnar limit with the little finger, folded, abducted the other way: the ring
finger's surface then lies on the little finger's points and the fit is as
confident as the true pose (0.866 against 0.861 on the frame where it
happened, benchmarks/bench_posture.py, LSF seed 61). A real hand cannot do
that: the middle, ring and little fingers can hardly cross (their
intermetacarpal ligaments hold them side by side); index and middle can (LSF
and ASL "R"), so that pair is left free.

The term is one residual per adjacent pair (middle-ring, ring-little)::

    r = max(0, A_ulnar - A_radial - slack) / sigma

with ``A`` the MCP abductions (positive toward the thumb): zero while the
fingers are side by side or apart, growing as the ulnar finger turns over its
radial neighbour. It plugs into :class:`handtrack.fit.energy.Objective` beside
E1 and E2 (its rows added to the shared normal equations).
"""

from __future__ import annotations

import numpy as np

from handtrack.fit.hinge import hinge_rows
from handtrack.model.names import PARAM_INDEX

#: Crossing allowed before the term acts (degrees): fingers flexed side by side
#: converge a little.
CROSSING_SLACK_DEG = 5.0
#: The crossing beyond the slack that costs one unit of residual (degrees).
CROSSING_SIGMA_DEG = 5.0
#: Adjacent pairs (radial finger, ulnar finger) that may not cross.
CROSSING_PAIRS = (("middle", "ring"), ("ring", "little"))


class FingerCrossing:
    """Penalty on adjacent fingers whose abductions cross.

    Parameters
    ----------
    slack_deg : float
        Crossing (ulnar finger's abduction minus its radial neighbour's,
        degrees) that costs nothing.
    sigma_deg : float
        Crossing beyond the slack per unit of residual (degrees).
    pairs : sequence of (str, str)
        (radial, ulnar) finger names.
    """

    name = "crossing"

    def __init__(self, slack_deg: float = CROSSING_SLACK_DEG,
                 sigma_deg: float = CROSSING_SIGMA_DEG, pairs=CROSSING_PAIRS):
        if sigma_deg <= 0:
            raise ValueError("sigma_deg must be positive")
        self.slack = float(np.radians(slack_deg))
        self.sigma = float(np.radians(sigma_deg))
        self._radial = np.array([PARAM_INDEX[f"{a}_mcp_abd"] for a, _ in pairs], np.int64)
        self._ulnar = np.array([PARAM_INDEX[f"{b}_mcp_abd"] for _, b in pairs], np.int64)

    def __len__(self) -> int:
        return len(self._radial)

    def crossing(self, params) -> np.ndarray:
        """Each pair's crossing beyond the slack (radians, >= 0), shape (pairs,)."""
        a = np.asarray(params, dtype=float)
        return np.maximum(a[self._ulnar] - a[self._radial] - self.slack, 0.0)

    def residuals(self, model, state, jacobian: bool = True):
        """Residuals (pairs,) and their Jacobian (pairs, P) wrt the full parameters."""
        a = model.pose(state).params
        return hinge_rows(a, self._ulnar, self._radial, 1.0, self.slack, self.sigma,
                          two_sided=False, jacobian=jacobian)

__all__ = ["CROSSING_PAIRS", "CROSSING_SIGMA_DEG", "CROSSING_SLACK_DEG", "FingerCrossing"]
