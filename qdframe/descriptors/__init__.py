"""Behaviour descriptors (the `Descriptor` protocol)."""

from ._fixed import AbstractFixedDescriptor
from .foot_contact import FootContact, FootContactConfig
from .last_position import LastPosition, LastPositionConfig
from .occupancy import Occupancy, OccupancyConfig
from .random import RandomConfig, RandomNiche
from .snapshots import Snapshots, SnapshotsConfig

__all__ = [
    "AbstractFixedDescriptor",
    "FootContact",
    "FootContactConfig",
    "LastPosition",
    "LastPositionConfig",
    "Occupancy",
    "OccupancyConfig",
    "RandomConfig",
    "RandomNiche",
    "Snapshots",
    "SnapshotsConfig",
]
