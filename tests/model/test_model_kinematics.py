"""Forward kinematics of the hand model: rest pose, rigid bones, flexion, mirroring, Jacobians."""

import numpy as np
import pytest

from handtrack.io.hand_file import default_hand
from handtrack.model.hand import FINGERS, JOINT_INDEX
from handtrack.model.hand_model import HandModel
from handtrack.model.kernels import rotvec_to_matrix_and_jacobian
from handtrack.model.skeleton import PARAM_INDEX

RNG = np.random.default_rng(11)
S = np.diag([1.0, 1.0, -1.0])
CHAINS = [["wrist", "thumb_cmc", "thumb_mcp", "thumb_ip", "thumb_tip"]] + [
    ["wrist", f"{f}_mcp", f"{f}_pip", f"{f}_dip", f"{f}_tip"] for f in FINGERS]
PALM = ["wrist", "thumb_cmc"] + [f"{f}_mcp" for f in FINGERS]


@pytest.fixture(scope="module")
def right():
    return HandModel.full(default_hand("right"))


@pytest.fixture(scope="module")
def left():
    return HandModel.full(default_hand("left"))


def random_pose(model, rng, spread=1.0):
    a = model.zero_pose(translation=rng.uniform(-100, 100, 3) + [0, 0, 400],
                        rotvec=rng.normal(size=3) * 0.8)
    lo, hi = model.lower[6:], model.upper[6:]
    a[6:] = lo + (hi - lo) * rng.uniform(0.5 - spread / 2, 0.5 + spread / 2, lo.shape)
    return a


def rot(rv):
    R, _ = rotvec_to_matrix_and_jacobian(np.asarray(rv, dtype=float))
    return R


def test_zero_pose_reproduces_the_rest_joints(right):
    hand = default_hand()
    np.testing.assert_allclose(right.joints(right.zero_pose()), hand.rest_joints, atol=1e-12,
                               rtol=0)


def test_global_pose_is_a_rigid_motion(right):
    t = np.array([12.0, -30.0, 410.0])
    rv = np.array([0.3, -1.1, 0.6])
    X = right.joints(right.zero_pose(translation=t, rotvec=rv))
    np.testing.assert_allclose(X, t + default_hand().rest_joints @ rot(rv).T, atol=1e-10)


def test_bone_lengths_are_preserved(right):
    rest = default_hand().rest_joints
    for _ in range(10):
        X = right.joints(random_pose(right, RNG))
        for chain in CHAINS:
            idx = [JOINT_INDEX[n] for n in chain]
            np.testing.assert_allclose(np.linalg.norm(np.diff(X[idx], axis=0), axis=1),
                                       np.linalg.norm(np.diff(rest[idx], axis=0), axis=1),
                                       atol=1e-10)
        # the palm is rigid: every distance between its joints is kept
        idx = [JOINT_INDEX[n] for n in PALM]
        Dx = np.linalg.norm(X[idx, None] - X[None, idx], axis=2)
        Dr = np.linalg.norm(rest[idx, None] - rest[None, idx], axis=2)
        np.testing.assert_allclose(Dx, Dr, atol=1e-10)


@pytest.mark.parametrize("param", [
    "thumb_cmc_flex", "thumb_mcp_flex", "thumb_ip_flex",
    *[f"{f}_{j}_flex" for f in FINGERS for j in ("mcp", "pip", "dip")]])
@pytest.mark.parametrize("side", ["right", "left"])
def test_flexion_moves_the_fingertip_toward_the_palm(right, left, param, side):
    model = right if side == "right" else left
    finger = param.split("_")[0]
    tip = JOINT_INDEX[f"{finger}_tip"]
    a = model.zero_pose()
    z0 = model.joints(a)[tip]
    a[PARAM_INDEX[param]] = 0.4
    z1 = model.joints(a)[tip]
    # into the hand frame: x_hand = S R^T (X - t) with t = 0, R = I; S = I for a right hand
    M = S if side == "left" else np.eye(3)
    dz = (M @ (z1 - z0))[2]
    assert dz < -1.0  # mm, toward the palm
    # abduction moves the fingertip toward the thumb (+y)
    if finger != "thumb":
        b = model.zero_pose()
        b[PARAM_INDEX[f"{finger}_mcp_abd"]] = 0.2
        assert model.joints(b)[tip][1] - z0[1] > 1.0


