"""Voxel subsampling: per-voxel caps, fill, target counts."""

import numpy as np
import pytest

from handtrack.cloud.subsample import voxel_count, voxel_subsample


def uneven_cloud(rng, n=30000):
    """A dense blob in a sparse box, like a hand in front of a camera."""
    dense = rng.normal([0, 0, 500], [15, 15, 10], (n * 2 // 3, 3))
    sparse = rng.uniform([-150, -150, 400], [150, 150, 650], (n - len(dense), 3))
    return np.concatenate([dense, sparse])


def occupancy(points, voxel, origin):
    keys = np.floor((points - origin) / voxel).astype(np.int64)
    _, inv, counts = np.unique(keys, axis=0, return_inverse=True, return_counts=True)
    return inv.reshape(-1), counts


@pytest.mark.parametrize("per_voxel", [1, 3])
@pytest.mark.parametrize("target", [500, 4000])
def test_target_count_and_uniformity(per_voxel, target):
    pts = uneven_cloud(np.random.default_rng(0))
    idx, v = voxel_subsample(pts, target_count=target, per_voxel=per_voxel, return_voxel=True)
    assert abs(len(idx) - target) <= 0.1 * target
    assert np.all(np.diff(idx) > 0)
    origin = pts.min(axis=0)
    inv_all, counts_all = occupancy(pts, v, origin)
    # every occupied voxel keeps min(its points, per_voxel) points, no more
    kept_per_voxel = np.bincount(inv_all[idx], minlength=len(counts_all))
    np.testing.assert_array_equal(kept_per_voxel, np.minimum(counts_all, per_voxel))
    # far more uniform than the input: the dense blob no longer dominates
    in_blob = np.linalg.norm(pts[:, :2], axis=1) < 30
    assert in_blob[idx].mean() < 0.5 * in_blob.mean()


def test_fixed_voxel_matches_a_brute_force_count():
    pts = uneven_cloud(np.random.default_rng(1), 5000)
    for v in (2.0, 7.5, 40.0):
        _, counts = occupancy(pts, v, pts.min(axis=0))
        for k in (1, 2, 5):
            expect = int(np.minimum(counts, k).sum())
            assert voxel_count(pts, v, k) == expect
            assert len(voxel_subsample(pts, voxel_mm=v, per_voxel=k)) == expect


def test_random_choice_is_reproducible():
    pts = uneven_cloud(np.random.default_rng(2), 5000)
    a = voxel_subsample(pts, voxel_mm=10.0, rng=3)
    b = voxel_subsample(pts, voxel_mm=10.0, rng=3)
    c = voxel_subsample(pts, voxel_mm=10.0, rng=4)
    np.testing.assert_array_equal(a, b)
    assert len(a) == len(c) and not np.array_equal(a, c)


def test_edge_cases():
    pts = np.random.default_rng(3).uniform(0, 10, (100, 3))
    np.testing.assert_array_equal(voxel_subsample(pts, target_count=100), np.arange(100))
    np.testing.assert_array_equal(voxel_subsample(pts, target_count=1000), np.arange(100))
    assert len(voxel_subsample(pts, target_count=1)) == 1
    assert len(voxel_subsample(np.zeros((0, 3)), target_count=10)) == 0
    # duplicates can never be split: the count stops at the distinct points
    dup = np.repeat(pts[:10], 20, axis=0)
    assert len(voxel_subsample(dup, target_count=100)) == 10
    with pytest.raises(ValueError, match="exactly one"):
        voxel_subsample(pts)
    with pytest.raises(ValueError, match="exactly one"):
        voxel_subsample(pts, target_count=10, voxel_mm=1.0)
    with pytest.raises(ValueError, match=r"\(N, 3\)"):
        voxel_subsample(np.zeros((5, 2)), voxel_mm=1.0)


def test_spatial_subset_does_not_depend_on_the_order_of_the_cloud():
    from handtrack.cloud.subsample import spatial_subset

    rng = np.random.default_rng(0)
    P = rng.normal(0, 30, (20000, 3))
    idx = spatial_subset(P, 3000)
    assert len(idx) == 3000 and np.all(np.diff(idx) > 0)
    perm = rng.permutation(len(P))
    j = spatial_subset(P[perm], 3000)
    np.testing.assert_array_equal(np.sort(perm[j]), idx)  # the same points
    # a cloud with some points removed keeps the others' choice: a crop and the whole view
    keep = rng.random(len(P)) > 0.02
    sub = np.flatnonzero(keep)[spatial_subset(P[keep], 2940)]
    assert len(np.intersect1d(sub, idx)) > 0.97 * 2940
    # ordered: the same points in key order, whatever the input order
    a = P[spatial_subset(P, 3000, ordered=True)]
    b = P[perm][spatial_subset(P[perm], 3000, ordered=True)]
    np.testing.assert_array_equal(a, b)
    # unbiased: the subset's mean and spread are the cloud's
    np.testing.assert_allclose(P[idx].mean(axis=0), P.mean(axis=0), atol=1.5)
    np.testing.assert_allclose(P[idx].std(axis=0), P.std(axis=0), rtol=0.05)
    # another seed, another subset
    assert len(np.intersect1d(spatial_subset(P, 3000, seed=1), idx)) < 0.3 * 3000
