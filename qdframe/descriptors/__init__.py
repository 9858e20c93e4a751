"""Behaviour descriptors (the `Descriptor` protocol)."""

from ._autoencoders import AbstractAutoencoder, LSTMAutoencoder, MLPAutoencoder
from ._fixed import AbstractFixedDescriptor
from .autoencoder import Autoencoder, AutoencoderConfig, AutoencoderState
from .foot_contact import FootContact, FootContactConfig
from .last_position import LastPosition, LastPositionConfig
from .occupancy import Occupancy, OccupancyConfig
from .random import RandomConfig, RandomNiche
from .snapshots import Snapshots, SnapshotsConfig

__all__ = [
    "AbstractAutoencoder",
    "Autoencoder",
    "AutoencoderConfig",
    "AutoencoderState",
    "LSTMAutoencoder",
    "MLPAutoencoder",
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