def test_left_hand_is_the_mirror_of_the_right(right, left):
    rest = default_hand().rest_joints
    np.testing.assert_allclose(left.joints(left.zero_pose()), rest @ S, atol=1e-12)
    for _ in range(5):
        a = random_pose(right, RNG)
        R = rot(a[3:6])
        t = a[:3]
        # X_left = t + R S x, X_right = t + R x for the same hand-frame pose x
        expected = t + (right.joints(a) - t) @ R @ S @ R.T
        np.testing.assert_allclose(left.joints(a), expected, atol=1e-9)
        # and the ellipsoids too
        Cl, _, _ = left.ellipsoids(a)
        Cr, _, _ = right.ellipsoids(a)
        np.testing.assert_allclose(Cl, t + (Cr - t) @ R @ S @ R.T, atol=1e-9)


@pytest.mark.parametrize("side", ["right", "left"])
@pytest.mark.parametrize("kind", ["full", "glove", "single"])
def test_joint_jacobian_matches_finite_differences(kind, side):
    model = getattr(HandModel, kind)(default_hand(side))
    eps = 1e-6
    for _ in range(3):
        a = random_pose(model, RNG)
        X, J = model.joints_and_jacobian(a)
        assert J.shape == (21, 3, model.n_params)
        fd = np.empty_like(J)
        for k in range(model.n_params):
            e = np.zeros(model.n_params)
            e[k] = eps
            fd[:, :, k] = (model.joints(a + e) - model.joints(a - e)) / (2 * eps)
        scale = np.abs(fd).max()
        assert np.abs(J - fd).max() < 1e-7 * scale


def test_attach_round_trip_and_rigid_motion(right):
    a = random_pose(right, RNG, spread=0.6)
    C, _, H = right.ellipsoids(a)
    pts = C[RNG.integers(0, 16, 200)] + RNG.normal(scale=6.0, size=(200, 3))
    local, bones = right.attach(pts, a)
    np.testing.assert_allclose(right.attached_points(local, bones, a), pts, atol=1e-10)
    # bones are those of the closest ellipsoids
    np.testing.assert_array_equal(bones, right.arch.ell_bone[right.closest_ellipsoid(pts, a)])
    # at another pose each point keeps its distance to its bone's joints
    a2 = random_pose(right, RNG, spread=0.6)
    Y, JY = right.attached_points(local, bones, a2, jacobian=True)
    for st, P in ((right.pose(a), pts), (right.pose(a2), Y)):
        d = np.linalg.norm(P - st.cb[bones], axis=1)
        np.testing.assert_allclose(d, np.linalg.norm(local - right.arch.bone_origin[bones],
                                                     axis=1), atol=1e-9)
    # and its Jacobian is the finite difference of its position
    eps = 1e-6
    for k in range(26):
        e = np.zeros(26)
        e[k] = eps
        fd = (right.attached_points(local, bones, a2 + e)
              - right.attached_points(local, bones, a2 - e)) / (2 * eps)
        np.testing.assert_allclose(JY[:, :, k], fd, atol=2e-7 * max(1.0, np.abs(fd).max()))


@pytest.mark.parametrize("finger", ["index", "middle", "ring", "little"])
@pytest.mark.parametrize("flex", [0.0, 0.5])
def test_a_bent_finger_stays_joined_to_the_palm(finger, flex):
    """The surface is one piece from the palm into the proximal phalanx (no gap at the knuckle)."""
    model = HandModel.full(default_hand())
    a = model.zero_pose()
    a[PARAM_INDEX[f"{finger}_mcp_flex"]] = flex
    J = model.joints(a)
    mcp, pip = J[JOINT_INDEX[f"{finger}_mcp"]], J[JOINT_INDEX[f"{finger}_pip"]]
    start = mcp - np.array([15.0, 0.0, 0.0])  # inside the palm
    path = start + np.outer(np.linspace(0.0, 1.0, 200), (mcp + pip) / 2 - start)
    assert model.distance(path, a).max() < 0.0
