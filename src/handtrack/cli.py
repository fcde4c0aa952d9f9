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


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
