"""Importing qdframe leaves the process as it was: matplotlib's backend, pyplot, and stdout."""

import subprocess
import sys

import pytest

PLOT_ONE_FIGURE = """
import matplotlib
matplotlib.use("svg")
import sys, tempfile, pathlib
import numpy as np
import qdframe, qdframe.engine.plots, qdframe.analysis.report
qdframe.engine.plots.plot_progress(
    {"generation": np.arange(3), "max_fitness": np.zeros(3), "coverage": np.ones(3)},
    -30.0,
    pathlib.Path(tempfile.mkdtemp()) / "progress.png",
)
print(matplotlib.get_backend(), "matplotlib.pyplot" in sys.modules)
"""


def _python(code: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)


@pytest.mark.slow
def test_plotting_keeps_the_users_backend_and_never_imports_pyplot():
    assert _python(PLOT_ONE_FIGURE).stdout.split() == ["svg", "False"]


@pytest.mark.slow
def test_importing_qdframe_prints_nothing():
    """Brax's import of mujoco's MJX prints two lines about NVIDIA's Warp; qdframe drops them."""
    assert _python("import qdframe; import brax.envs").stdout == ""
