"""The three kinds of constraints (report 3.4) and the model variants (3.5)."""

import numpy as np
import pytest

from handtrack.io.hand_file import default_hand
from handtrack.model.constraints import (
    DependentLimits,
    LinearCoupling,
    MinMaxConstraint,
)
from handtrack.model.hand import FINGERS
from handtrack.model.hand_model import HandModel
from handtrack.model.skeleton import PARAM_INDEX
from handtrack.model.variants import (
    VARIANT_NAMES,
    glove_to_full,
    make_variant,
    single_to_full,
)

RNG = np.random.default_rng(7)
DEG = np.pi / 180


@pytest.fixture(scope="module")
def hand():
    return default_hand()


@pytest.fixture(scope="module")
def full_model(hand):
    return HandModel.full(hand)


# -- min/max ---------------------------------------------------------------
def test_minmax_projection_is_the_nearest_valid_value():
    lo = np.array([-1.0, 0.0, -np.inf])
    hi = np.array([1.0, 2.0, 5.0])
    c = MinMaxConstraint(lo, hi)
    x = np.array([3.0, -0.5, -100.0])
    y = c.project(x)
    np.testing.assert_array_equal(y, [1.0, 0.0, -100.0])
    assert c.satisfied(y) and not c.satisfied(x)
    # nearest: no valid point sampled in the box is closer than y
    samples = RNG.uniform([-1, 0, -200], [1, 2, 5], size=(20000, 3))
    assert np.linalg.norm(samples - x, axis=1).min() >= np.linalg.norm(y - x) - 1e-12
    # a valid value is unchanged
    z = np.array([0.3, 1.0, 4.0])
    np.testing.assert_array_equal(c.project(z), z)


def test_minmax_rejects_crossed_limits():
    with pytest.raises(ValueError):
        MinMaxConstraint([1.0], [0.0])


# -- linear coupling -------------------------------------------------------
def test_dip_pip_coupling_counts_and_ratios():
    c21 = LinearCoupling.dip_pip(thumb_ip_ratio=0.5)
    c18 = LinearCoupling.dip_pip_spread(spread_coeffs=(1.0, 0.2, -0.7, -1.3))
    assert (c21.n_full, c21.n_free) == (26, 21)
    assert (c18.n_full, c18.n_free) == (26, 18)
    free = RNG.uniform(-1, 1, 21)
    full = c21.to_full(free)
    for f in FINGERS:
        assert full[PARAM_INDEX[f"{f}_dip_flex"]] == pytest.approx(
            2 / 3 * full[PARAM_INDEX[f"{f}_pip_flex"]], abs=1e-15)
    assert full[PARAM_INDEX["thumb_ip_flex"]] == pytest.approx(
        0.5 * full[PARAM_INDEX["thumb_mcp_flex"]], abs=1e-15)
    # every free parameter keeps its value under its own name
    for i, n in enumerate(c21.free_names):
        assert full[PARAM_INDEX[n]] == free[i]
    free18 = RNG.uniform(-1, 1, 18)
    full18 = c18.to_full(free18)
    spread = free18[c18.free_names.index("spread")]
    abd = [full18[PARAM_INDEX[f"{f}_mcp_abd"]] for f in FINGERS]
    np.testing.assert_allclose(abd, np.array([1.0, 0.2, -0.7, -1.3]) * spread, atol=1e-15)


def test_coupling_from_full_is_least_squares():
    c = LinearCoupling.dip_pip()
    free = RNG.uniform(-1, 1, 21)
    np.testing.assert_allclose(c.from_full(c.to_full(free)), free, atol=1e-13)
    # a full pose off the coupling: from_full minimises |A f + b - full|
    full = RNG.uniform(-1, 1, 26)
    best = c.from_full(full)
    r0 = np.linalg.norm(c.to_full(best) - full)
    for _ in range(200):
        other = best + RNG.normal(scale=1e-2, size=21)
        assert np.linalg.norm(c.to_full(other) - full) >= r0 - 1e-12
    # pip from (pip, dip): (pip + 2/3 dip) / (1 + 4/9)
    i = PARAM_INDEX["index_pip_flex"]
    j = PARAM_INDEX["index_dip_flex"]
    k = c.free_names.index("index_pip_flex")
    assert best[k] == pytest.approx((full[i] + 2 / 3 * full[j]) / (1 + 4 / 9), abs=1e-13)


def test_coupling_rejects_a_parameter_driven_twice():
    with pytest.raises(ValueError):
        LinearCoupling(np.ones((2, 2)), np.zeros(2), ["a", "b"], ["u", "v"])


