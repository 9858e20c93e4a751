"""Tasks (the `Env` protocol): Point-Maze in pure JAX, and the Brax physics tasks."""

from .ant_maze import AntMaze, AntMazeConfig, AntMazeNoJumpConfig
from .ant_trap import AntTrap, AntTrapConfig
from .point_maze import PointMaze, PointMazeConfig
from .walker2d import Walker2D, Walker2DConfig

__all__ = [
    "AntMaze",
    "AntMazeConfig",
    "AntMazeNoJumpConfig",
    "AntTrap",
    "AntTrapConfig",
    "PointMaze",
    "PointMazeConfig",
    "Walker2D",
    "Walker2DConfig",
]
