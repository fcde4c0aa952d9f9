"""The ``handtrack`` command.

Each subcommand is a thin wrapper: it parses options, calls the library and
prints. Bad input (:class:`handtrack.errors.InputError`) becomes one line on
stderr and exit status 2.
"""

from __future__ import annotations

import sys

import click

from handtrack.errors import InputError


class _Group(click.Group):
    """A click group that turns errors into one line: InputError -> exit status 2, any
    other exception -> exit status 1 (``--debug`` or ``HANDTRACK_DEBUG=1``: the traceback)."""

    def invoke(self, ctx):
        try:
            return super().invoke(ctx)
        except InputError as exc:
            click.echo(f"handtrack: error: {exc}", err=True)
            ctx.exit(2)
        except (click.exceptions.ClickException, click.exceptions.Exit,
                click.exceptions.Abort):
            raise
        except KeyboardInterrupt:
            click.echo("handtrack: interrupted", err=True)
            ctx.exit(130)
        except Exception as exc:
            if _debug(ctx):
                raise
            msg = str(exc).strip().splitlines()[0] if str(exc).strip() else ""
            click.echo(f"handtrack: error: {type(exc).__name__}"
                       f"{': ' + msg if msg else ''} (for the traceback: handtrack --debug ..., "
                       "or HANDTRACK_DEBUG=1)", err=True)
            ctx.exit(1)


def _debug(ctx) -> bool:
    import os

    return bool((ctx.obj or {}).get("debug")) or os.environ.get("HANDTRACK_DEBUG", "") not in (
        "", "0")


def _first_run_note() -> None:
    """Say once, before the work, that the numba kernels are being compiled."""
    from handtrack.progress import compile_notice

    note = compile_notice()
    if note:
        click.echo(note, err=True)


@click.group(cls=_Group, context_settings={"help_option_names": ["-h", "--help"]})
@click.version_option(package_name="handtrack")
@click.option("--debug", is_flag=True, help="Show the traceback of an unexpected error.")
@click.pass_context
def main(ctx, debug):
    """Markerless 3D tracking of a hand's posture and gesture."""
    ctx.obj = {"debug": debug}


# Subcommands are added below, one block each, in the order of the data's path.


@main.command()
@click.option("--left", metavar="GLOB", help="Left camera's images (quote the pattern).")
@click.option("--right", metavar="GLOB", help="Right camera's images, same order as --left.")
@click.option("--images", metavar="GLOB", help="One camera's images, to calibrate it alone.")
@click.option("--board", default="9x6", show_default=True, metavar="COLSxROWS",
              help="Inner corners of the chessboard.")
@click.option("--square", type=float, required=True, metavar="MM",
              help="Side of a square of the board (mm).")
@click.option("--out", type=click.Path(dir_okay=False), required=True, metavar="FILE.yaml",
              help="Where to write the cameras (a sequence.yaml `cameras:` block).")
@click.option("--fix-intrinsic", is_flag=True,
              help="Stereo: keep the mono intrinsics in the joint step (default: refine them).")
def calibrate(left, right, images, board, square, out, fix_intrinsic):
    """Calibrate one camera or a stereo pair from views of a chessboard.

    Prints the RMS reprojection error of each step and the views where the
    board was not found (skipped), and writes the cameras (cam0 = left, the
    world frame; cam1 = right; lengths in mm) as the `cameras:` block of
    sequence.yaml.

    \b
    handtrack calibrate --left 'L/*.jpg' --right 'R/*.jpg' --square 24 --out rig.yaml
    handtrack calibrate --images 'C/*.png' --board 9x6 --square 24 --out cam.yaml
    """
    import glob
    import re
    import time
    from pathlib import Path

    import numpy as np
    import yaml

    from handtrack.camera.calibration import calibrate_mono, calibrate_stereo
    from handtrack.io.atomic import atomic_write_text
    from handtrack.io.opencv_yaml import cameras_to_yaml_dict

    m = re.fullmatch(r"\s*(\d+)\s*[xX]\s*(\d+)\s*", board)
    if not m or min(int(m[1]), int(m[2])) < 2:
        raise InputError(f"must be COLSxROWS inner corners, both >= 2 (like 9x6), got {board!r}",
                         None, "--board")
    board_t = (int(m[1]), int(m[2]))
    if not square > 0:
        raise InputError(f"must be a positive size in mm, got {square}", None, "--square")
    if images is not None and (left is not None or right is not None):
        raise InputError("give either --images or --left and --right, not both")
    if images is None and (left is None or right is None):
        raise InputError("give --left and --right (a stereo pair) or --images (one camera)")
    out = Path(out)
    if not out.parent.is_dir():
        raise InputError("the folder does not exist", out.parent, "--out")

    def files(pattern, option):
        found = sorted(glob.glob(pattern))
        if not found:
            raise InputError(f"no files match {pattern!r}", None, option)
        return found

    tty = sys.stdout.isatty()

    def progress(done, total):
        if tty:
            click.echo(f"\rcorners: {done}/{total} images", nl=done == total, err=True)

    t0 = time.perf_counter()
    if images is not None:
        names = files(images, "--images")
        cam, rms_mono, used, skipped = calibrate_mono(names, board_t, square, progress=progress)
        cams = [cam]
        click.echo(f"board found in {len(used)} of {len(names)} images")
        click.echo(f"cam0: RMS reprojection error {rms_mono:.4f} px")
        skipped_txt = [f"{Path(names[k]).name} (no board)" for k in skipped]
        rms = {"cam0": rms_mono}
    else:
        lnames, rnames = files(left, "--left"), files(right, "--right")
        if len(lnames) != len(rnames):
            raise InputError(f"{len(lnames)} left images but {len(rnames)} right images",
                             None, "--right")
        cam_l, cam_r, rms_d, used, skipped = calibrate_stereo(
            lnames, rnames, board_t, square, fix_intrinsic=fix_intrinsic, progress=progress)
        cams = [cam_l, cam_r]
        click.echo(f"board found in both images of {len(used)} of {len(lnames)} pairs")
        click.echo(f"cam0 (left) alone:  RMS reprojection error {rms_d['left']:.4f} px")
        click.echo(f"cam1 (right) alone: RMS reprojection error {rms_d['right']:.4f} px")
        click.echo(f"stereo:             RMS reprojection error {rms_d['stereo']:.4f} px, "
                   f"baseline {np.linalg.norm(cam_r.T):.2f} mm")
        skipped_txt = [f"{Path(lnames[k]).name} + {Path(rnames[k]).name} "
                       f"(no board in {which})" for k, which in skipped]
        rms = {"cam0": rms_d["left"], "cam1": rms_d["right"], "stereo": rms_d["stereo"]}
    click.echo("skipped: " + (", ".join(skipped_txt) if skipped_txt else "none"))

    class _Dumper(yaml.SafeDumper):
        pass

    _Dumper.add_representer(
        list, lambda d, v: d.represent_sequence("tag:yaml.org,2002:seq", v, flow_style=True))
    doc = {
        "units": "mm",
        "cameras": cameras_to_yaml_dict(cams),
        "calibration": {
            "board": list(board_t),
            "square_mm": float(square),
            "rms_px": {k: float(v) for k, v in rms.items()},
            "views_used": len(used),
            "skipped": skipped_txt,
        },
    }
    text = ("# handtrack calibrate: copy the cameras block into sequence.yaml\n"
            + yaml.dump(doc, Dumper=_Dumper, sort_keys=False, width=1000))
    atomic_write_text(out, text)
    click.echo(f"wrote {out} ({time.perf_counter() - t0:.1f} s)")