# -- dependent limits ------------------------------------------------------
def test_abduction_range_shrinks_with_mcp_flexion(full_model):
    lo, hi = full_model.lower, full_model.upper
    dep = DependentLimits.abduction_vs_flexion(lo, hi)
    ia, iflex = PARAM_INDEX["index_mcp_abd"], PARAM_INDEX["index_mcp_flex"]
    x = np.zeros(26)
    widths = []
    for f_deg in (0, 30, 45, 60, 75, 90):
        x[iflex] = f_deg * DEG
        blo, bhi = dep.bounds(x)
        widths.append(bhi[ia] - blo[ia])
    full_w = hi[ia] - lo[ia]
    # full range up to 45 degrees, then linear to 0 at 90
    np.testing.assert_allclose(widths, full_w * np.array([1, 1, 1, 2 / 3, 1 / 3, 0]),
                               atol=1e-12)
    # projecting a wide abduction at 75 degrees of flexion gives 1/3 of the limit
    x[iflex] = 75 * DEG
    x[ia] = 20 * DEG
    y = dep.project(x)
    assert y[ia] == pytest.approx(hi[ia] / 3, abs=1e-12)
    assert y[iflex] == x[iflex]
    # a finger at 90 degrees cannot abduct at all; the other fingers still can
    x[iflex] = 90 * DEG
    x[PARAM_INDEX["ring_mcp_abd"]] = -10 * DEG
    y = dep.project(x)
    assert y[ia] == 0.0
    assert y[PARAM_INDEX["ring_mcp_abd"]] == pytest.approx(-10 * DEG)


# -- variants --------------------------------------------------------------
def test_variant_free_counts(hand):
    counts = {n: make_variant(n, hand).n_free for n in VARIANT_NAMES}
    assert counts == {"26": 26, "21": 21, "18": 18, "9": 9, "6": 6}
    v9, v6 = make_variant("9", hand), make_variant("6", hand)
    assert v9.model.n_params == 9 and v9.model.n_ellipsoids == 3
    assert v6.model.n_params == 6 and v6.model.n_ellipsoids == 1
    with pytest.raises(ValueError, match="unknown model variant"):
        make_variant("12", hand)


@pytest.mark.parametrize("name", VARIANT_NAMES)
def test_variant_A_matches_finite_differences_of_to_full(hand, name):
    v = make_variant(name, hand)
    free = RNG.uniform(-0.5, 0.5, v.n_free)
    eps = 1e-6
    A_fd = np.empty_like(v.A)
    for i in range(v.n_free):
        e = np.zeros(v.n_free)
        e[i] = eps
        A_fd[:, i] = (v.to_full(free + e) - v.to_full(free - e)) / (2 * eps)
    np.testing.assert_allclose(A_fd, v.A, atol=1e-9)
    assert v.A.shape == (v.model.n_params, v.n_free)


@pytest.mark.parametrize("name", ["26", "21", "18"])
def test_variant_projection_satisfies_every_full_limit(hand, name):
    v = make_variant(name, hand)
    lo, hi = v.model.lower, v.model.upper
    for _ in range(50):
        free = RNG.uniform(-2.5, 2.5, v.n_free)
        p = v.project(free)
        full = v.to_full(p)
        assert np.all(full >= lo - 1e-12) and np.all(full <= hi + 1e-12)
        assert v.dependent.satisfied(full)
        assert v.satisfied(p)
        # idempotent, and valid points stay put
        np.testing.assert_allclose(v.project(p), p, atol=1e-15)
        # the global pose is never touched
        np.testing.assert_array_equal(p[:6], free[:6])


def test_variant_21_projection_respects_the_dip_limit(hand):
    """A PIP inside its own range whose DIP (2/3 PIP) is past the DIP limit is clipped."""
    lo, hi = HandModel.full(hand).lower.copy(), HandModel.full(hand).upper.copy()
    hi[PARAM_INDEX["index_dip_flex"]] = 60 * DEG  # tighter than 2/3 * 110
    v = make_variant("21", hand, limits=(lo, hi))
    k = v.free_names.index("index_pip_flex")
    free = v.zero_free()
    free[k] = 100 * DEG
    p = v.project(free)
    assert p[k] == pytest.approx(90 * DEG)  # 2/3 * 90 = 60
    assert v.to_full(p)[PARAM_INDEX["index_dip_flex"]] == pytest.approx(60 * DEG)


