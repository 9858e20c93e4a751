"""Base classes of component configurations (pydantic, validated before any compile).

Every registered component is a config class whose ``name`` is a
``Literal`` of its registered name and whose ``build`` makes the equinox module.
One base per protocol fixes what ``build`` receives, so that plugins know
exactly what to implement.
"""

from __future__ import annotations

import abc

from collections.abc import Callable
from typing import ClassVar

from pydantic import BaseModel, ConfigDict

from .protocols import Archive, Descriptor, Emitter, Env, Scorer
from .types import Genotypes, Key


class ComponentConfig(BaseModel):
    """A component chosen by ``name``, with its own options; unknown keys are refused."""

    model_config = ConfigDict(extra="forbid", frozen=True)
    group: ClassVar[str]
    name: str


class EnvConfig(ComponentConfig):
    group: ClassVar[str] = "envs"

    @abc.abstractmethod
    def build(self) -> Env:
        ...


class PolicyConfig(ComponentConfig):
    """Builds a function ``key -> policy``: one call makes one (unbatched) policy."""

    group: ClassVar[str] = "policies"

    @abc.abstractmethod
    def build(self, env: Env) -> Callable[[Key], Genotypes]:
        ...


class ScorerConfig(ComponentConfig):
    group: ClassVar[str] = "scorers"

    @abc.abstractmethod
    def build(self, env: Env, *, key: Key) -> Scorer:
        ...


class DescriptorConfig(ComponentConfig):
    group: ClassVar[str] = "descriptors"

    @abc.abstractmethod
    def build(self, env: Env, *, key: Key) -> Descriptor:
        ...


class ArchiveConfig(ComponentConfig):
    group: ClassVar[str] = "archives"

    @abc.abstractmethod
    def build(self, descriptor: Descriptor, genotype_example: Genotypes, *, key: Key) -> Archive:
        ...


class EmitterConfig(ComponentConfig):
    group: ClassVar[str] = "emitters"

    @abc.abstractmethod
    def build(self, batch_size: int) -> Emitter:
        ...


CONFIG_BASES: dict[str, type[ComponentConfig]] = {
    base.group: base
    for base in (EnvConfig, PolicyConfig, ScorerConfig, DescriptorConfig, ArchiveConfig, EmitterConfig)
}
"""The entry-point group suffix of each protocol and the base its configs derive from."""