@main.command()
@click.argument("seq", type=click.Path(path_type=str))
def info(seq):
    """Check every file of a sequence and print a summary.

    SEQ is a sequence folder (or its sequence.yaml). Reads sequence.yaml,
    hand.yaml, ground_truth.csv, every cloud and every image, and names each
    bad or missing frame. A bad sequence.yaml, hand.yaml or ground truth
    exits with status 2 and one line naming the file and the field; bad
    frames are listed one line each on stderr (``handtrack: error: FILE:
    ...``), then status 2. Warnings (NaN points, clouds in metres) do not
    change the status.
    """
    lines, problems = _sequence_summary(seq)
    for line in lines:
        click.echo(line)
    for p in problems:
        click.echo(f"handtrack: {p.severity}: {p.line()}", err=True)
    if any(p.severity == "error" for p in problems):
        click.get_current_context().exit(2)


def _sequence_summary(seq_path):
    """Lines of ``handtrack info`` and the problems of its frames' files.

    A bad sequence.yaml, hand.yaml or ground truth raises InputError.
    """
    import numpy as np

    from handtrack.io.joints import read_joints
    from handtrack.io.sequence import read_sequence
    from handtrack.pipeline.check import check_sequence, frame_ranges
    from handtrack.progress import Progress

    seq = read_sequence(seq_path)
    n = seq.frames
    hand = seq.read_hand()
    gt = seq.ground_truth_path
    truth = read_joints(gt) if gt is not None else None
    with Progress(n * (1 + len(seq.cameras)), "checking", unit="files") as prog:
        check = check_sequence(seq, progress=lambda done, total: prog.advance(
            done - prog.done))

    def missing(frames):
        return f" (missing: {frame_ranges(frames)})" if frames else ""

    out = [f"{seq.yaml_path}: {n} frames at {seq.fps:g} fps, {seq.side} hand"]
    if seq.cameras:
        cams = ", ".join(f"{c.name} {c.image_size[0]}x{c.image_size[1]}"
                         f"{' ' + c.bayer if c.bayer else ' colour'}" for c in seq.cameras.values())
        pairs = ", ".join(f"{a}-{b}" for a, b in seq.stereo_pairs) or "none"
        out.append(f"cameras: {cams}; stereo pairs: {pairs}")
        out.append("images: " + ", ".join(
            f"{c} {len(check.images[c])}/{n}{missing(check.missing_images.get(c, []))}"
            for c in seq.cameras))
    else:
        out.append("cameras: none (clouds only)")
    if check.clouds:
        line = f"clouds: {len(check.clouds)}/{n} frames"
        read = sorted(check.points)
        if read:
            first = seq.cloud_path(read[0])
            colour = "with colour" if check.first_cloud_colour else "no colour"
            line += (f"; first {first.relative_to(seq.path)}: {check.points[read[0]]} points, "
                     f"{colour}")
        out.append(line + (f"; missing frames {frame_ranges(check.missing_clouds)}"
                           if check.missing_clouds else ""))
    else:
        out.append("clouds: none")
    out.append(f"hand: {seq.hand_path.name if seq.hand_path else 'default'} ({hand.side}, "
               f"wrist to middle tip {np.linalg.norm(hand.joint('middle_tip')):.0f} mm)")
    if truth is not None:
        frames, joints, _ = truth
        if len(frames) and frames.max() >= n:
            raise InputError(f"frame {frames.max()} is beyond the sequence's {n} frames",
                             gt, f"frame {frames.max()}")
        empty = int(np.isnan(joints).all(axis=(1, 2)).sum())
        out.append(f"ground truth: {len(frames)} frames" + (f" ({empty} empty)" if empty else ""))
    else:
        out.append("ground truth: none")
    files = len(check.clouds) + sum(len(v) for v in check.images.values())
    bad = check.bad_frames
    out.append(f"checked {files} files: " + (f"{len(bad)} bad frames: {frame_ranges(bad)}"
                                             if bad else "every one reads"))
    return out, check.problems


@main.command()
@click.option("--images", required=True, metavar="GLOB",
              help="Colour images of the hand (quote the pattern).")
@click.option("--masks", required=True, metavar="GLOB",
              help="Their skin masks (nonzero = skin), paired with --images in sorted order.")
@click.option("--out", type=click.Path(dir_okay=False), required=True, metavar="FILE.yaml",
              help="Where to write the skin ellipse (handtrack-skin/1).")
@click.option("--scale", type=click.FloatRange(min=0, min_open=True), default=3.0,
              show_default=True,
              help="Mahalanobis radius of the ellipse: the filter's global size.")
@click.option("--bayer", type=click.Choice(["RGGB", "BGGR", "GRBG", "GBRG"],
                                           case_sensitive=False), default=None,
              help="The images are raw mosaics of this pattern (a Bayer rig's frames): "
              "demosaiced as the tracking's stereo does, so that the ellipse sees the "
              "colours the tracker will.")
