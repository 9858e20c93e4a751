"""The array types of qdframe's signatures, for plugins: `qdframe.core.types` under its public name."""

from .core.types import (
    AddStatus,
    Bounds,
    Descriptors,
    Evaluation,
    Fitness,
    Genotypes,
    Improvement,
    Key,
    Keys,
    Layout,
    MetricRows,
    Metrics,
    Rollout,
    Scalar,
    policy_keys,
    population_size,
)

__all__ = [
    "AddStatus",
    "Bounds",
    "Descriptors",
    "Evaluation",
    "Fitness",
    "Genotypes",
    "Improvement",
    "Key",
    "Keys",
    "Layout",
    "MetricRows",
    "Metrics",
    "Rollout",
    "Scalar",
    "policy_keys",
    "population_size",
]
