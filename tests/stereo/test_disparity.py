"""Disparity: NCC against a brute-force reference, sub-pixel shifts, Middlebury accuracy."""


import cv2
import numpy as np
import pytest
from shared_data import shared_data

from handtrack.stereo.disparity import (
    compute_disparity,
    disparity_ncc,
    disparity_sgbm,
    remove_speckles,
)


def reference_ncc(L, R, min_disp, num_disp, window, min_std, min_ncc, peak_ratio, lr_tol):
    """Straightforward NCC matching with the documented rules, in float64 numpy."""
    L = L.astype(np.float64)
    R = R.astype(np.float64)
    h, w = L.shape
    r = window // 2
    D = num_disp
    C = np.full((D, h, w), -2.0)  # -2: no valid match
    stdL = np.zeros((h, w))
    for y in range(r, h - r):
        for x in range(r, w - r):
            a = L[y - r:y + r + 1, x - r:x + r + 1].ravel()
            a0 = a - a.mean()
            stdL[y, x] = a.std()
            for k in range(D):
                xr = x - (min_disp + k)
                if xr - r < 0 or xr + r >= w:
                    continue
                b = R[y - r:y + r + 1, xr - r:xr + r + 1].ravel()
                b0 = b - b.mean()
                den = np.sqrt((a0 @ a0) * (b0 @ b0))
                C[k, y, x] = (a0 @ b0) / den if den > 0 else 0.0
    out = np.full((h, w), np.nan)
    for y in range(r, h - r):
        # right pixel's best match over all disparities
        rbest = np.full(w, -1)
        rval = np.full(w, -2.0)
        for k in range(D):
            for x in range(w):
                xr = x - (min_disp + k)
                if 0 <= xr < w and C[k, y, x] > rval[xr]:
                    rval[xr] = C[k, y, x]
                    rbest[xr] = min_disp + k
        for x in range(r, w - r):
            c = np.concatenate([[-2.0], C[:, y, x], [-2.0]])
            peaks = [k for k in range(1, D + 1)
                     if c[k] > -1.5 and c[k] > c[k - 1] and c[k] >= c[k + 1]]
            if not peaks:
                continue
            vals = sorted((c[k] for k in peaks), reverse=True)
            kb = max(peaks, key=lambda k: (c[k], -k))
            b = c[kb]
            if c[kb - 1] < -1.5 or c[kb + 1] < -1.5:  # end of the searched range
                continue
            if stdL[y, x] < min_std or b < min_ncc:
                continue
            if len(vals) > 1 and vals[1] > peak_ratio * b:
                continue
            d = min_disp + kb - 1
            xr = x - d
            if lr_tol >= 0 and (rbest[xr] < 0 or abs(rbest[xr] - d) > lr_tol):
                continue
            out[y, x] = d + 0.5 * (c[kb - 1] - c[kb + 1]) / (c[kb - 1] - 2 * b + c[kb + 1])
    return out


def textured_pair(h, w, disp, seed=0, noise=0.0, scales=(1.0, 2.5)):
    """A random texture and its copy shifted left by ``disp`` (float) pixels."""
    rng = np.random.default_rng(seed)
    big = np.zeros((h, w + 80), np.float32)
    for s in scales:
        n = cv2.GaussianBlur(rng.standard_normal((h, w + 80)).astype(np.float32), (0, 0), s)
        big += n / n.std()
    big = 128 + 40 * big / big.std()
    xs, ys = np.meshgrid(np.arange(w, dtype=np.float32), np.arange(h, dtype=np.float32))
    left = cv2.remap(big, xs + 40, ys, cv2.INTER_CUBIC)
    right = cv2.remap(big, xs + 40 + np.float32(disp), ys, cv2.INTER_CUBIC)
    if noise:
        left = left + rng.normal(0, noise, left.shape)
        right = right + rng.normal(0, noise, right.shape)
    clip = lambda a: np.clip(np.rint(a), 0, 255).astype(np.uint8)  # noqa: E731
    return clip(left), clip(right)


def test_ncc_matches_brute_force_reference():
    # a sloped scene, so that disparities vary, with noise, so that some matches fail
    rng = np.random.default_rng(5)
    h, w = 24, 56
    left, _ = textured_pair(h, w, 0.0, seed=1, noise=4.0)
    xs, ys = np.meshgrid(np.arange(w, dtype=np.float32), np.arange(h, dtype=np.float32))
    shift = (6.0 + 0.08 * xs + 0.1 * ys).astype(np.float32)
    right = cv2.remap(left, xs + shift, ys, cv2.INTER_LINEAR)
    right = np.clip(right + rng.normal(0, 3, right.shape), 0, 255).astype(np.uint8)
    left[5:14, 30:44] = 100  # an untextured patch
    kw = dict(window=5, min_std=2.0, min_ncc=0.3, peak_ratio=0.9, lr_tol=1)
    ours = disparity_ncc(left, right, 2, 14, speckle_size=0, **kw)
    ref = reference_ncc(left, right, 2, 14, **kw)
    both = np.isfinite(ours) & np.isfinite(ref)
    assert np.isfinite(ref).sum() > 300
    assert np.isnan(ref).sum() > 100
    # same decisions everywhere but (at most) a few float ties
    assert (np.isfinite(ours) != np.isfinite(ref)).sum() <= 3
    np.testing.assert_allclose(ours[both], ref[both], atol=2e-3)


