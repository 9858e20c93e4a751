"""Tasks (the `Env` protocol)."""

from .point_maze import PointMaze, PointMazeConfig

__all__ = ["PointMaze", "PointMazeConfig"]
