"""Arguments several commands take, declared once: compile cache, several hosts, ``--quiet``, run folders,
an output file that is not overwritten unasked.

What the compile-cache and several-hosts options ask for is done by
`qdframe.app.cli.main` (`use_compile_cache`, `join_processes`) for every command
that has them, before its handler.
"""

from __future__ import annotations

import argparse
import os
from pathlib import Path

from ...core.errors import UserError
from ...engine.distributed import initialize

COMPILE_CACHE = Path(os.environ.get("QDFRAME_COMPILE_CACHE", Path.home() / ".cache" / "qdframe" / "compiled"))
"""Where ``qdframe run`` keeps compiled programs (``QDFRAME_COMPILE_CACHE`` moves it)."""


def compile_cache_options(command: argparse.ArgumentParser) -> None:
    """``--compile-cache DIR`` (default `COMPILE_CACHE`) or ``--no-compile-cache``: keeping compiles."""
    cache = command.add_mutually_exclusive_group()
    cache.add_argument(
        "--compile-cache",
        type=Path,
        default=COMPILE_CACHE,
        metavar="DIR",
        help=f"keep compiled programs here for later runs (default: {COMPILE_CACHE})",
    )
    cache.add_argument(
        "--no-compile-cache", dest="compile_cache", action="store_const", const=None, help="compile afresh"
    )


def use_compile_cache(directory: Path) -> None:
    """Keep XLA's compiled programs in ``directory``, JAX's persistent compilation cache.

    Compiling is most of a short run's time (a Brax task's step compiles for
    minutes on a CPU); with the cache, a rerun of the same program (a resumed
    run, the same preset again) loads it instead. Takes effect only before the
    process's first compile.
    """
    import jax

    jax.config.update("jax_compilation_cache_dir", str(directory))
    jax.config.update("jax_persistent_cache_min_compile_time_secs", 0.0)


def distributed_options(command: argparse.ArgumentParser) -> None:
    """The several-hosts group: how this process finds the others of one run (docs/scaling.md)."""
    hosts = command.add_argument_group(
        "several hosts", "one run over several processes, which process 0 writes (docs/scaling.md)"
    )
    hosts.add_argument("--coordinator", metavar="HOST:PORT", help="process 0's address, the same for all")
    hosts.add_argument("--num-processes", type=int, metavar="N", help="how many processes the run has")
    hosts.add_argument("--process-id", type=int, metavar="I", help="this process's index, 0 to N-1")
    hosts.add_argument(
        "--distributed",
        action="store_true",
        help="find the other processes in the cluster's environment (SLURM, Open MPI, TPU pods)",
    )


def join_processes(arguments: argparse.Namespace) -> None:
    """Join the run's other processes if the flags ask for it (`qdframe.engine.distributed.initialize`)."""
    given = [getattr(arguments, name, None) for name in ("coordinator", "num_processes", "process_id")]
    if getattr(arguments, "distributed", False) or any(value is not None for value in given):
        initialize(*given)


def quiet_option(command: argparse.ArgumentParser) -> None:
    """``--quiet``: no progress bar."""
    command.add_argument("--quiet", action="store_true", help="no progress bar")


def run_directories(command: argparse.ArgumentParser) -> None:
    """The ``DIR`` positionals of a command over finished runs: where it looks for them."""
    command.add_argument(
        "directories", nargs="+", metavar="DIR", help="directories searched (recursively) for runs"
    )


class ExistingOutputError(FileExistsError, UserError):
    """An output file exists and ``--overwrite`` was not given."""


def output_file_options(command: argparse.ArgumentParser, default: str) -> None:
    """``--out FILE`` (``default`` says where it goes without) and ``--overwrite``."""
    command.add_argument("--out", default=None, metavar="FILE", help=f"the file (default: {default})")
    command.add_argument("--overwrite", action="store_true", help="replace the file if it exists")


def output_file(arguments: argparse.Namespace, default: Path) -> Path:
    """``--out`` or ``default``; an `ExistingOutputError` where it exists and ``--overwrite`` is not given."""
    out = Path(arguments.out) if arguments.out else default
    if out.exists() and not arguments.overwrite:
        raise ExistingOutputError(f"{out} exists: pass --overwrite to replace it, or --out another file")
    return out
