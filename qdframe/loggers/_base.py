"""What the optional loggers share: their package's import, and rows as scalars at a step."""

from __future__ import annotations

import importlib
from collections.abc import Iterator
from types import ModuleType

from ..core.errors import UserError
from ..core.types import MetricRows


class MissingPackageError(ImportError, UserError):
    """A logger's optional package is not installed; the message names the extra that installs it."""


def import_optional(module: str, extra: str) -> ModuleType:
    """``module``, which the ``qdframe[extra]`` extra installs, or a `MissingPackageError` saying so."""
    try:
        return importlib.import_module(module)
    except ImportError as error:
        raise MissingPackageError(
            f"the {extra} logger needs {module}, which is not installed: pip install 'qdframe[{extra}]'"
        ) from error


def scalar_rows(rows: MetricRows) -> Iterator[tuple[int, dict[str, float]]]:
    """Each row as its step and its other values, for backends that plot scalars against a step.

    The step is the row's generation, rounded down to the whole generation it
    falls in where it is fractional (PPO's: transitions over one generation's).
    Values a run does not have (``None``) are left out.
    """
    for values in zip(*rows.values(), strict=True):
        row = dict(zip(rows, values, strict=True))
        step = int(row.pop("generation"))
        yield step, {name: float(value) for name, value in row.items() if value is not None}
