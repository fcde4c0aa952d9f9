"""The temporal priors: residuals, Jacobians, and their effect on a track (the hold's
on a hidden thumb: tests/fit/test_hold.py)."""

from __future__ import annotations

import numpy as np
from term_checks import assert_term_jacobian
from tracking_clouds import SkinnedSurface, smooth_motion

from handtrack.fit.prior import PoseHold, TemporalPrior, default_sigma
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


def test_hold_is_quadratic_near_the_last_pose_then_huber_and_leaves_the_global_pose_free():
    model = HandModel.full(default_hand())
    rng = np.random.default_rng(1)
    prev = model.zero_pose(translation=(0, 0, 400), rotvec=(0.1, 0.2, 0.3))
    prev[6:] = rng.uniform(0.0, 0.6, 20)
    term = PoseHold(prev, sigma_rad=0.1, huber=1.0)
    assert len(term) == 20
    a = prev.copy()
    a[:6] += rng.normal(0, 5.0, 6)                   # the global pose costs nothing
    a[6:] += np.where(np.arange(20) % 2, 0.05, -0.3)  # 0.5 sigma, and 3 sigmas
    r, J = term.residuals(model, a)
    u = (a[6:] - prev[6:]) / 0.1
    small = np.abs(u) <= 1.0
    np.testing.assert_allclose(r[small], u[small], rtol=1e-12)
    # beyond 1 sigma: r^2 = 2 |u| - 1 (Huber's loss, continuous at the kink), same sign
    np.testing.assert_allclose(r[~small] ** 2, 2 * np.abs(u[~small]) - 1, rtol=1e-12)
    assert np.all(np.sign(r) == np.sign(u))
    assert not J[:, :6].any()
    assert_term_jacobian(term, model, a, eps=1e-6, atol=1e-6)
    np.testing.assert_array_equal(term.residuals(model, prev)[0], np.zeros(20))


def test_smoothing_lowers_the_jitter_of_a_noisy_track():
    model = HandModel.full(default_hand())
    surface = SkinnedSurface(model, spacing_mm=2.0)
    poses = smooth_motion(model, 16, seed=5)
    clouds = [surface.cloud(a, n=3000, noise_mm=4.0, seed=f) for f, a in enumerate(poses)]
    truth = np.array([model.joints(a) for a in poses])
    jitter = {}
    for w in (0.0, 1.0):
        tracker = Tracker(default_hand(), TrackerSettings(smoothing=w, hold=0.0, escape=False))
        J = np.array([tracker.step(P).joints for P in clouds])
        # the error's frame-to-frame acceleration: the jitter, without the motion's own
        jitter[w] = np.linalg.norm(np.diff((J - truth)[2:], 2, axis=0), axis=2).mean()
    # measured: 3.17 -> 2.55 mm (0.80)
    assert jitter[1.0] < 0.85 * jitter[0.0], jitter


def test_hold_weights_scale_each_angles_penalty_and_free_the_zero_ones():
    model = HandModel.full(default_hand())
    rng = np.random.default_rng(2)
    prev = model.zero_pose(translation=(0, 0, 400))
    prev[6:] = rng.uniform(0.0, 0.6, 20)
    a = prev.copy()
    a[6:] += np.where(np.arange(20) % 2, 0.05, -0.3)  # quadratic and Huber departures
    w = np.linspace(0.0, 1.0, 20)
    held = PoseHold(prev, sigma_rad=0.1, huber=1.0, weights=w)
    plain = PoseHold(prev, sigma_rad=0.1, huber=1.0)
    r, J = held.residuals(model, a)
    r0, _ = plain.residuals(model, a)
    np.testing.assert_allclose(r ** 2, w * r0 ** 2, rtol=1e-12)  # each penalty times its weight
    assert r[0] == 0.0 and not J[0].any()                        # weight 0: the angle is free
    assert_term_jacobian(held, model, a, eps=1e-6, atol=1e-6)
    for bad in (np.ones(19), np.full(20, 1.5), np.full(20, -0.1)):
        try:
            PoseHold(prev, weights=bad)
        except ValueError:
            continue
        raise AssertionError(f"weights {bad[:2]}... accepted")