def skin(images, masks, out, scale, bayer):
    """Learn the skin colour ellipse from segmented images (report 2.3).

    The (r, g) = (R, G) / (R + G + B) chromaticities of the masked pixels give
    the ellipse's centre, axes and orientation; two images taken under the
    tracking's lighting are enough. A Bayer rig's raw frames (``--bayer``) are
    best: the ellipse is then learnt from the colours the tracker's stereo
    makes (another demosaicing's colours can fall outside a tight ellipse).

    \b
    handtrack skin --images 'I/*.png' --masks 'M/*.png' --out skin.yaml
    handtrack skin --images 'SEQ/cam0/00000[05].png' --masks 'M/*.png' --bayer RGGB --out skin.yaml
    """
    import glob

    import cv2
    import numpy as np

    from handtrack.cloud.skin import learn_skin, write_skin

    img_paths = sorted(glob.glob(images))
    mask_paths = sorted(glob.glob(masks))
    if not img_paths:
        raise InputError(f"no file matches {images!r}", field="--images")
    if not mask_paths:
        raise InputError(f"no file matches {masks!r}", field="--masks")
    if len(img_paths) != len(mask_paths):
        raise InputError(f"{len(img_paths)} images but {len(mask_paths)} masks",
                         field="--masks")
    if not scale > 0:
        raise InputError(f"must be positive, got {scale}", field="--scale")
    imgs, msks = [], []
    for ip, mp in zip(img_paths, mask_paths, strict=True):
        img = _imread(ip, cv2.IMREAD_UNCHANGED if bayer else cv2.IMREAD_COLOR)
        if img is None:
            raise InputError("cannot read this image", ip)
        if bayer:
            from handtrack.imaging.bayer import demosaic
            from handtrack.stereo.sequence import RIG_SGBM_DEMOSAIC

            if img.ndim != 2:
                raise InputError(f"has {img.shape[2]} channels: not a raw {bayer.upper()} "
                                 "mosaic (one channel)", ip)
            if img.dtype == np.uint16:
                img = (img >> 8).astype(np.uint8)
            rgb = demosaic(img, bayer.upper(), RIG_SGBM_DEMOSAIC)
        else:
            rgb = cv2.cvtColor(img, cv2.COLOR_BGR2RGB)
        m = _imread(mp, cv2.IMREAD_GRAYSCALE)
        if m is None:
            raise InputError("cannot read this mask", mp)
        if m.shape != img.shape[:2]:
            raise InputError(f"mask is {m.shape[1]}x{m.shape[0]} but its image {ip} is "
                             f"{img.shape[1]}x{img.shape[0]}", mp)
        if not np.any(m):
            raise InputError("mask has no skin pixel", mp)
        imgs.append(rgb)
        msks.append(m > 0)
    ellipse = learn_skin(imgs, msks, scale=scale)
    write_skin(ellipse, out)
    n = int(sum(int(m.sum()) for m in msks))
    click.echo(f"wrote {out}: centre r={ellipse.centre[0]:.4f} g={ellipse.centre[1]:.4f}, "
               f"axes {ellipse.axes[0]:.4f} x {ellipse.axes[1]:.4f}, "
               f"angle {np.degrees(ellipse.angle):.1f} deg, scale {ellipse.scale:g} "
               f"({n} skin pixels, {len(imgs)} images)")


def _image_size(size: str) -> tuple[int, int]:
    """``--size WxH`` as (w, h), at least 16x16, else InputError."""
    try:
        w, h = (int(v) for v in size.lower().split("x"))
        if w < 16 or h < 16:
            raise ValueError
    except ValueError:
        raise InputError(f"must be WIDTHxHEIGHT, at least 16x16, got {size!r}",
                         field="--size") from None
    return w, h


def _imread(path, flags):
    """An image file decoded by OpenCV, or None (quietly) if it is not one."""
    import cv2
    import numpy as np

    try:
        data = np.fromfile(path, dtype=np.uint8)
    except OSError:
        return None
    if data.size == 0:
        return None
    return cv2.imdecode(data, flags)


@main.command()
@click.argument("seq", type=click.Path())
@click.option("--out", "out", required=True, type=click.Path(), help="Output sequence folder "
              "(not the sequence's own, nor inside it).")
@click.option("--stereo", "stereo", type=click.Choice(["sgbm", "ncc"]), default="sgbm",
              show_default=True, help="Disparity backend.")
@click.option("--depth", "depth", nargs=2, type=click.FloatRange(min=0, min_open=True),
              default=(250.0, 1000.0), show_default=True, metavar="NEAR FAR",
              help="Depth range searched (mm).")
def reconstruct(seq, out, stereo, depth):
    """Reconstruct the clouds of the sequence SEQ from its images into OUT/clouds/."""
    if not depth[0] < depth[1]:
        raise InputError(f"NEAR must be less than FAR, got {depth[0]:g} {depth[1]:g}",
                         field="--depth")
    from handtrack.pipeline.outputs import check_output_folder

    check_output_folder(out, seq)
    _first_run_note()
    click.echo(f"reconstructing {seq} -> {out}")
    from handtrack.pipeline import reconstruct_sequence

    r = reconstruct_sequence(seq, out, method=stereo, depth_range_mm=tuple(depth))
    click.echo(f"reconstructed {r['frames_written']}/{r['frames']} frames, median "
               f"{r['median_points']:.0f} points, {r['median_ms']:.0f} ms per frame -> {out}")


# The tracker's defaults (TrackerSettings and its FitSettings), shown by --help;
# tests/test_cli_options.py checks that they are the tracker's.
_K_DEFAULT, _MAX_ITER_DEFAULT, _ROBUST_DEFAULT = 0.8, 10, True
_D_MAX_DEFAULT, _MAX_POINTS_DEFAULT, _HOLD_DEFAULT = 100.0, 10000, 0.1


