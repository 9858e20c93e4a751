"""The paper's numbers: its tasks, methods and descriptors by qdframe's names, and its tables 1, 2
and 3 as shipped in ``qdframe/data/paper_tables.json``."""

from __future__ import annotations

import json
from importlib import resources
from typing import Any

PAPER_TABLES = resources.files("qdframe") / "data" / "paper_tables.json"
"""The paper's tables 1, 2 and 3, keyed by the paper's method and task names."""

PAPER_TASKS = {
    "walker2d": "Walker 2D",
    "point-maze": "Point-Maze",
    "ant-trap": "Ant-Trap",
    "ant-maze": "Ant-Maze",
}
"""qdframe's env names of the paper's tasks, in the paper's column order."""

PAPER_METHODS = {
    "occupancy": "CVT-ME, Occupancy",
    "custom": "ME, Custom",
    "snapshots": "CVT-ME, Snapshots",
    "aurora": "Aurora",
    "random": "ME, Random",
    "ppo": "PPO",
}
"""The paper's methods by qdframe's descriptor (PPO by its algorithm), in the paper's row order."""

PAPER_DESCRIPTORS = {
    "occupancy": "occupancy",
    "last-position": "custom",
    "foot-contact": "custom",
    "snapshots": "snapshots",
    "autoencoder": "aurora",
    "random": "random",
}
"""The `PAPER_METHODS` key of each descriptor the paper compares (custom: its task's own descriptor)."""

KEY_FIGURES = ("top score", "s/gen", "QD score", "mean score", "coverage (%)")
"""The columns of the paper's table 3."""


def load_paper_tables() -> dict[str, Any]:
    """The paper's tables 1 (``solved``), 2 (``best``) and 3 (``key_figures``), as shipped."""
    return json.loads(PAPER_TABLES.read_text())
