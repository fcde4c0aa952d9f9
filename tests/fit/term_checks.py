"""Checks shared by the tests of the pose terms (the temporal prior, the finger crossing,
the DIP-PIP coupling)."""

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


def fits_with_and_without(term, weight: float, hand, cloud, start) -> dict:
    """The full model fitted to ``cloud`` from ``start`` (robust E1), without the term
    and with it at ``weight``: ``{0.0: FrameFit, weight: FrameFit}``."""
    from handtrack.fit.frame import FitSettings, fit_frame
    from handtrack.model.variants import make_variant

    return {w: fit_frame(make_variant("26", hand), cloud, start, FitSettings(robust=True),
                         extra_terms=((term, w),) if w else ())
            for w in (0.0, weight)}
