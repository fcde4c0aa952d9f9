"""The temporal prior term: residuals, Jacobian, and its effect on a noisy track."""

from __future__ import annotations

import numpy as np
from term_checks import assert_term_jacobian
from tracking_clouds import SkinnedSurface, smooth_motion

from handtrack.fit.prior import TemporalPrior, default_sigma
from handtrack.fit.tracker import Tracker, TrackerSettings
from handtrack.io.hand_file import default_hand
from handtrack.model.hand_model import HandModel


def test_prior_residuals_are_deviations_in_sigmas_with_an_exact_jacobian():
    model = HandModel.full(default_hand())
    rng = np.random.default_rng(0)
    pred = model.zero_pose(translation=(0, 0, 400), rotvec=(0.1, 0.2, 0.3))
    a = pred + rng.normal(0, 0.05, 26)
    term = TemporalPrior(pred)
    r, _ = term.residuals(model, a)
    np.testing.assert_allclose(r, (a - pred) / default_sigma(26), rtol=1e-12)
    assert_term_jacobian(term, model, a, eps=1e-6, atol=1e-6)


def test_prior_sees_the_same_rotation_across_a_full_turn():
    model = HandModel.full(default_hand())
    pred = model.zero_pose(rotvec=(0.0, 0.0, np.pi - 0.01))
    a = pred.copy()
    a[3:6] = [0.0, 0.0, -(np.pi - 0.01)]  # 0.02 rad away, written the other way round
    r, _ = TemporalPrior(pred).residuals(model, a)
    assert abs(r[5]) * default_sigma(26)[5] < 0.03


def test_smoothing_lowers_the_jitter_of_a_noisy_track():
    model = HandModel.full(default_hand())
    surface = SkinnedSurface(model, spacing_mm=2.0)
    poses = smooth_motion(model, 16, seed=5)
    clouds = [surface.cloud(a, n=3000, noise_mm=4.0, seed=f) for f, a in enumerate(poses)]
    truth = np.array([model.joints(a) for a in poses])
    jitter = {}
    for w in (0.0, 1.0):
        tracker = Tracker(default_hand(), TrackerSettings(smoothing=w, escape=False))
        J = np.array([tracker.step(P).joints for P in clouds])
        # the error's frame-to-frame acceleration: the jitter, without the motion's own
        jitter[w] = np.linalg.norm(np.diff((J - truth)[2:], 2, axis=0), axis=2).mean()
    # measured: 3.17 -> 2.55 mm (0.80)
    assert jitter[1.0] < 0.85 * jitter[0.0], jitter
