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
# # Reading a study: Point-Maze as the authors ran it
#
# A study's report leaves its tables as CSV files and each run's record (its config and
# `metrics.csv`) in the repository. This notebook reads the committed study of
# [Point-Maze as the authors ran it](../../results/pointmaze-authors/report/) with
# pandas: the solved counts beside the paper's, the best-fitness curves of every
# method over its seeds, and the Mann-Whitney U tests. Nothing is rerun.

# %%
from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np
import pandas as pd

import qdframe

# The study as committed in qdframe's repository (this notebook runs from a clone of it)
study = Path(qdframe.__file__).resolve().parents[1] / "docs" / "results" / "pointmaze-authors"
tables = study / "tables"
sorted(path.name for path in tables.glob("*.csv"))

# %% [markdown]
# ## Solved counts
#
# Table 1: how many of each method's runs reached Point-Maze's solved threshold
# (best fitness -30), beside the paper's 10 runs. The difference is in percentage
# points of runs solved.

# %%
solved = pd.read_csv(tables / "solved.csv", keep_default_na=False)
solved

# %% [markdown]
# The same counts as numbers, most solved first:

# %%
counts = solved["point-maze"].str.split("/", expand=True).astype(int)
solved.assign(solved=counts[0], runs=counts[1], share=counts[0] / counts[1]).sort_values(
    "share", ascending=False
)[["method", "solved", "runs", "share"]]

# %% [markdown]
# ## Curves
#
# Every run's record holds its `metrics.csv`; here they are read into one long table
# (method, seed, generation, best fitness) and drawn as each method's median over
# seeds, with the range between the lowest and highest seed shaded.

# %%
records = study / "records" / "point-maze"
curves = pd.concat(
    pd.read_csv(seed / "metrics.csv").assign(method=method.name, seed=int(seed.name.removeprefix("seed")))
    for method in sorted(records.iterdir())
    for seed in sorted(method.iterdir())
)
curves.groupby("method")["seed"].nunique()

# %%
methods = ["occupancy", "custom", "pga-occupancy", "pga-custom", "aurora", "random"]
figure, axes = plt.subplots(figsize=(7, 4.5), layout="constrained")
for method in methods:
    runs = curves[curves["method"] == method]
    per_seed = runs.pivot(index="generation", columns="seed", values="max_fitness")
    line = axes.plot(per_seed.index, per_seed.median(axis=1), label=method)[0]
    low, high = per_seed.min(axis=1), per_seed.max(axis=1)
    axes.fill_between(per_seed.index, low, high, alpha=0.15, color=line.get_color())
axes.axhline(-30, color="black", linestyle="--", linewidth=1, label="solved (-30)")
_ = axes.set(xlabel="generation", ylabel="best fitness", title="Point-Maze, median and range over seeds")
_ = axes.legend(fontsize=8, ncols=2)

# %% [markdown]
# ## Tests
#
# The two-sided Mann-Whitney U tests of the runs' best fitness between every two
# methods, as the report computed them. Here the pairs that differ at p < 0.01:

# %%
tests = pd.read_csv(tables / "mann_whitney.csv", keep_default_na=False)
tests[tests["p"] < 0.01].sort_values("p")[["method a", "method b", "runs a", "runs b", "U", "p"]]

# %% [markdown]
# and, computed again from the records with SciPy for one pair, the same statistic:

# %%
from scipy.stats import mannwhitneyu

final = curves.sort_values("generation").groupby(["method", "seed"]).last()["max_fitness"]
test = mannwhitneyu(final["occupancy"], final["random"], alternative="two-sided")
pair = tests[(tests["method a"] == "occupancy") & (tests["method b"] == "random")]
print(f"recomputed U = {test.statistic:.1f}, p = {test.pvalue:.3g}; the report's U = {pair['U'].item():.1f}")
assert np.isclose(test.statistic, pair["U"].item())
