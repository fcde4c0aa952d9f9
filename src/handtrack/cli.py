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
    """A click group that turns InputError into one line and exit status 2."""

    def invoke(self, ctx):
        try:
            return super().invoke(ctx)
        except InputError as exc:
            click.echo(f"handtrack: error: {exc}", err=True)
            ctx.exit(2)


@click.group(cls=_Group, context_settings={"help_option_names": ["-h", "--help"]})
@click.version_option(package_name="handtrack")
def main():
    """Markerless 3D tracking of a hand's posture and gesture."""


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
    from handtrack.camera.opencv_yaml import cameras_to_yaml_dict
    from handtrack.io.atomic import atomic_write_text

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
    """Check a sequence's files and print a summary.

    SEQ is a sequence folder (or its sequence.yaml). Reads sequence.yaml,
    hand.yaml, ground_truth.csv and the first cloud when present; a bad file
    exits with status 2 and one line naming the file and the field.
    """
    for line in _sequence_summary(seq):
        click.echo(line)


def _sequence_summary(seq_path):
    """Lines of ``handtrack info``; reading every file checks it (InputError if bad)."""
    import os
    import re

    import numpy as np

    from handtrack.cloud.ply import read_cloud
    from handtrack.io.joints import read_joints
    from handtrack.io.sequence import read_sequence

    seq = read_sequence(seq_path)
    n = seq.frames

    def numbered(folder, suffix):
        pat = re.compile(r"^(\d{6})" + re.escape(suffix) + "$")
        try:
            names = [e.name for e in os.scandir(folder) if e.is_file()]
        except OSError:
            return []
        return sorted(int(m.group(1)) for m in map(pat.match, names) if m)

    out = [f"{seq.yaml_path}: {n} frames at {seq.fps:g} fps, {seq.side} hand"]
    if seq.cameras:
        cams = ", ".join(f"{c.name} {c.image_size[0]}x{c.image_size[1]}"
                         f"{' ' + c.bayer if c.bayer else ' colour'}" for c in seq.cameras.values())
        pairs = ", ".join(f"{a}-{b}" for a, b in seq.stereo_pairs) or "none"
        out.append(f"cameras: {cams}; stereo pairs: {pairs}")
        counts = {c: sum(1 for f in numbered(seq.path / c, ".png") if f < n)
                  for c in seq.cameras}
        out.append("images: " + ", ".join(f"{c} {k}/{n}" for c, k in counts.items()))
    else:
        out.append("cameras: none (clouds only)")
    clouds = [f for f in numbered(seq.path / "clouds", ".ply") if f < n]
    if clouds:
        first = seq.cloud_path(clouds[0])
        points, colors = read_cloud(first)
        colour = "with colour" if colors is not None else "no colour"
        out.append(f"clouds: {len(clouds)}/{n} frames; first {first.relative_to(seq.path)}: "
                   f"{len(points)} points, {colour}")
    else:
        out.append("clouds: none")
    hand = seq.read_hand()
    out.append(f"hand: {seq.hand_path.name if seq.hand_path else 'default'} ({hand.side}, "
               f"wrist to middle tip {np.linalg.norm(hand.joint('middle_tip')):.0f} mm)")
    gt = seq.ground_truth_path
    if gt is not None:
        frames, joints, _ = read_joints(gt)
        if len(frames) and frames.max() >= n:
            raise InputError(f"frame {frames.max()} is beyond the sequence's {n} frames",
                             gt, f"frame {frames.max()}")
        empty = int(np.isnan(joints).all(axis=(1, 2)).sum())
        out.append(f"ground truth: {len(frames)} frames" + (f" ({empty} empty)" if empty else ""))
    else:
        out.append("ground truth: none")
    return out


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
