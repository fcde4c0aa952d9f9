"""Skin ellipse in (r, g): learning, classification, default, file format, command."""

import math

import cv2
import numpy as np
import pytest
from click.testing import CliRunner

from handtrack.cli import main
from handtrack.cloud.skin import (
    DEFAULT_SKIN,
    REFERENCE_SKIN_TONES,
    SkinEllipse,
    learn_skin,
    read_skin,
    skin_mask,
    write_skin,
)
from handtrack.errors import InputError

SKIN_BASES = [(225, 172, 150), (190, 130, 100), (140, 90, 65), (95, 62, 45)]  # light .. dark
NON_SKIN = [(60, 110, 60), (70, 90, 160), (128, 128, 128), (230, 230, 235), (40, 40, 45),
            (200, 200, 60), (150, 60, 170), (60, 160, 170), (210, 40, 40)]


def skin_patch(rng, base, n=64):
    """A patch of skin: one skin colour under brightness changes and sensor noise."""
    gain = rng.uniform(0.6, 1.15, (n, n, 1))
    img = np.asarray(base, float) * gain + rng.normal(0, 4.0, (n, n, 3))
    return np.clip(img, 0, 255).astype(np.uint8)


def synthetic_images(rng):
    """Images made of skin and non-skin patches, with the skin mask."""
    images, masks = [], []
    for _ in range(2):
        tiles, mtiles = [], []
        for base in SKIN_BASES:
            tiles.append(skin_patch(rng, base))
            mtiles.append(np.ones((64, 64), bool))
        for base in NON_SKIN[:4]:
            tiles.append(skin_patch(rng, base))
            mtiles.append(np.zeros((64, 64), bool))
        images.append(np.concatenate(tiles, axis=1))
        masks.append(np.concatenate(mtiles, axis=1))
    return images, masks


def test_learnt_ellipse_separates_skin_from_other_colours():
    rng = np.random.default_rng(0)
    images, masks = synthetic_images(rng)
    ellipse = learn_skin(images, masks)
    # fresh patches, not those it learnt from
    skin = np.concatenate([skin_patch(rng, b).reshape(-1, 3) for b in SKIN_BASES])
    other = np.concatenate([skin_patch(rng, b).reshape(-1, 3) for b in NON_SKIN])
    assert skin_mask(skin, ellipse).mean() > 0.95
    assert skin_mask(other, ellipse).mean() < 0.05
    assert ellipse(skin).mean() == skin_mask(skin, ellipse).mean()  # a ColourFilter
    # a smaller ellipse keeps fewer skin pixels, a larger one more
    assert skin_mask(skin, ellipse, scale=1.0).mean() < 0.6
    assert skin_mask(skin, ellipse.with_scale(6.0)).mean() >= skin_mask(skin, ellipse).mean()


def test_learn_recovers_mean_and_covariance():
    rng = np.random.default_rng(1)
    mean = np.array([0.45, 0.31])
    a = 0.3
    U = np.array([[math.cos(a), -math.sin(a)], [math.sin(a), math.cos(a)]])
    cov = U @ np.diag([0.03**2, 0.008**2]) @ U.T
    rg = rng.multivariate_normal(mean, cov, 200000)
    total = rng.uniform(200, 600, len(rg))
    rgb = np.stack([rg[:, 0], rg[:, 1], 1 - rg.sum(axis=1)], axis=1) * total[:, None]
    ellipse = learn_skin([rgb.reshape(400, 500, 3)], [np.ones((400, 500), bool)])
    np.testing.assert_allclose(ellipse.centre, mean, atol=2e-4)
    np.testing.assert_allclose(ellipse.axes, [0.03, 0.008], rtol=0.02)
    assert ellipse.angle == pytest.approx(a, abs=0.01)
    np.testing.assert_allclose(ellipse.covariance, np.cov(rg.T), rtol=1e-9, atol=1e-15)
    np.testing.assert_allclose(ellipse.covariance, cov, rtol=0.02, atol=2e-6)
    # Mahalanobis distance is the textbook one
    d = ellipse.mahalanobis(rg[:100, 0], rg[:100, 1])
    diff = rg[:100] - ellipse.centre
    ref = np.sqrt(np.einsum("ni,ij,nj->n", diff, np.linalg.inv(ellipse.covariance), diff))
    np.testing.assert_allclose(d, ref, rtol=1e-9)
    # a 2D Gaussian has 1 - exp(-k^2 / 2) of its mass within radius k
    inside = (d <= 2.0).mean()
    assert inside == pytest.approx(1 - math.exp(-2.0), abs=0.12)


