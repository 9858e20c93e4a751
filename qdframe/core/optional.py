"""Optional extras: components whose packages come with ``pip install 'qdframe[EXTRA]'``.

A component's config names its `Extra`; its ``build`` loads the package through
it, so that a missing package fails when the component is built (before a run
writes anything), naming the command that installs it, and ``qdframe list`` and
the tests can ask whether it is there without importing it.
"""

from __future__ import annotations

import importlib
import importlib.util
from types import ModuleType
from typing import NamedTuple

from .errors import UserError


class MissingPackageError(ImportError, UserError):
    """A component's optional package is not installed; the message names the extra that installs it."""


class Extra(NamedTuple):
    """The optional extra ``name`` of qdframe and the top-level ``module`` it installs."""

    name: str
    module: str

    @property
    def install(self) -> str:
        """The command that installs it."""
        return f"pip install 'qdframe[{self.name}]'"

    def installed(self) -> bool:
        """Whether ``module`` can be imported (it is found, not imported)."""
        try:
            return importlib.util.find_spec(self.module) is not None
        except ValueError:  # a module set to None in sys.modules, as tests do to hide one
            return False

    def load(self, needed_by: str) -> ModuleType:
        """``module``, or a `MissingPackageError` saying that ``needed_by`` needs it and how to install it."""
        try:
            return importlib.import_module(self.module)
        except ImportError as error:
            raise MissingPackageError(
                f"{needed_by} needs {self.module}, which is not installed: {self.install}"
            ) from error