@pytest.mark.parametrize("true_disp", [7.0, 12.3, 20.75])
def test_subpixel_shift_is_recovered(true_disp):
    left, right = textured_pair(60, 160, true_disp, seed=2)
    d = disparity_ncc(left, right, 0, 32, window=9)
    kept = np.isfinite(d)
    assert kept.mean() > 0.7
    assert np.median(np.abs(d[kept] - true_disp)) < 0.1
    assert np.mean(np.abs(d[kept] - true_disp) > 1) < 0.01
    s = disparity_sgbm(left, right, 0, 32, window=5)
    assert np.median(np.abs(s[np.isfinite(s)] - true_disp)) < 0.35  # SGBM locks to pixels more


def test_sgbm_matches_the_left_band_too():
    """OpenCV leaves the first min_disp + num_disp columns empty; the wrapper pads."""
    left, right = textured_pair(60, 200, 12.0, seed=8)
    d = disparity_sgbm(left, right, 0, 48)
    band = d[5:55, 16:48]  # x >= disparity: the match is inside the right image
    assert np.isfinite(band).mean() > 0.8
    assert np.nanmedian(np.abs(band - 12.0)) < 0.35
    assert np.all(np.isnan(d[:, :12]))  # x < disparity: no match can exist


@pytest.mark.parametrize("pad, empty", [(False, 48), (16, 32), (True, 12)])
def test_sgbm_pads_as_many_columns_as_asked(pad, empty):
    """A window of roi.py pads only a run-up: OpenCV then leaves num_disp - pad columns."""
    left, right = textured_pair(60, 200, 12.0, seed=8)
    d = disparity_sgbm(left, right, 0, 48, pad=pad)
    assert np.all(np.isnan(d[:, :empty]))
    assert np.isfinite(d[5:55, empty + 2:empty + 20]).mean() > 0.8
    assert np.nanmedian(np.abs(d[5:55, 60:] - 12.0)) < 0.35


def test_negative_disparities():
    left, right = textured_pair(60, 160, -9.4, seed=3)
    d = disparity_ncc(left, right, -20, 16, window=9)
    kept = np.isfinite(d)
    assert kept.mean() > 0.6
    assert np.median(np.abs(d[kept] + 9.4)) < 0.1


def test_untextured_and_ambiguous_windows_are_rejected():
    left, right = textured_pair(60, 200, 10.0, seed=4)
    left[20:40, 100:140] = 90
    right[20:40, 90:130] = 90
    # a periodic pattern with period 6: matches every 6 px of disparity
    xs = np.arange(200)
    stripes = (128 + 60 * np.sin(2 * np.pi * xs / 6.0)).astype(np.uint8)
    left[45:, :] = stripes
    right[45:, :] = np.roll(stripes, -10)
    d = disparity_ncc(left, right, 0, 32, window=7, speckle_size=0)
    assert np.all(np.isnan(d[24:36, 104:136]))  # flat: no texture
    assert np.isnan(d[49:56, 40:160]).mean() > 0.95  # ambiguous peaks
    assert np.isfinite(d[5:15, 40:180]).mean() > 0.8  # the rest is matched
    # without the ambiguity test the stripes are (wrongly or rightly) matched
    d_loose = disparity_ncc(left, right, 0, 32, window=7, speckle_size=0, peak_ratio=1.0)
    assert np.isfinite(d_loose[49:56, 40:160]).mean() > 0.5


