"""Emitters (the `Emitter` protocol)."""

from .cma_es import CMAES, CMAESConfig, CMAESState
from .dcrl_me import DCRL, DCRLMEConfig, DCRLState
from .iso_line import IsoLine, IsoLineConfig
from .mixture import Mixture
from .pga_me import PGAMEConfig
from .td3 import TD3, QNetwork, TD3Config, TD3State, TwinCritic

__all__ = [
    "CMAES",
    "TD3",
    "CMAESConfig",
    "CMAESState",
    "DCRL",
    "DCRLMEConfig",
    "DCRLState",
    "IsoLine",
    "IsoLineConfig",
    "Mixture",
    "PGAMEConfig",
    "QNetwork",
    "TD3Config",
    "TD3State",
    "TwinCritic",
]
