"""The ``ehservo`` command line (console script ``ehservo = "ehservo.cli:main"``).

Each subcommand lives in its own module of this package and is registered below; adding one
is two lines (an import and ``main.add_command``).
"""

from __future__ import annotations

import click

from .. import __version__

__all__ = ["main"]


#: exit status of a command stopped by Ctrl-C (128 + SIGINT, as a shell reports it)
EXIT_INTERRUPTED = 130


class _Main(click.Group):
    """The command group; Ctrl-C anywhere in a command (start-up included) exits with status
    130 and one line on stderr, not click's "Aborted!" and status 1. Commands that have
    something to save on Ctrl-C (sweep, paper, run's writing) catch it first."""

    def invoke(self, ctx):
        from ._common import watch_ctrl_c

        restore = watch_ctrl_c()
        try:
            return super().invoke(ctx)
        except KeyboardInterrupt:
            click.echo("interrupted", err=True)
            ctx.exit(EXIT_INTERRUPTED)
        finally:
            restore()


@click.group(cls=_Main, context_settings={"help_option_names": ["-h", "--help"]})
@click.version_option(__version__, "-V", "--version", prog_name="ehservo")
def main():
    """ehservo: position control of electrohydraulic servo-actuators with few sensors.

    Units are SI throughout (s, and the signal's own unit U for positions, U/s, U/s^2 for
    their derivatives). Run ``ehservo COMMAND --help`` for the options of a command.
    """


# --- subcommands: one import + one add_command each -----------------------------------------
from .diff import diff  # noqa: E402
from .excite import excite  # noqa: E402
from .export_c import export_c_command  # noqa: E402
from .export_fmu import export_fmu_command  # noqa: E402
from .identify import identify  # noqa: E402
from .paper import paper  # noqa: E402
from .run import run  # noqa: E402
from .sweep import sweep, tune  # noqa: E402

main.add_command(diff)
main.add_command(excite)
main.add_command(export_c_command)
main.add_command(export_fmu_command)
main.add_command(identify)
main.add_command(paper)
main.add_command(run)
main.add_command(sweep)
main.add_command(tune)
