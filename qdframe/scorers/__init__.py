"""Scorers (the `Scorer` protocol)."""

from .rollout import RolloutScorer, RolloutScorerConfig

__all__ = ["RolloutScorer", "RolloutScorerConfig"]
