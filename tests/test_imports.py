"""Importing qdframe leaves the process as it was: matplotlib's backend, pyplot, stdout, no JAX backend."""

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


@pytest.mark.slow
def test_importing_qdframe_and_every_component_starts_no_jax_backend():
    """A run over several processes calls ``jax.distributed.initialize`` after importing qdframe."""
    code = (
        "import jax._src.xla_bridge as bridge, qdframe\n"
        "from qdframe.core.registry import GROUPS, components\n"
        "[components(group) for group in GROUPS]\n"
        "print(bool(bridge._backends))"
    )
    assert _python(code).stdout.split() == ["False"]
