"""The sensor's image border: the model's surface outside a depth camera's image is not
asked for by E2 (a hand partly out of view has no points there)."""

from __future__ import annotations

import dataclasses

import numpy as np

from handtrack.camera.camera import Camera
from handtrack.cloud.ply import read_cloud
from handtrack.fit.energy import in_view, visible_samples
from handtrack.fit.frame import model_surface_samples
from handtrack.io.depth_images import DepthCamera, read_depth_camera
from handtrack.io.hand_file import default_hand
from handtrack.io.joints import read_joints
from handtrack.io.sequence import read_sequence
from handtrack.model.hand import JOINT_INDEX
from handtrack.model.variants import make_variant
from handtrack.pipeline import CloudSource, SequenceSource, track
from handtrack.synth.synthesize import synthesize

TIPS = [JOINT_INDEX[f"{f}_tip"] for f in ("index", "middle", "ring", "little")]


def test_in_view_against_the_cameras_projection():
    rng = np.random.default_rng(0)
    R, _ = np.linalg.qr(rng.normal(size=(3, 3)))
    R *= np.sign(np.linalg.det(R))
    cam = Camera(K=[[300.0, 0, 161.0], [0, 310.0, 118.0], [0, 0, 1]], dist=np.zeros(5), R=R,
                 T=[10.0, -20.0, 400.0], image_size=(320, 240))
    X = cam.center + rng.normal(size=(4000, 3)) * 250.0
    uv = cam.project(X)
    z = (X @ cam.R.T + cam.T)[:, 2]
    want = (z > 0) & np.all(uv >= -0.5, axis=1) & (uv[:, 0] <= 319.5) & (uv[:, 1] <= 239.5)
    got = in_view(cam, X)
    assert 200 < want.sum() < 3800
    np.testing.assert_array_equal(got, want)
    # a DepthCamera (fx, fy, cx, cy, width, height) is the same pinhole
    dc = DepthCamera(fx=300.0, fy=310.0, cx=161.0, cy=118.0, width=320, height=240, R=R,
                     T=[10.0, -20.0, 400.0])
    np.testing.assert_array_equal(in_view(dc, X), want)
    assert not in_view(cam, X, margin_px=-50).sum() > got.sum()


def test_e2_leaves_out_the_model_outside_the_image():
    v = make_variant("26", default_hand())
    a = np.zeros(26)
    a[2] = 450.0     # the hand 450 mm in front of the camera at the origin
    smp = model_surface_samples(v.model, a, 3.0, 1500)
    cam = DepthCamera(fx=300.0, fy=300.0, cx=160.0, cy=120.0, width=320, height=240)
    full = visible_samples(v.model, a, smp, (0.0, 0.0, 0.0), "normal")
    X = v.model.attached_points(smp.local, smp.bones, a)
    u = X[full, 0] / X[full, 2] * 300.0
    # a camera whose image's right edge crosses the hand: half its samples outside
    cut = dataclasses.replace(cam, cx=319.5 - float(np.median(u)))
    part = visible_samples(v.model, a, smp, (0.0, 0.0, 0.0), "normal", frustum=cut)
    inside = in_view(cut, X, margin_px=-4.0)
    np.testing.assert_array_equal(part, full & inside)
    assert 0.3 < part.sum() / full.sum() < 0.7
    # every sample in a wide image counts as before
    wide = dataclasses.replace(cam, fx=30.0, fy=30.0)
    np.testing.assert_array_equal(
        visible_samples(v.model, a, smp, (0.0, 0.0, 0.0), "normal", frustum=wide), full)


def test_fingers_leaving_the_image_are_not_folded(tmp_path):
    seq = synthesize(tmp_path / "s", "open_close", 8, seed=3, images=False, clouds=True,
                     progress=False)
    s = read_sequence(seq)
    cam = read_depth_camera(s)   # the synthesiser writes its sensor's block
    src = SequenceSource(seq, "clouds")
    assert src.frustum is not None and src.frustum.width == cam.width
    _, gt, _ = read_joints(seq / "ground_truth.csv")
    # the same clouds seen by a camera whose image stops above the open hand's DIPs
    cut = dataclasses.replace(cam, cy=cam.cy - 75.0, height=cam.height - 75)
    clouds = []
    for f in range(8):
        P, C = read_cloud(seq / "clouds" / f"{f:06d}.ply")
        k = in_view(cut, P)
        clouds.append((P[k], C[k]))
    err = {}
    for name, fr in (("frustum", cut), ("none", None)):
        source = CloudSource(clouds, viewpoint=cam.center, frustum=fr)
        J = np.array([r.joints for r in track(source, hand=s.read_hand(), online_size=False)])
        err[name] = float(np.linalg.norm(J - gt, axis=2)[:, TIPS].mean())
    # measured: fingertips 2.9 mm with the image's border, 8.7 without (folded toward
    # the visible cloud; 6.0 and 11.0 with E2's points drawn at random before)
    assert err["frustum"] < 4.0 and err["none"] > 8.0, err
