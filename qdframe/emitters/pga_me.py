"""PGA-MAP-Elites' variation: a share of policy-gradient offspring, the rest from the GA."""

from __future__ import annotations

from typing import Literal

from pydantic import Field

from ..core.config import EmitterConfig
from ..core.protocols import Env
from ..core.spaces import AbstractSpace
from .iso_line import IsoLineConfig
from .mixture import Mixture
from .td3 import TD3Config


class PGAMEConfig(EmitterConfig):
    """A `Mixture` of the TD3 emitter (``proportion_pg`` of the batch) and the iso-line GA.

    The paper's setting: half policy gradient, half iso-line, TD3 hyperparameters
    of its table 4. Each member keeps its own options under ``td3`` and ``iso_line``.
    The TD3 member is told about the whole batch (``sees_all``), as QDax's is (``use_all_data``).
    """

    name: Literal["pga-me"] = "pga-me"
    proportion_pg: float = Field(default=0.5, gt=0.0, lt=1.0)
    td3: TD3Config = Field(default_factory=TD3Config)
    iso_line: IsoLineConfig = Field(default_factory=IsoLineConfig)

    def build(self, env: Env, space: AbstractSpace, batch_size: int) -> Mixture:
        """The GA for ``int((1 - proportion_pg) * batch_size)`` offspring, TD3 for the rest (QDax's split)."""
        ga = int((1.0 - self.proportion_pg) * batch_size)
        pg = batch_size - ga
        # TD3's replay buffer takes every transition of the batch, the GA's offspring's too.
        emitters = (self.td3.build(env, space, pg), self.iso_line.build(env, space, ga))
        return Mixture(emitters=emitters, sees_all=(True, False))
