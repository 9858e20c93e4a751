"""Policies: the genotypes that emitters vary."""

from .mlp import MLPConfig, MLPFactory, MLPPolicy

__all__ = ["MLPConfig", "MLPFactory", "MLPPolicy"]