def test_learn_skin_input_errors():
    img = np.zeros((4, 4, 3), np.uint8)
    with pytest.raises(InputError, match="2 images but 1 masks"):
        learn_skin([img, img], [np.ones((4, 4), bool)])
    with pytest.raises(InputError, match="mask is 3x4"):
        learn_skin([img], [np.ones((4, 3), bool)])
    with pytest.raises(InputError, match="usable skin pixels"):
        learn_skin([img], [np.ones((4, 4), bool)])  # all black


def test_default_skin_is_the_documented_fit_of_the_reference_tones():
    c = REFERENCE_SKIN_TONES.astype(float)
    rg = c[:, :2] / c.sum(axis=1, keepdims=True)
    np.testing.assert_allclose(DEFAULT_SKIN.centre, rg.mean(axis=0), atol=1e-12)
    np.testing.assert_allclose(DEFAULT_SKIN.covariance, np.cov(rg.T), atol=1e-12)
    assert np.all(DEFAULT_SKIN(REFERENCE_SKIN_TONES))
    # greys, black, white, and colours far from skin are rejected
    greys = np.array([(0, 0, 0), (255, 255, 255), (128, 128, 128), (60, 60, 60), (200, 201, 199)])
    assert not np.any(DEFAULT_SKIN(greys))
    assert not np.any(DEFAULT_SKIN(np.array(NON_SKIN)))


def test_write_read_round_trip(tmp_path):
    e = SkinEllipse((0.41, 0.32), (0.03, 0.01), -0.2, 2.5, 0.01)
    path = tmp_path / "skin.yaml"
    write_skin(e, path)
    text = path.read_text()
    assert text.count("format: handtrack-skin/1") == 1
    assert read_skin(path) == e
    assert [p.name for p in tmp_path.iterdir()] == ["skin.yaml"]  # no temporary left


@pytest.mark.parametrize("content, field, message", [
    ("format: handtrack-hand/1\n", "format", "handtrack-skin/1"),
    ("format: handtrack-skin/1\naxes: [0.1, 0.1]\nangle: 0\nscale: 2\n", "centre", "missing"),
    ("format: handtrack-skin/1\ncentre: [0.4]\naxes: [0.1, 0.1]\nangle: 0\nscale: 2\n",
     "centre", "list of 2"),
    ("format: handtrack-skin/1\ncentre: [0.4, 0.3]\naxes: [0.1, -1]\nangle: 0\nscale: 2\n",
     "axes", "positive"),
    ("format: handtrack-skin/1\ncentre: [0.4, 0.3]\naxes: [0.1, 0.1]\nangle: x\nscale: 2\n",
     "angle", "finite number"),
    ("format: handtrack-skin/1\ncentre: [0.4, 0.3]\naxes: [0.1, 0.1]\nangle: 0\nscale: 0\n",
     "scale", "positive"),
    ("format: [handtrack-skin/1\n", None, "not valid YAML"),
    ("- 1\n- 2\n", None, "mapping"),
])
def test_bad_files_raise_one_line(tmp_path, content, field, message):
    path = tmp_path / "skin.yaml"
    path.write_text(content)
    with pytest.raises(InputError) as err:
        read_skin(path)
    text = str(err.value)
    assert "\n" not in text and str(path) in text and message in text
    assert err.value.field == field


def test_missing_file(tmp_path):
    with pytest.raises(InputError, match="no such file"):
        read_skin(tmp_path / "nope.yaml")