_TRACKER_OPTIONS = [
    click.option("--hand", "hand", type=click.Path(), default=None,
                 help="hand.yaml to use (default: SEQ/hand.yaml, else the default hand)."),
    click.option("--model", "model", type=click.Choice(["26", "21", "18", "9", "6"]), default="26",
                 show_default=True, help="Model variant (degrees of freedom)."),
    click.option("--source", type=click.Choice(["auto", "images", "clouds", "depth"]),
                 default="auto", show_default=True,
                 help="Track the images (stereo), the clouds or the depth images."),
    click.option("--unit", type=click.Choice(["mm", "cm", "m"]), default="mm", show_default=True,
                 help="Unit of the clouds' coordinates (converted to mm); a cloud a few units "
                 "across is refused as metres unless --unit m."),
    click.option("--stereo", "stereo", type=click.Choice(["sgbm", "ncc"]), default="sgbm",
                 show_default=True, help="Disparity backend when tracking images."),
    click.option("-K", "--k", "k", type=click.FloatRange(0.0, 1.0), default=_K_DEFAULT,
                 show_default=True,
                 help="Weight of E1 (cloud to model) against E2 (model to cloud), in [0, 1]."),
    click.option("--d-max", type=click.FloatRange(min=0, min_open=True), default=_D_MAX_DEFAULT,
                 show_default=True,
                 help="Drop cloud points farther than this from the previous hand (mm)."),
    click.option("--max-iter", type=click.IntRange(min=1), default=_MAX_ITER_DEFAULT,
                 show_default=True, help="LM iterations per frame."),
    click.option("--max-points", type=click.IntRange(min=50), default=_MAX_POINTS_DEFAULT,
                 show_default=True, help="At most this many cloud points per frame."),
    click.option("--robust/--no-robust", default=_ROBUST_DEFAULT, show_default=True,
                 help="Huber loss against outliers."),
    click.option("--no-escape", is_flag=True,
                 help="Do not relaunch poor fits from shifted fingers."),
    click.option("--no-predict", is_flag=True, help="Start each frame from the previous pose "
                 "instead of a constant-velocity prediction."),
    click.option("--calibrate-size", is_flag=True, help="Estimate the hand's size from the first "
                 "confident frames, then track with the sized hand."),
    click.option("--distance", type=click.Choice(["sampson", "radial", "d3"]), default="sampson",
                 show_default=True, help="Ellipsoid distance of the model: smooth across the "
                 "surface (sampson, radial) or the report's d3."),
    click.option("--no-size", is_flag=True, help="Without a hand.yaml, track the default hand "
                 "as it is (by default the tracker sizes it online and writes OUT/hand.yaml)."),
    click.option("--palm", "palm", type=click.Choice(["1", "3"]), default="3", show_default=True,
                 help="Ellipsoids of the model's palm: the report's one, or three side by side."),
    click.option("--smoothing", type=click.FloatRange(min=0.0), default=0.0, show_default=True,
                 help="Weight of the temporal prior toward each frame's predicted pose (0: off; "
                 "0.5 smooths noisy stereo tracks)."),
    click.option("--hold", type=click.FloatRange(min=0.0), default=_HOLD_DEFAULT,
                 show_default=True,
                 help="Weight of the prior keeping the thumb's flexions near their last "
                 "frame's values where the data stopped seeing them (a thumb hidden behind "
                 "the palm stays where it was seen; 0: off)."),
]


def _tracker_options(command):
    """The options of `track` that set the tracker (also those of `batch`)."""
    for option in reversed(_TRACKER_OPTIONS):
        command = option(command)
    return command


def _tracker_settings(model, k, d_max, max_iter, max_points, robust, no_escape, no_predict,
                      calibrate_size, palm, smoothing, distance, no_size, hold):
    """TrackerSettings from the values of :data:`_TRACKER_OPTIONS`."""
    from dataclasses import replace

    from handtrack.fit.tracker import TrackerSettings

    fit = replace(TrackerSettings().fit, K=k, max_iter=max_iter, robust=robust)
    settings = TrackerSettings(model=model, fit=fit, d_max=d_max, max_points=max_points,
                               escape=not no_escape, predict=not no_predict,
                               calibrate_size=calibrate_size, smoothing=smoothing, hold=hold,
                               palm_ellipsoids=int(palm), distance=distance)
    if no_size:
        settings = replace(settings, online_size=False, calibrate_size=False)
    return settings


@main.command()
@click.argument("seq", type=click.Path())
@click.option("--out", "out", required=True, type=click.Path(),
              help="Output folder (not the sequence's own, nor inside it).")
@_tracker_options
@click.option("--resume", is_flag=True, help="Go on with the stopped run in OUT (same "
              "sequence and options) from its last finished frame.")
@click.option("--full-frame", is_flag=True, help="Images: reconstruct every frame over the whole "
              "view (default: only the region where the tracker predicts the hand).")
@click.option("--gestures", "gestures", is_flag=True,
              help="Also name the postures and gestures as it tracks: OUT/postures.csv, "
              "OUT/gestures.csv (see handtrack gestures).")
@click.option("--vocabulary", default="gestures", show_default=True, metavar="NAME",
              help="With --gestures: gestures, lsf, or a vocabulary file.")
@click.option("--postures", "postures", type=click.Path(dir_okay=False), default=None,
              metavar="FILE", help="With --gestures: a posture file extending the vocabulary.")
def track(seq, out, hand, model, source, unit, stereo, k, d_max, max_iter, max_points, robust,
          no_escape, no_predict, calibrate_size, distance, no_size, palm, smoothing, hold,
          resume, full_frame, gestures, vocabulary, postures):
    """Track the hand through the sequence SEQ and write OUT/joints.csv, poses.csv,
    summary.json.

    Each frame is appended to the files as it is tracked: a run stopped in any
    way keeps what it did, and --resume goes on from there."""
    if not gestures and (postures is not None or vocabulary != "gestures"):
        raise InputError("--vocabulary and --postures need --gestures", field="--gestures")
    from handtrack.pipeline.outputs import check_output_folder

    check_output_folder(out, seq)
    _first_run_note()
    from handtrack.pipeline import track_sequence

    settings = _tracker_settings(model, k, d_max, max_iter, max_points, robust, no_escape,
                                 no_predict, calibrate_size, palm, smoothing, distance, no_size,
                                 hold)
    on_frame = rec = None
    if gestures:
        from handtrack.io.sequence import read_sequence
        from handtrack.posture.files import recognizer_for_sequence

        rec = recognizer_for_sequence(read_sequence(seq), vocabulary, postures)

        def on_frame(f, r):
            return rec.update(r.joints if r.fitted else None, f).posture
    click.echo(f"{'resuming' if resume else 'tracking'} {seq} -> {out}")
    try:
        summary = track_sequence(seq, out, hand_path=hand, settings=settings, source=source,
                                 stereo_method=stereo, resume=resume, unit=unit,
                                 on_frame=on_frame, full_frame=full_frame)
    finally:
        if rec is not None and rec.labels:
            from pathlib import Path

            from handtrack.posture.files import write_gestures_csv, write_postures_csv

            write_postures_csv(Path(out) / "postures.csv", rec.labels)
            write_gestures_csv(Path(out) / "gestures.csv", rec.segments())
    nonfinite = summary.get("nonfinite_points", 0)
    click.echo(f"tracked {summary['frames_fitted']}/{summary['frames']} frames "
               f"({summary['source']}), median {summary['median_ms_per_frame'] or 0:.1f} ms "
               f"per frame, {summary['points_per_frame']:.0f} points per frame"
               + (f", {nonfinite} NaN/inf points dropped in {summary['frames_with_nonfinite']} "
                  "frames" if nonfinite else "")
               + (f", {summary['end_to_end_fps']:.1f} frames/s end to end"
                  if summary.get("end_to_end_fps") else "") + f" -> {out}")
    if rec is not None:
        click.echo(_gesture_line(rec.labels, rec.segments(), out))


@main.command()
@click.argument("sources", nargs=-1, required=True, metavar="SEQ_OR_GLOB...")
@click.option("--out", "out", required=True, type=click.Path(file_okay=False),
              help="Output folder: OUT/<sequence name>/ each, OUT/batch_summary.csv.")
