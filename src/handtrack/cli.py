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
