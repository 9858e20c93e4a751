"""Make the small runs of docs/pictures.md and draw each picture of it (docs/images/pictures/*.png).

Six short runs (Point-Maze with a 2-D grid, a 4-D grid of snapshots, a CVT
archive, a 10-d snapshot descriptor and the occupancy descriptor; the
Archimedean spiral's 1-D arc length) go to ``--runs``; each picture is drawn
from the finished run as ``qdframe plot`` draws it, and kept in 256 colours (under
150 kB each). Runs already there are drawn again, not rerun. A few minutes on two CPU cores.

    python scripts/docs_pictures.py
"""

from __future__ import annotations

import argparse
from pathlib import Path

from PIL import Image

from qdframe import Experiment, load_run
from qdframe.analysis.archive_plots import Kind, plot_run, plot_run_curves

OUT = Path(__file__).resolve().parent.parent / "docs" / "images" / "pictures"

MAZE = {
    "env": {"name": "point-maze", "episode_length": 100},
    "policy": {"name": "mlp", "hidden": [8]},
    "emitter": {"name": "iso-line", "iso_sigma": 0.005, "line_sigma": 0.05},
    "batch_size": 64,
    "generations": 150,
    "log_every": 10,
}
RUNS: dict[str, tuple[dict, Kind]] = {
    "maze-grid": (
        MAZE | {"descriptor": {"name": "last-position"}, "archive": {"name": "grid", "cells": [24, 24]}},
        "grid-heatmap",
    ),
    "maze-grid-4d": (
        MAZE
        | {"descriptor": {"name": "snapshots", "n": 2}, "archive": {"name": "grid", "cells": [5, 5, 5, 5]}},
        "grid-heatmap",
    ),
    "maze-cvt": (
        MAZE
        | {
            "descriptor": {"name": "last-position"},
            "archive": {"name": "cvt", "centroids": 256, "samples": 20000},
        },
        "cvt-heatmap",
    ),
    "maze-snapshots": (
        MAZE
        | {
            "descriptor": {"name": "snapshots", "n": 5},
            "archive": {"name": "cvt", "centroids": 256, "samples": 20000},
        },
        "parallel-axes",
    ),
    "maze-occupancy": (
        MAZE
        | {
            "descriptor": {"name": "occupancy", "bins": 128, "samples": 20000},
            "archive": {"name": "cvt", "centroids": 256, "generator": "dirichlet"},
        },
        "occupancy-bins",
    ),
    "spiral-arc-length": (
        {
            "env": {"name": "archimedean-spiral", "parameterization": "angle", "measures": "geodesic"},
            "policy": {"name": "vector", "init": "centre"},
            "scorer": {"name": "function"},
            "descriptor": {"name": "measures"},
            "archive": {"name": "grid", "cells": [60]},
            "emitter": {"name": "iso-line", "iso_sigma": 0.628, "line_sigma": 0.05},
            "batch_size": 32,
            "generations": 40,
            "log_every": 10,
        },
        "grid-heatmap",
    ),
}
CURVES = ("maze-grid", "maze-cvt", "maze-snapshots", "maze-occupancy")
"""The runs whose curves share one figure."""


def drawn(path: Path) -> None:
    """Keep the picture at ``path`` small for the docs: 256 colours, which the eye does not tell apart."""
    Image.open(path).convert("RGB").quantize(colors=256).save(path, optimize=True)
    print(f"wrote {path} ({path.stat().st_size // 1000} kB)")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=Path, default=Path("runs/docs-pictures"), help="where the runs go")
    arguments = parser.parse_args()
    OUT.mkdir(parents=True, exist_ok=True)
    for name, (config, kind) in RUNS.items():
        directory = arguments.runs / name
        if not (directory / "archive.npz").is_file():
            Experiment.model_validate(config | {"output_dir": str(directory)}).run(progress=False)
        plot_run(load_run(directory), kind, OUT / f"{name}-{kind}.png")
        drawn(OUT / f"{name}-{kind}.png")
    plot_run_curves([load_run(arguments.runs / name) for name in CURVES], OUT / "curves.png")
    drawn(OUT / "curves.png")


if __name__ == "__main__":
    main()
