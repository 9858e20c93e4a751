# ---
# jupyter:
#   jupytext:
#     formats: py:percent
#   kernelspec:
#     display_name: Python 3
#     language: python
#     name: python3
# ---

# %% [markdown]
# # A first run in Python
#
# Build an experiment from a preset, run it, and read its archive as a table: one row
# per elite, with its fitness and descriptor. The sizes here are a notebook's (a
# minute on a laptop CPU); the preset's own are the paper's.

# %%
import tempfile
from pathlib import Path

import pandas as pd

from qdframe import Experiment
from qdframe.analysis.finished_run import load_run
from qdframe.app.sources import load_raw

# %% [markdown]
# `load_raw` reads a preset as the `qdframe` command does; the experiment is validated
# as a whole (a bad field fails here, naming its path). `pointmaze-custom` is
# MAP-Elites with the iso-line GA on Point-Maze, described by the final position.

# %%
out = Path(tempfile.mkdtemp()) / "first-run"
raw = load_raw("pointmaze-custom") | {
    "generations": 60,
    "batch_size": 64,
    "log_every": 20,
    "output_dir": str(out),
}
experiment = Experiment.model_validate(raw)
result = experiment.run(progress=False)
print(f"best fitness {result.best_fitness:.2f} after {int(result.metrics['generation'][-1])} generations")

# %% [markdown]
# The run wrote its archive (`archive.npz`, and the same elites as `archive.parquet`),
# its metrics per logged generation (`metrics.csv`) and its plots. `load_run` opens it
# again; `data()` is the archive as a pandas DataFrame indexed by niche.

# %%
run = load_run(out)
elites = run.data()
elites.head()

# %%
elites[["fitness", "descriptor_0", "descriptor_1"]].describe()

# %% [markdown]
# A table filters and sorts as any DataFrame does: here the ten best elites, and where
# in the maze they end.

# %%
elites.nlargest(10, "fitness")[["fitness", "descriptor_0", "descriptor_1"]]

# %%
axes = elites.plot.scatter(
    x="descriptor_0", y="descriptor_1", c="fitness", colormap="magma", figsize=(5, 4.5), s=12
)
_ = axes.set(xlim=(-1, 1), ylim=(-1, 1), xlabel="final x", ylabel="final y", title=f"{len(elites)} elites")

# %% [markdown]
# The metrics are a table too: `run.metrics` holds the columns of `metrics.csv`.

# %%
pd.DataFrame(run.metrics).set_index("generation")[["max_fitness", "qd_score", "coverage"]]