@click.option("--scheduler", default=None, metavar="tcp://HOST:PORT",
              help="A running Dask scheduler to use (default: a local cluster).")
@click.option("--workers", type=click.IntRange(min=1), default=None, metavar="N",
              help="Worker processes of the local cluster (default: the cores).")
@click.option("--force", is_flag=True, help="Track again the sequences already complete.")
@_tracker_options
def batch(sources, out, scheduler, workers, force, hand, model, source, unit, stereo, k, d_max,
          max_iter, max_points, robust, no_escape, no_predict, calibrate_size, distance, no_size,
          palm, smoothing, hold):
    """Track many sequences on a Dask cluster, one task each, into OUT/<name>/
    (what `handtrack track` writes), then print and write OUT/batch_summary.csv.

    SEQ_OR_GLOB: sequence folders, their sequence.yaml, or quoted glob patterns
    ('study/*'). Sequences already complete with the same settings are skipped
    unless --force. A failed sequence is reported and the others go on; the
    exit status is then 1.

    \b
    handtrack batch 'study/*' --out results --workers 2 --max-points 4000
    handtrack batch 'study/*' --out results --scheduler tcp://10.0.0.5:8786
    """
    from handtrack.pipeline.batch import batch as run_batch

    if scheduler is not None and workers is not None:
        raise InputError("give --workers (a local cluster) or --scheduler, not both",
                         field="--workers")
    settings = _tracker_settings(model, k, d_max, max_iter, max_points, robust, no_escape,
                                 no_predict, calibrate_size, palm, smoothing, distance, no_size,
                                 hold)
    summary = run_batch(list(sources), out, client=scheduler, workers=workers, force=force,
                        hand=hand, source=source, stereo_method=stereo, settings=settings,
                        unit=unit, progress=True)
    click.echo(summary.table())
    click.echo(f"wrote {summary.csv_path}")
    if summary.failed:
        sys.exit(1)


@main.command()
@click.argument("out", type=click.Path())
@click.option("--seq", "seq", type=click.Path(), default=None,
              help="The tracked sequence, for images, clouds and ground truth "
                   "(default: the one named in OUT/summary.json).")
@click.option("--gif", is_flag=True, help="Also write OUT/overlay.gif.")
@click.option("--png", is_flag=True, help="Also write each frame as OUT/frames/NNNNNN.png.")
@click.option("--every", type=click.IntRange(min=1), default=1, show_default=True, metavar="N",
              help="Show every N-th frame.")
@click.option("--camera", default=None, metavar="NAME",
              help="Camera of the overlay (default: the first).")
@click.option("--surface", type=click.Choice(["ellipsoids", "mc"]), default="ellipsoids",
              show_default=True,
              help="Model in view.html: the fast ellipsoids, or marching cubes of the "
                   "model's distance (what the fit sees; slower, bigger).")
@click.option("--spacing", type=click.FloatRange(min=0, min_open=True), default=4.0,
              show_default=True, metavar="MM",
              help="Marching-cubes grid step.")
@click.option("--max-points", type=click.IntRange(min=1), default=1500, show_default=True,
              help="Cloud points per frame in view.html.")
@click.option("--no-html", is_flag=True, help="Do not write view.html.")
@click.option("--no-video", is_flag=True, help="Do not write overlay.mp4.")
@click.option("--slow", type=float, default=1.0, show_default=True, metavar="FACTOR",
              help="Play the video this many times slower than the sequence's fps "
                   "(for short clips).")
def view(out, seq, gif, png, every, camera, surface, spacing, max_points, no_html, no_video,
         slow):
    """Show a tracking result: OUT/view.html (interactive 3D, opens offline),
    OUT/overlay.mp4 (camera image with the projected model, beside a 3D view)
    and OUT/tracking.png (error, energy, iterations, confidence per frame).

    \b
    handtrack view OUT --seq SEQ
    handtrack view OUT --seq SEQ --gif --every 2 --surface mc --spacing 3
    """
    from handtrack.pipeline.view import view_result
    from handtrack.render.view import ViewOptions

    if max_points < 1:
        raise InputError(f"must be >= 1, got {max_points}", field="--max-points")
    if not spacing > 0:
        raise InputError(f"must be > 0, got {spacing}", field="--spacing")
    opt = ViewOptions(html=not no_html, video=not no_video, gif=gif, png=png, every=every,
                      camera=camera, surface=surface, spacing=spacing, max_points=max_points,
                      slow=slow)
    written = view_result(out, seq, opt)
    for key in ("html", "video", "gif", "frames", "plot"):
        if key in written:
            click.echo(f"wrote {written[key]}")


@main.command()
@click.option("--camera", "cameras", multiple=True, metavar="DEV|FILE",
              help="A camera: a device number (0) or a video file; once per camera of "
                   "--calibration, in its order.")
@click.option("--calibration", type=click.Path(), default=None, metavar="FILE",
              help="The cameras' calibration: a sequence.yaml (or its folder) or the YAML "
                   "of handtrack calibrate.")
@click.option("--depth", default=None, metavar="SRC",
              help="A depth sensor: a depth-image folder (docs/depth-folders.md), a "
                   "RealSense recording (.bag, .db3), 'realsense' (the first device) or a "
                   "RealSense serial number.")
@click.option("--simulate", type=click.Choice(["stereo", "depth"]), default=None,
              help="A simulated camera pair (stereo) or depth camera delivering a synthetic "
                   "hand at 30 fps.")
@click.option("--frames", type=click.IntRange(min=1), default=90, show_default=True,
              help="Frames of the simulation (rendered first).")
@click.option("--seconds", type=click.FloatRange(min=0, min_open=True), default=None,
              help="How long the simulation delivers, its motion going back and forth "
                   "over its frames (default: frames / 30).")
@click.option("--size", default="640x480", show_default=True, metavar="WxH",
              help="Image size of the simulated cameras.")
@click.option("--out", "out", required=True, type=click.Path(), help="Output folder.")
@click.option("--hand", type=click.Path(dir_okay=False), default=None,
              help="hand.yaml (default: the sequence's, the simulation's, else the default).")
@click.option("--model", "model", type=click.Choice(["26", "21", "18", "9", "6"]),
              default="26", show_default=True, help="Model variant (degrees of freedom).")
@click.option("--stereo", "stereo", type=click.Choice(["sgbm", "ncc"]), default="sgbm",
              show_default=True, help="Disparity backend for cameras.")
@click.option("--max-points", type=int, default=10000, show_default=True,
              help="At most this many cloud points per frame.")
@click.option("--smoothing", type=float, default=0.0, show_default=True,
              help="Weight of the temporal prior toward each frame's predicted pose.")