def test_left_right_check_rejects_occlusions():
    # a foreground square at disparity 16 over a background at 4: the background
    # strip left of the square, hidden in the right image, must be rejected
    rng = np.random.default_rng(6)
    h, w = 80, 160
    bg = cv2.GaussianBlur(rng.uniform(0, 255, (h, w + 40)).astype(np.float32), (0, 0), 1.2)
    fg = cv2.GaussianBlur(rng.uniform(0, 255, (h, w + 40)).astype(np.float32), (0, 0), 1.2)
    xs, ys = np.meshgrid(np.arange(w, dtype=np.float32), np.arange(h, dtype=np.float32))
    left = cv2.remap(bg, xs + 20, ys, cv2.INTER_LINEAR)
    right = cv2.remap(bg, xs + 24, ys, cv2.INTER_LINEAR)
    sq = (slice(20, 60), slice(80, 120))
    left[sq] = fg[20:60, 80:120]
    right[20:60, 64:104] = fg[20:60, 80:120]
    left = cv2.normalize(left, None, 0, 255, cv2.NORM_MINMAX).astype(np.uint8)
    right = cv2.normalize(right, None, 0, 255, cv2.NORM_MINMAX).astype(np.uint8)
    d = disparity_ncc(left, right, 0, 24, window=7, speckle_size=0)
    d_nolr = disparity_ncc(left, right, 0, 24, window=7, speckle_size=0, lr_tol=-1)
    occluded = (slice(26, 54), slice(70, 78))  # hidden background, away from window overlap
    assert np.isnan(d[occluded]).mean() > 0.9
    assert np.isfinite(d_nolr[occluded]).mean() > 0.5
    assert np.nanmedian(np.abs(d[28:52, 88:112] - 16)) < 0.2
    assert np.nanmedian(np.abs(d[28:52, 20:60] - 4)) < 0.2


def test_remove_speckles_drops_small_blobs():
    d = np.full((50, 50), 10.0, np.float32)
    d[10:13, 10:13] = 30.0  # a 9-pixel island
    d[30:50, 30:50] = 20.0  # a big region
    out = remove_speckles(d, max_size=20, max_diff=1.0)
    assert np.all(np.isnan(out[10:13, 10:13]))
    assert np.all(out[30:50, 30:50] == 20.0)
    assert np.all(out[0:5, 0:50] == 10.0)


def test_dispatcher_and_errors():
    left, right = textured_pair(40, 100, 5.0, seed=7)
    a = compute_disparity(left, right, 0, 16, method="sgbm")
    b = disparity_sgbm(left, right, 0, 16)
    np.testing.assert_array_equal(np.isnan(a), np.isnan(b))
    np.testing.assert_array_equal(a[np.isfinite(a)], b[np.isfinite(b)])
    c = compute_disparity(left, right, 0, 16, method="ncc", window=7)
    np.testing.assert_array_equal(np.isnan(c), np.isnan(disparity_ncc(left, right, 0, 16, 7)))
    with pytest.raises(ValueError, match="method"):
        compute_disparity(left, right, 0, 16, method="census")
    with pytest.raises(ValueError, match="odd"):
        disparity_ncc(left, right, 0, 16, window=8)
    with pytest.raises(ValueError, match="shapes differ"):
        disparity_ncc(left, right[:, :50], 0, 16)


def _middlebury(name):
    folder = shared_data(f"middlebury-2003/{name}")
    left = cv2.imread(str(folder / "im2.png"), cv2.IMREAD_GRAYSCALE)
    right = cv2.imread(str(folder / "im6.png"), cv2.IMREAD_GRAYSCALE)
    gt = cv2.imread(str(folder / "disp2.pgm"), cv2.IMREAD_UNCHANGED).astype(np.float32) / 4.0
    gt[gt == 0] = np.nan
    return left, right, gt


def density_bad2(disp, gt):
    has = np.isfinite(gt)
    kept = has & np.isfinite(disp)
    return kept.sum() / has.sum(), float(np.mean(np.abs(disp[kept] - gt[kept]) > 2.0))


@pytest.mark.parametrize("name", ["teddy", "cones"])
def test_middlebury_2003_accuracy(name):
    left, right, gt = _middlebury(name)
    density, bad2 = density_bad2(disparity_ncc(left, right, 0, 64), gt)
    assert density >= 0.6
    assert bad2 <= 0.10
    # OpenCV's matcher on the same data, as a cross-check of the scoring
    density, bad2 = density_bad2(disparity_sgbm(left, right, 0, 64, window=5), gt)
    assert density >= 0.7
    assert bad2 <= 0.10


def test_middlebury_2014_motorcycle():
    skdata = pytest.importorskip("skimage.data")
    try:
        left, right, gt = skdata.stereo_motorcycle()
    except Exception as exc:  # pragma: no cover - the data could not be fetched
        pytest.skip(f"skimage's motorcycle pair is not available: {exc}")
    left = cv2.cvtColor(left, cv2.COLOR_RGB2GRAY)
    right = cv2.cvtColor(right, cv2.COLOR_RGB2GRAY)
    gt = np.where(np.isfinite(gt), gt, np.nan).astype(np.float32)
    density, bad2 = density_bad2(disparity_ncc(left, right, 0, 64), gt)
    # measured 0.77 / 0.066 (a harder, imperfectly rectified pair)
    assert density >= 0.65
    assert bad2 <= 0.10
