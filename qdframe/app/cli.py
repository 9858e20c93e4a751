"""The ``qdframe`` command: ``run`` a config or preset, ``study``, ``report``, ``show`` an elite, ``list``."""

from __future__ import annotations

import argparse
import sys

from ..core.errors import UserError
from ..engine.devices import expose_cpu_cores
from .commands import export, listing, plot, reevaluate, report, run, show, study
from .commands.options import join_processes, use_compile_cache
from .errors import InvalidFile

COMMANDS = (run, study, listing, report, reevaluate, show, export, plot)
"""The subcommands, in the order ``qdframe --help`` lists them (each one's shape: `qdframe.app.commands`)."""


def parser() -> argparse.ArgumentParser:
    """The argument parser of the ``qdframe`` command: a subparser per command, its handler as default."""
    root = argparse.ArgumentParser(prog="qdframe", description=__doc__)
    subcommands = root.add_subparsers(dest="command", required=True)
    for command in COMMANDS:
        subcommand = subcommands.add_parser(command.NAME, help=command.HELP)
        command.add_arguments(subcommand)
        subcommand.set_defaults(handler=command.handle)
    return root


def main(argv: list[str] | None = None) -> int:
    """Entry point of the ``qdframe`` command; returns the exit status.

    Every CPU core is shown to JAX as a device, so that seeds run side by side
    are spread over the cores (see `qdframe.engine.devices`); then, if asked, the
    process joins the others of a run over several hosts and keeps its compiled
    programs in ``--compile-cache``, before JAX computes. A `UserError` is
    printed in one line, with exit status 2.
    """
    expose_cpu_cores()
    arguments = parser().parse_args(argv)
    try:
        join_processes(arguments)
        compile_cache = getattr(arguments, "compile_cache", None)
        if compile_cache is not None:
            use_compile_cache(compile_cache)
        return arguments.handler(arguments)
    except InvalidFile as error:
        print(error, file=sys.stderr)
    except UserError as error:
        print(f"error: {error}", file=sys.stderr)
    return 2


if __name__ == "__main__":
    sys.exit(main())
