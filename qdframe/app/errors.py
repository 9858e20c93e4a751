"""What the ``qdframe`` command refuses in one line and exit status 2, rather than with a traceback.

Every floor's error for input a user can fix derives from
`qdframe.core.errors.UserError`, which `qdframe.app.cli.main` prints as
``error: <message>``. A file whose contents fail validation is an `InvalidFile`,
printed as ``<file>: <problems>``, a problem a line.
"""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager

from pydantic import ValidationError

from .sources import format_validation_error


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
