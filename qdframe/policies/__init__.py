"""Policies: the genotypes that emitters vary."""

from .mlp import MLPConfig, MLPPolicy

__all__ = ["MLPConfig", "MLPPolicy"]