def test_skin_command(tmp_path):
    rng = np.random.default_rng(2)
    images, masks = synthetic_images(rng)
    (tmp_path / "I").mkdir()
    (tmp_path / "M").mkdir()
    for i, (img, m) in enumerate(zip(images, masks, strict=True)):
        cv2.imwrite(str(tmp_path / "I" / f"{i:02d}.png"), cv2.cvtColor(img, cv2.COLOR_RGB2BGR))
        cv2.imwrite(str(tmp_path / "M" / f"{i:02d}.png"), m.astype(np.uint8) * 255)
    out = tmp_path / "skin.yaml"
    runner = CliRunner()
    res = runner.invoke(main, ["skin", "--images", str(tmp_path / "I" / "*.png"),
                               "--masks", str(tmp_path / "M" / "*.png"), "--out", str(out)])
    assert res.exit_code == 0, res.output
    learnt = read_skin(out)
    ref = learn_skin(images, masks)
    np.testing.assert_allclose(learnt.centre, ref.centre, atol=1e-9)
    np.testing.assert_allclose(learnt.axes, ref.axes, rtol=1e-6)
    # one mask fewer than images: one line, status 2
    (tmp_path / "M" / "01.png").unlink()
    res = runner.invoke(main, ["skin", "--images", str(tmp_path / "I" / "*.png"),
                               "--masks", str(tmp_path / "M" / "*.png"), "--out", str(out)])
    assert res.exit_code == 2
    assert "2 images but 1 masks" in res.output and res.output.count("\n") == 1
    # nothing matches
    res = runner.invoke(main, ["skin", "--images", str(tmp_path / "X" / "*.png"),
                               "--masks", str(tmp_path / "M" / "*.png"), "--out", str(out)])
    assert res.exit_code == 2 and "no file matches" in res.output
    # a file that is not an image
    (tmp_path / "M" / "01.png").write_text("not a png")
    res = runner.invoke(main, ["skin", "--images", str(tmp_path / "I" / "*.png"),
                               "--masks", str(tmp_path / "M" / "*.png"), "--out", str(out)])
    assert res.exit_code == 2 and "cannot read this mask" in res.output


def test_skin_command_learns_from_raw_mosaics_as_the_stereo_demosaics_them(tmp_path):
    from handtrack.imaging.bayer import demosaic
    from handtrack.stereo import scene
    from handtrack.stereo.sequence import RIG_SGBM_DEMOSAIC

    rng = np.random.default_rng(3)
    images, masks = synthetic_images(rng)
    (tmp_path / "I").mkdir()
    (tmp_path / "M").mkdir()
    raws = [scene.mosaic(img, "GRBG") for img in images]
    for i, (raw, m) in enumerate(zip(raws, masks, strict=True)):
        cv2.imwrite(str(tmp_path / "I" / f"{i:02d}.png"), raw)
        cv2.imwrite(str(tmp_path / "M" / f"{i:02d}.png"), m.astype(np.uint8) * 255)
    out = tmp_path / "skin.yaml"
    args = ["skin", "--images", str(tmp_path / "I" / "*.png"), "--masks",
            str(tmp_path / "M" / "*.png"), "--out", str(out)]
    res = CliRunner().invoke(main, [*args, "--bayer", "grbg"])
    assert res.exit_code == 0, res.output
    learnt = read_skin(out)
    ref = learn_skin([demosaic(r, "GRBG", RIG_SGBM_DEMOSAIC) for r in raws], masks)
    np.testing.assert_allclose(learnt.centre, ref.centre, atol=1e-9)
    np.testing.assert_allclose(learnt.axes, ref.axes, rtol=1e-6)
    # the same mosaics read as colour images are grey: no skin ellipse of theirs is this one
    res = CliRunner().invoke(main, args)
    assert res.exit_code == 0 and abs(read_skin(out).centre[0] - ref.centre[0]) > 0.02
    # a colour image given as a mosaic: one line naming it
    cv2.imwrite(str(tmp_path / "I" / "00.png"), cv2.cvtColor(images[0], cv2.COLOR_RGB2BGR))
    res = CliRunner().invoke(main, [*args, "--bayer", "RGGB"])
    assert res.exit_code == 2 and res.output.count("\n") == 1
    assert "00.png" in res.output and "not a raw RGGB mosaic" in res.output
