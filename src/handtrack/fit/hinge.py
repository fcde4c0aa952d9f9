"""The residuals shared by the pose terms that bound a difference of two angles.

The finger-crossing term (:mod:`handtrack.fit.crossing`) and the DIP-PIP
coupling (:mod:`handtrack.fit.coupling`) each penalise, per row, a linear
combination ``g = a[p] - k a[q]`` of two pose parameters beyond a slack::

    r = max(0, h(g) - slack) / sigma,   h(g) = g (one-sided) or |g|

with the Jacobian ``h'(g) (e_p - k e_q) / sigma`` on the rows that act.
"""

from __future__ import annotations

import numpy as np

__all__ = ["hinge_rows"]


def hinge_rows(a, p, q, k, slack: float, sigma: float, two_sided: bool,
               jacobian: bool = True):
    """Residuals (rows,) and their Jacobian (rows, P) of ``g = a[p] - k a[q]``.

    Parameters
    ----------
    a : ndarray, shape (P,)
        The pose (radians for the angles).
    p, q : ndarray of int, shape (rows,)
        The parameters of each row.
    k : float
        The weight of ``a[q]``.
    slack, sigma : float
        Free departure, and the departure beyond it per unit of residual (radians).
    two_sided : bool
        Penalise ``|g|`` (True) or ``g`` alone (False).
    jacobian : bool
        False: None for the Jacobian.
    """
    g = a[p] - k * a[q]
    over = np.maximum((np.abs(g) if two_sided else g) - slack, 0.0)
    r = over / sigma
    if not jacobian:
        return r, None
    J = np.zeros((len(r), len(a)))
    act = over > 0
    rows = np.arange(len(r))[act]
    s = (np.sign(g[act]) if two_sided else np.ones(len(rows))) / sigma
    J[rows, p[act]] = s
    J[rows, q[act]] = -k * s
    return r, J