def test_variant_18_spread_limited_by_the_most_flexed_finger(hand):
    v = make_variant("18", hand, spread_coeffs=(1.0, 0.0, -1.0, -1.5))
    k = v.free_names.index("spread")
    free = v.zero_free()
    free[k] = 12 * DEG
    np.testing.assert_allclose(v.project(free), free)  # in range
    free[v.free_names.index("little_mcp_flex")] = 90 * DEG
    assert v.project(free)[k] == 0.0  # the little finger cannot abduct any more
    free[v.free_names.index("little_mcp_flex")] = 67.5 * DEG  # half range
    lim = v.model.lower[PARAM_INDEX["little_mcp_abd"]] / -1.5 / 2  # little: -30 deg / -1.5 / 2
    assert v.project(free)[k] == pytest.approx(lim)


def test_variant_jacobian_in_free_parameters(hand):
    v = make_variant("21", hand)
    free = v.project(RNG.uniform(-0.6, 0.6, 21) + np.r_[0, 0, 400, np.zeros(18)])
    pts = v.joints(free) + RNG.normal(scale=8.0, size=(21, 3))
    d, _, J = v.distance_and_jacobian(pts, free)
    _, _, Jfull = v.model.distance_and_jacobian(pts, v.to_full(free))
    np.testing.assert_allclose(J, v.jacobian_full_to_free(Jfull))
    X, JX = v.joints_and_jacobian(free)
    eps = 1e-6
    for i in (6, 9, 12, 20):
        e = np.zeros(21)
        e[i] = eps
        fd = (v.joints(free + e) - v.joints(free - e)) / (2 * eps)
        np.testing.assert_allclose(JX[:, :, i], fd, atol=1e-6)


def test_simplified_poses_to_full(hand):
    p6 = np.array([10.0, -20.0, 400.0, 0.1, -0.2, 0.3])
    f6 = single_to_full(p6)
    assert f6.shape == (26,)
    np.testing.assert_array_equal(f6[:6], p6)
    assert not np.any(f6[6:])
    p9 = np.r_[p6, 0.7, 0.3, -0.2]
    f9 = glove_to_full(p9)
    np.testing.assert_array_equal(f9[:6], p6)
    for f in FINGERS:
        assert f9[PARAM_INDEX[f"{f}_mcp_flex"]] == 0.7
        assert f9[PARAM_INDEX[f"{f}_pip_flex"]] == 0.0
        assert f9[PARAM_INDEX[f"{f}_dip_flex"]] == 0.0
        assert f9[PARAM_INDEX[f"{f}_mcp_abd"]] == 0.0
    assert f9[PARAM_INDEX["thumb_cmc_flex"]] == 0.3
    assert f9[PARAM_INDEX["thumb_cmc_abd"]] == -0.2
    assert f9[PARAM_INDEX["thumb_mcp_flex"]] == 0.0
    # same global pose: the wrist lands in the same place in all three models
    glove, single, full = (HandModel.glove(hand), HandModel.single(hand), HandModel.full(hand))
    for m, p in ((glove, p9), (single, p6)):
        np.testing.assert_allclose(m.joints(p)[0], full.joints(f9)[0], atol=1e-12)
    # the glove's bent fingers and the full model's bent MCPs agree on the middle fingertip
    tip = 12  # middle_tip
    d = np.linalg.norm(glove.joints(p9)[tip] - full.joints(f9)[tip])
    assert d < 6.0  # mm (0.7 rad): the glove bends all fingers about one MCP line
    with pytest.raises(ValueError):
        glove_to_full(np.zeros(8))


@pytest.mark.parametrize("name", ["26", "21", "18", "9", "6"])
def test_compiled_projection_is_the_two_step_definition(name):
    """project = clip to min/max, then clip to the box the dependent limits imply there."""
    from handtrack.model.variants import make_variant

    v = make_variant(name, default_hand())
    rng = np.random.default_rng(11)
    for _ in range(300):
        x = v.from_full(v.model.zero_pose((0, 0, 400))) + rng.normal(0, 1.0, v.n_free)
        y = np.clip(x, v.lower_free, v.upper_free)
        if v.dependent is not None:
            lo, hi = v.dependent.bounds(v.to_full(y))
            lo, hi = v.coupling.implied_box(np.maximum(lo, v.minmax.lower),
                                            np.minimum(hi, v.minmax.upper))
            y = np.clip(y, lo, hi)
        np.testing.assert_allclose(v.project(x), y, rtol=0, atol=1e-15)
        assert v.satisfied(v.project(x), tol=1e-9)