@click.option("--hold", type=click.FloatRange(min=0.0), default=_HOLD_DEFAULT, show_default=True,
              help="Weight of the prior keeping the thumb's flexions near their last "
                   "frame's values where the data stopped seeing them (0: off).")
@click.option("--every-frame", is_flag=True,
              help="Recordings (video files, depth folders and recordings): track every "
                   "frame, none dropped, instead of their frames as they come at their rate.")
@click.option("--max-frames", type=click.IntRange(min=1), default=None,
              help="Stop after tracking this many frames.")
@click.option("--preview", is_flag=True,
              help="Serve a live page on 127.0.0.1: the image with the model, the 3D skeleton.")
@click.option("--port", type=click.IntRange(0, 65535), default=8765, show_default=True,
              help="Port of the --preview page (0: any free port).")
@click.option("--full-frame", is_flag=True, help="Cameras: reconstruct every frame over the "
              "whole images and depth range (slower), not only where the tracked hand can be.")
def live(cameras, calibration, depth, simulate, frames, seconds, size, out, hand, model, stereo,
         max_points, smoothing, hold, every_frame, max_frames, preview, port, full_frame):
    """Track live from cameras, a depth sensor, recordings or a simulation.

    Always works on the newest frame (older ones are dropped and counted),
    prints one status line (fps, latency from a frame's arrival to its
    joints, confidence, dropped), writes OUT/joints.csv, poses.csv and
    summary.json as it goes, and stops on Ctrl-C or at the source's end with
    every tracked frame written.

    \b
    handtrack live --camera 0 --camera 1 --calibration rig.yaml --out OUT --preview
    handtrack live --camera left.mkv --camera right.mkv --calibration SEQ --out OUT
    handtrack live --depth SEQ --out OUT          # a depth-image folder
    handtrack live --depth session.db3 --out OUT  # a RealSense recording
    handtrack live --simulate stereo --out OUT
    """
    from pathlib import Path

    from handtrack.fit.tracker import TrackerSettings
    from handtrack.pipeline.live import run_live

    given = sum(bool(x) for x in (cameras, depth, simulate))
    if given != 1:
        raise InputError("give one source: --camera (with --calibration), --depth or "
                         "--simulate")
    if smoothing < 0:
        raise InputError(f"must be >= 0, got {smoothing}", field="--smoothing")
    if cameras:
        from handtrack.pipeline.source_video import VideoSource

        if calibration is None:
            raise InputError("--camera needs --calibration (the cameras' models)")
        src = VideoSource(cameras, calibration)
        preview_camera = next(iter(src.cameras.values()))
        info = {"live_source": "cameras" if src.live else "video files",
                "inputs": list(cameras), "calibration": str(calibration)}
    elif depth:
        from handtrack.pipeline.source_realsense import RECORDING_SUFFIXES, RealSenseSource

        p = Path(depth)
        if p.is_dir() or p.name == "sequence.yaml":
            from handtrack.pipeline.source_depth import DepthFolderSource

            src = DepthFolderSource(p)
            info = {"live_source": "depth folder"}
        elif p.suffix.lower() in RECORDING_SUFFIXES:
            src = RealSenseSource(p)
            info = {"live_source": "realsense recording", "recording": str(p)}
        elif depth == "realsense" or depth.isalnum():
            src = RealSenseSource(None if depth == "realsense" else depth)
            info = {"live_source": "realsense"}
        else:
            raise InputError("is not a depth folder, a RealSense recording (.bag, .db3), "
                             "'realsense' or a serial number", p, "--depth")
        preview_camera = src.camera.camera()
    else:
        from handtrack.pipeline.source_simulated import SimulatedSource

        w, h = _image_size(size)
        deliver = None if seconds is None else max(1, int(round(seconds * 30)))
        src = SimulatedSource(simulate, frames=frames, deliver=deliver, image_size=(w, h))
        preview_camera = (next(iter(src.cameras.values())) if src.cameras
                          else src.depth_camera.camera())
        info = {"live_source": f"simulated {simulate}", "simulated_frames": frames,
                "delivered_frames": len(src)}
    settings = TrackerSettings(model=model, max_points=max_points, smoothing=smoothing,
                               hold=hold)
    server = None
    if preview:
        from handtrack.pipeline.preview import PreviewServer

        try:
            server = PreviewServer(port=port).start()
        except OSError as exc:
            raise InputError(f"cannot serve the preview on 127.0.0.1:{port}: {exc.strerror}",
                             field="--port") from None
        click.echo(f"preview: {server.url}", err=True)
    try:
        summary = run_live(src, out, hand, settings, realtime=not every_frame, preview=server,
                           preview_camera=preview_camera, info=info, max_frames=max_frames,
                           stereo_method=stereo, full_frame=full_frame)
    except KeyboardInterrupt:  # a second Ctrl-C: the frame being tracked is abandoned
        click.echo(f"\ninterrupted: the frames tracked before are written -> {out}", err=True)
        sys.exit(130)
    finally:
        if server is not None:
            server.stop()
    lat = summary["median_latency_ms"]
    click.echo(f"{summary['stopped_by']}: tracked {summary['processed']} of "
               f"{summary['delivered']} frames delivered ({summary['dropped']} dropped), "
               f"{summary['fps']:.1f} fps, median latency "
               f"{'-' if lat is None else f'{lat:.0f}'} ms -> {out}")

@main.command()
@click.argument("out", type=click.Path())
@click.option("--bvh", "bvh", type=click.Path(dir_okay=False), required=True, metavar="FILE",
              help="The BVH file to write.")
@click.option("--fps", type=click.FloatRange(min=0, min_open=True), default=None,
              help="Frame rate (default: the sequence's, from summary.json, else 30).")
def export(out, bvh, fps):
    """Export the tracked motion of OUT as a BVH file: the hand's skeleton (rest
    offsets from OUT/hand.yaml, world frame, mm; fingertips as End Sites), root
    with position and rotation, each finger joint with ZXY rotations (degrees).
    A frame not fitted repeats the last fitted pose."""
    from pathlib import Path

    from handtrack.render.bvh import write_bvh
    from handtrack.render.results import read_result

    res = read_result(out)
    if not res.fitted.any():
        raise InputError("no fitted frame to export", Path(out) / "poses.csv")
    if fps is None:
        fps = 30.0
        seq_path = res.summary.get("sequence")
        if isinstance(seq_path, str) and Path(seq_path, "sequence.yaml").is_file():
            from handtrack.io.sequence import read_sequence

            fps = read_sequence(seq_path).fps
        elif isinstance(res.summary.get("fps"), (int, float)):
            fps = float(res.summary["fps"])
    if not fps > 0:
        raise InputError(f"must be > 0, got {fps}", field="--fps")
    write_bvh(bvh, res.model(), res.params, 1.0 / fps)
    click.echo(f"wrote {bvh}: {len(res.frames)} frames, {int(res.fitted.sum())} fitted, "
               f"{fps:g} fps")


