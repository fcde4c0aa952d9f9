"""Checks shared by the tests of the pose terms (the temporal prior, the finger crossing)."""

from __future__ import annotations

import numpy as np


def assert_term_jacobian(term, model, a, eps: float = 1e-6, atol: float = 1e-6) -> None:
    """``term.residuals``' Jacobian at pose ``a`` against central differences, column by
    column of the model's parameters."""
    _, J = term.residuals(model, a)
    for k in range(len(a)):
        e = np.zeros(len(a))
        e[k] = eps
        fd = (term.residuals(model, a + e)[0] - term.residuals(model, a - e)[0]) / (2 * eps)
        np.testing.assert_allclose(J[:, k], fd, atol=atol)
