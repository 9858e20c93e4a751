"""Algorithms: what an `Experiment` runs (MAP-Elites, or Brax's PPO as the paper's baseline)."""

from .map_elites import MAPElitesConfig
from .ppo import PPOConfig

__all__ = ["MAPElitesConfig", "PPOConfig"]