@main.command()
@click.option("--out", "out", required=True, type=click.Path(file_okay=False), metavar="SEQ",
              help="The sequence folder to write.")
@click.option("--motion", type=click.Choice(["open_close", "count", "pinch", "wave", "mixed",
                                            "fist_wrap", "count_thumb", "opposition",
                                            "thumbs_up"]),
              default="open_close", show_default=True, help="What the hand does.")
@click.option("--frames", type=click.IntRange(min=1), default=30, show_default=True,
              help="Number of frames (30 fps).")
@click.option("--seed", type=int, default=0, show_default=True,
              help="Seed of the random parts (drift, mixed poses, textures, noise).")
@click.option("--images", is_flag=True, help="Write raw Bayer images (the default when "
              "neither --images nor --clouds is given).")
@click.option("--clouds", is_flag=True, help="Write a depth camera's point clouds.")
@click.option("--hand", type=click.Path(dir_okay=False), default=None, metavar="FILE",
              help="hand.yaml of the synthetic hand (default: the default hand).")
@click.option("--cameras", type=click.Choice(["2", "3"]), default="2", show_default=True,
              help="Number of cameras.")
@click.option("--size", default="640x480", show_default=True, metavar="WxH",
              help="Image size.")
@click.option("--no-masks", is_flag=True, help="Do not write masks/camK/NNNNNN.png.")
@click.option("--depth-images", is_flag=True, help="Write the depth camera's frames as a depth "
              "folder: depth/NNNNNN.png (16-bit mm), color/NNNNNN.png, sequence.yaml's "
              "depth_camera block (docs/depth-folders.md).")
@click.option("--family", type=click.Choice(["capsule", "pronated", "capsule_flat"]),
              default="capsule", show_default=True,
              help="The synthetic hand: capsules posed by the tracker's own kinematics; "
              "another shape on a skeleton of its own (saddle thumb, pronated thumb column, "
              "a palm that cups); or the capsules with the report's finger-like thumb.")
@click.option("--script", default=None, metavar="SCRIPT",
              help="Perform a labelled script instead of --motion (and --frames): gestures, "
              "gestures:ITEM,ITEM... or lsf:WORD; also writes labels.csv and "
              "gesture_truth.csv.")
def synth(out, motion, frames, seed, images, clouds, hand, cameras, size, no_masks,
          depth_images, family, script):
    """Write a synthetic sequence with ground truth into SEQ: sequence.yaml,
    hand.yaml, ground_truth.csv, cam*/NNNNNN.png (raw Bayer RGGB) and masks,
    and/or clouds/NNNNNN.ply. With --script: labels.csv (the posture held in
    each frame, - in transitions) and gesture_truth.csv (start, end, gesture)."""
    import time

    from handtrack.synth.synthesize import synthesize

    w, h = _image_size(size)
    if not images and not clouds and not depth_images:
        images = True
    t0 = time.perf_counter()
    if script is not None:
        from handtrack.synth.labelled import synthesize_script

        if depth_images or family != "capsule":
            raise InputError("--script writes images and clouds of the capsule hand "
                             "(no --depth-images or --family yet)", field="--script")
        synthesize_script(out, script, seed, images=images, clouds=clouds, hand=hand,
                          n_cameras=int(cameras), image_size=(w, h), masks=not no_masks)
        from handtrack.io.sequence import read_sequence

        frames, motion = read_sequence(out).frames, f"script {script}"
    else:
        synthesize(out, motion, frames, seed, images=images, clouds=clouds, hand=hand,
                   n_cameras=int(cameras), image_size=(w, h), masks=not no_masks,
                   depth_images=depth_images, family=family)
    dt = time.perf_counter() - t0
    what = []
    if images:
        what.append(f"{cameras} cameras {w}x{h}")
    if clouds:
        what.append("clouds")
    if depth_images:
        what.append("depth images")
    click.echo(f"wrote {out}: {motion}, {frames} frames, {' and '.join(what)} "
               f"({frames / dt:.1f} fps)")


@main.command(name="eval")
@click.argument("out", type=click.Path())
@click.argument("seq", type=click.Path())
def eval_(out, seq):
    """Compare the tracked joints OUT/joints.csv with SEQ/ground_truth.csv:
    print the joint errors and write OUT/eval.json (mean and median error,
    per-joint error table, frames within 20/40 mm, PCK at 5-20 mm, PCK AUC
    0-20 and 20-50 mm). OUT and SEQ may also name the two CSV files. A frame
    not fitted or lost counts as a miss."""
    from pathlib import Path

    from handtrack.fit.evaluate import evaluate, format_report, write_report

    out_p, seq_p = Path(out), Path(seq)
    joints = out_p if out_p.is_file() else out_p / "joints.csv"
    truth = seq_p if seq_p.is_file() else seq_p / "ground_truth.csv"
    report = evaluate(joints, truth)
    labels = _label_eval(joints.parent, truth.parent)
    if labels:
        report["posture_labels"] = labels
    dest = write_report(report, joints.parent / "eval.json")
    click.echo(format_report(report))
    if labels:
        from handtrack.posture.evaluate import format_confusion, format_label_report

        click.echo(format_label_report(labels))
        if "labels" in labels:
            click.echo("confusion (rows: truth, columns: recognised):")
            click.echo(format_confusion(labels["labels"]))
    click.echo(f"wrote {dest}")


def _label_eval(out_dir, seq_dir) -> dict:
    """Scores of OUT/postures.csv and gestures.csv when SEQ has labels.csv or
    gesture_truth.csv (a hint when the sequence has labels but OUT has none)."""
    has_truth = (seq_dir / "labels.csv").is_file() or (seq_dir / "gesture_truth.csv").is_file()
    if not has_truth:
        return {}
    if not (out_dir / "postures.csv").is_file() and not (out_dir / "gestures.csv").is_file():
        click.echo(f"{seq_dir} has labels: run `handtrack gestures {out_dir}` to score "
                   "postures and gestures", err=True)
        return {}
    from handtrack.posture.evaluate import evaluate_labels

    return evaluate_labels(out_dir, seq_dir)


@main.command()
@click.argument("out", type=click.Path())
@click.option("--vocabulary", default="gestures", show_default=True, metavar="NAME",
              help="gestures, lsf, or a vocabulary file.")
