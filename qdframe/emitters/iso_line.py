"""The iso-line variation of MAP-Elites (Vassiliades and Mouret, 2018)."""

from __future__ import annotations

from typing import ClassVar, Literal

import equinox as eqx
import jax
from pydantic import Field

from ..core.config import EmitterConfig, TaskKind
from ..core.protocols import Archive, Task
from ..core.spaces import AbstractSpace
from ..core.types import Evaluation, Genotypes, Key


class IsoLine(eqx.Module):
    """Offspring ``x + iso_sigma * N(0, I) + line_sigma * N(0, 1) * (y - x)``.

    ``x`` and ``y`` are elites drawn uniformly from the archive; the isotropic
    term explores around ``x``, the line term moves along the direction to
    another elite, which follows the archive's elite hypervolume. Stateless.
    """

    batch_size: int = eqx.field(static=True)
    iso_sigma: float = eqx.field(static=True)
    line_sigma: float = eqx.field(static=True)

    def init(self, archive: Archive, evaluation: Evaluation, *, key: Key) -> None:
        """Stateless: ``None``."""
        return None

    def ask(self, state: None, archive: Archive, *, key: Key) -> Genotypes:
        """``batch_size`` offspring of uniformly drawn elites."""
        parents_key, partners_key, iso_key, line_key = jax.random.split(key, 4)
        parents = archive.sample(self.batch_size, key=parents_key).genotypes
        partners = archive.sample(self.batch_size, key=partners_key).genotypes
        line = jax.random.normal(line_key, (self.batch_size,))
        leaves, treedef = jax.tree.flatten(parents)
        iso_keys = jax.random.split(iso_key, len(leaves))

        def vary(x: jax.Array, y: jax.Array, k: Key) -> jax.Array:
            broadcast_line = line.reshape((-1,) + (1,) * (x.ndim - 1))
            return (
                x
                + self.iso_sigma * jax.random.normal(k, x.shape)
                + self.line_sigma * broadcast_line * (y - x)
            )

        return jax.tree.unflatten(
            treedef,
            [vary(x, y, k) for x, y, k in zip(leaves, jax.tree.leaves(partners), iso_keys, strict=True)],
        )

    def tell(self, state: None, archive: Archive, evaluation: Evaluation, *, key: Key) -> None:
        """Stateless: ``None``."""
        return None


class IsoLineConfig(EmitterConfig):
    """Iso-line GA with the paper's (QDax's) defaults."""

    name: Literal["iso-line"] = "iso-line"
    tasks: ClassVar[tuple[TaskKind, ...]] = ("episodic", "black-box")
    iso_sigma: float = Field(default=0.005, ge=0.0)
    line_sigma: float = Field(default=0.05, ge=0.0)

    def build(self, env: Task, space: AbstractSpace, batch_size: int) -> IsoLine:
        """The emitter for ``batch_size`` offspring per generation."""
        return IsoLine(batch_size=batch_size, iso_sigma=self.iso_sigma, line_sigma=self.line_sigma)
