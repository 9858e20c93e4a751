"""Emitters (the `Emitter` protocol)."""

from .iso_line import IsoLine, IsoLineConfig
from .mixture import Mixture
from .pga_me import PGAMEConfig
from .td3 import TD3, QNetwork, TD3Config, TD3State, TwinCritic

__all__ = [
    "TD3",
    "IsoLine",
    "IsoLineConfig",
    "Mixture",
    "PGAMEConfig",
    "QNetwork",
    "TD3Config",
    "TD3State",
    "TwinCritic",
]
