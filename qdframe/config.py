"""Config base classes for plugins' components: `qdframe.core.config` under its public name."""

from .core.config import (
    CONFIG_BASES,
    AlgorithmConfig,
    ArchiveConfig,
    ComponentConfig,
    DescriptorConfig,
    EmitterConfig,
    EnvConfig,
    LoggerConfig,
    PolicyConfig,
    ScorerConfig,
)

__all__ = [
    "AlgorithmConfig",
    "ArchiveConfig",
    "CONFIG_BASES",
    "ComponentConfig",
    "DescriptorConfig",
    "EmitterConfig",
    "EnvConfig",
    "LoggerConfig",
    "PolicyConfig",
    "ScorerConfig",
]