@click.option("--postures", "postures", type=click.Path(dir_okay=False), default=None,
              metavar="FILE", help="A posture file extending the vocabulary.")
@click.option("--seq", "seq", type=click.Path(), default=None,
              help="The tracked sequence, for its camera's left, right and up (default: "
                   "the one named in OUT/summary.json).")
def gestures(out, vocabulary, postures, seq):
    """Name the postures and gestures of a tracked sequence: read OUT/joints.csv
    (and hand.yaml, summary.json) and write OUT/postures.csv (frame, posture,
    score) and OUT/gestures.csv (start, end, gesture, score).

    \b
    handtrack gestures OUT
    handtrack gestures OUT --vocabulary lsf
    handtrack gestures OUT --postures my_postures.yaml
    """
    from handtrack.posture.files import label_output

    r = label_output(out, vocabulary, postures, seq=seq)
    click.echo(f"wrote {r['postures_csv']} and {r['gestures_csv']} ({r['vocabulary']}, "
               f"{r['ms_per_frame']:.3f} ms per frame)")
    click.echo(_gesture_line(None, r["segments"], out, r["counts"]))


def _gesture_line(labels, segments, out, counts=None) -> str:
    """One line: the postures seen (frames) and the gestures found."""
    if counts is None:
        counts = {}
        for lb in labels:
            counts[lb.posture] = counts.get(lb.posture, 0) + 1
    post = ", ".join(f"{k} {v}" for k, v in sorted(counts.items(), key=lambda kv: -kv[1]))
    names = {}
    for s in segments:
        names[s.name] = names.get(s.name, 0) + 1
    gest = ", ".join(f"{k} x{v}" for k, v in names.items()) or "none"
    return f"postures (frames): {post or 'none'}; gestures: {gest}"


@main.command()
@click.argument("name", required=False)
@click.option("--png", "png", type=click.Path(dir_okay=False), required=True, metavar="FILE",
              help="The picture to write.")
@click.option("--vocabulary", default="gestures", show_default=True, metavar="NAME",
              help="gestures, lsf, or a vocabulary file (a name of the other shipped "
                   "vocabulary is found there too).")
@click.option("--postures", "postures", type=click.Path(dir_okay=False), default=None,
              metavar="FILE", help="A posture file extending the vocabulary.")
@click.option("--all", "all_", is_flag=True, help="A contact sheet of every posture.")
@click.option("--hand", type=click.Path(dir_okay=False), default=None, metavar="FILE",
              help="hand.yaml of the model drawn (default: the default hand).")
@click.option("--size", type=click.IntRange(min=64), default=320, show_default=True,
              metavar="PX", help="Picture side (per posture on a contact sheet: 3/4 of it).")
def pose(name, png, vocabulary, postures, all_, hand, size):
    """Draw the hand model in a named posture (the report's Fig. 11), or every
    posture of a vocabulary as a contact sheet.

    \b
    handtrack pose fist --png fist.png
    handtrack pose lsf_a --png a.png
    handtrack pose --all --vocabulary lsf --png sheet.png
    """
    import cv2

    from handtrack.io.atomic import atomic_write_bytes
    from handtrack.posture.library import VOCABULARIES, load_vocabulary
    from handtrack.render.postures import contact_sheet, posture_image

    if (name is None) == (not all_):
        raise InputError("give a posture NAME or --all", field="NAME")
    voc = load_vocabulary(vocabulary, postures)
    if name is not None and name not in voc.postures and postures is None:
        for other in VOCABULARIES:
            v = load_vocabulary(other)
            if name in v.postures:
                voc = v
                break
    if name is not None and name not in voc.postures:
        raise InputError(f"no posture {name!r} in {voc.name} (postures: "
                         f"{', '.join(voc.names)})", field="NAME")
    model = None
    if hand is not None:
        from handtrack.io.hand_file import read_hand
        from handtrack.model.hand_model import HandModel

        model = HandModel.full(read_hand(hand))
    if all_:
        img = contact_sheet(voc, cell=max(64, size * 3 // 4), model=model)
    else:
        img = posture_image(voc, name, size=size, model=model)
    ok, buf = cv2.imencode(".png", cv2.cvtColor(img, cv2.COLOR_RGB2BGR))
    atomic_write_bytes(png, buf.tobytes())
    what = f"{len(voc.names)} postures of {voc.name}" if all_ else name
    click.echo(f"wrote {png}: {what} ({img.shape[1]}x{img.shape[0]})")


@main.command()
@click.option("--out", "out", type=click.Path(), default="demo_out", show_default=True,
              help="Where the demo writes its sequence and results.")
@click.option("--keep-clouds", is_flag=True, help="Keep the reconstructed clouds in full "
              "(OUT/sequence/clouds, about 270 MB); by default only the views' subsample "
              "is kept (OUT/track/clouds, about 1 MB).")
def demo(out, keep_clouds):
    """Run the whole system on a synthetic hand filmed by three virtual cameras:
    synthesis (cached), stereo reconstruction, tracking, evaluation, views."""
    _first_run_note()
    from handtrack.pipeline.demo import run_demo

    run_demo(out, echo=click.echo, keep_clouds=keep_clouds)


@main.group()
def data():
    """The real test data (chessboard pairs, Middlebury, Kodak, ICVL labels): list, fetch.

    The data folder is $HANDTRACK_DATA, else ../shared/data beside the
    project when it exists, else the user's cache (~/.cache/handtrack).
    """


@data.command(name="list")
def data_list():
    """The data sets, their files present in the data folder, and where they come from."""
    from handtrack.data.registry import data_dir, folders, read_registry

    reg = read_registry()
    root = data_dir()
    click.echo(f"data folder: {root}")
    for name in folders(reg):
        files = [f for f in reg if f.folder == name]
        have = sum((root / f.name).is_file() for f in files)
        click.echo(f"{name}: {have}/{len(files)} files, from {files[0].url}")


@data.command(name="fetch")
@click.argument("names", nargs=-1)
@click.option("--dir", "folder", type=click.Path(file_okay=False), default=None,
              help="The data folder (default: see `handtrack data --help`).")
def data_fetch(names, folder):
    """Download the data sets NAMES (default: all) into the data folder, checking each
    file's SHA-256; files already there with the right hash are kept."""
    from collections import Counter

    from handtrack.data.registry import data_dir, fetch

    root = data_dir() if folder is None else folder
    counts = Counter()

    def note(f, action):
        counts[action] += 1
        if action != "present":
            click.echo(f"{action} {f.name}")

    paths = fetch(list(names) or None, root=root, progress=note)
    click.echo(f"{len(paths)} files in {root}: " + ", ".join(
        f"{n} {a}" for a, n in sorted(counts.items())))


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
