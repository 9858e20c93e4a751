"""What the ``qdframe`` command refuses in one line and exit status 2, rather than with a traceback.

Each floor raises its own error for what it cannot do as given (a config that
cannot be read, a run that cannot start, a directory without finished runs);
`USER_ERRORS` lists them once, and `qdframe.app.cli.main` prints any of them as
``error: <message>``. A file whose contents fail validation is an `InvalidFile`,
printed as ``<file>: <problems>``, a problem a line.
"""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager

from pydantic import ValidationError

from ..analysis.finished_run import FinishedRunError
from ..analysis.report import ReportError
from ..engine.assembly import ComponentBuildError
from ..engine.checkpoint import ResumeError
from ..engine.devices import DeviceCountError
from ..engine.distributed import DistributedError
from ..engine.memory import OutOfMemoryError
from ..engine.outputs import OutputDirectoryError
from ..loggers import MissingPackageError
from .sources import ConfigError, format_validation_error
from .study import StudyError

USER_ERRORS: tuple[type[Exception], ...] = (
    ConfigError,
    StudyError,
    ReportError,
    FinishedRunError,
    # what a run refuses before it starts
    ComponentBuildError,
    OutputDirectoryError,
    MissingPackageError,
    DeviceCountError,
    DistributedError,
    OutOfMemoryError,
    ResumeError,
)
"""The errors the command prints as ``error: <message>`` (exit status 2)."""


class InvalidFile(Exception):
    """A config or study file that fails validation; its message is ``<file>: <problems>``."""

    def __init__(self, source: str, error: ValidationError) -> None:
        super().__init__(f"{source}: {format_validation_error(error)}")


@contextmanager
def validating(source: str) -> Iterator[None]:
    """Turn a validation error inside into an `InvalidFile` of ``source``, naming the file it came from."""
    try:
        yield
    except ValidationError as error:
        raise InvalidFile(source, error) from error
