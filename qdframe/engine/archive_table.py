"""An archive as a table: one row per elite, for pandas, files and the peers' tools.

`archive_table` reads any archive on the host (a live one, or a finished run's)
into a `pandas.DataFrame` indexed by ``niche``: the elite's ``fitness``, each
descriptor coordinate (``descriptor_0`` ...), the niche's centre where the
archive has one (a CVT centroid, a grid cell's midpoint: ``centroid_0`` ...),
CMA-MAE's ``threshold`` where it keeps one, each extra's values
(``extra_<path>_0`` ...) and, when asked, the genotype's parameters as one flat
vector (``genotype_0`` ...). Columns follow pyribs' ``ArchiveDataFrame``
naming with qdframe's words (descriptor for measures, fitness for objective).
Every run writes it beside ``archive.npz`` as ``archive.parquet``.
"""

from __future__ import annotations

from pathlib import Path

import equinox as eqx
import jax
import numpy as np
import pandas as pd
from jax.flatten_util import ravel_pytree
from jaxtyping import Array, Float

from ..archives.threshold import ThresholdArchive
from ..core.protocols import Archive
from ..core.types import Genotypes


def archive_table(archive: Archive, *, genotypes: bool = False) -> pd.DataFrame:
    """The filled niches of ``archive``, one row each, indexed by niche (the slot, unstructured).

    Genotypes are left out unless ``genotypes``: a policy has thousands of weights.
    """
    filled = np.asarray(archive.filled)
    niches = np.flatnonzero(filled)
    columns: dict[str, np.ndarray] = {"fitness": np.asarray(archive.fitness)[niches]}
    columns |= _numbered("descriptor", np.asarray(archive.descriptors)[niches])
    centres = niche_centres(archive)
    if centres is not None:
        columns |= _numbered("centroid", centres[niches])
    thresholds = getattr(archive, "thresholds", None)
    if thresholds is not None:
        columns["threshold"] = np.asarray(thresholds)[niches]
    paths, _ = jax.tree_util.tree_flatten_with_path(archive.extras)
    for path, leaf in paths:
        name = "extra_" + "_".join(str(getattr(part, "key", getattr(part, "idx", part))) for part in path)
        columns |= _numbered(name, np.asarray(leaf)[niches].reshape(niches.size, -1))
    if genotypes:
        columns |= _numbered("genotype", np.asarray(flat_genotypes(archive.genotypes))[niches])
    return pd.DataFrame(columns, index=pd.Index(niches, name="niche"))


def flat_genotypes(genotypes: Genotypes) -> Float[Array, "niche genotype"]:
    """Each row's genotype as one vector: its arrays flattened as ``ravel_pytree`` does (QDax's layout)."""
    arrays = eqx.filter(genotypes, eqx.is_array)
    return jax.vmap(lambda row: ravel_pytree(row)[0])(arrays)


def archive_of_elites(archive: Archive) -> Archive:
    """The archive that holds the elites: CMA-MAE's threshold archive keeps them in ``elites``."""
    return archive.elites if isinstance(archive, ThresholdArchive) else archive


def niche_centres(archive: Archive) -> Float[np.ndarray, "niche descriptor"] | None:
    """Each niche's centre: a CVT archive's centroid, a grid cell's midpoint; ``None`` for neither."""
    elites = archive_of_elites(archive)
    centroids = getattr(elites, "centroids", None)
    if centroids is not None:
        return np.asarray(centroids)
    cells = getattr(elites, "cells", None)
    if cells is None:
        return None
    low, high = np.asarray(elites.low, np.float64), np.asarray(elites.high, np.float64)
    grid = np.stack(np.unravel_index(np.arange(int(np.prod(cells))), cells), axis=1)
    centres = low + (grid + 0.5) * (high - low) / np.asarray(cells)  # in float64, then the archive's dtype
    return centres.astype(np.asarray(elites.low).dtype)


def save_archive_table(path: str | Path, archive: Archive) -> None:
    """``archive_table(archive)`` as a Parquet file (genotypes left out: they are in ``archive.npz``)."""
    archive_table(archive).to_parquet(path)


def _numbered(prefix: str, values: np.ndarray) -> dict[str, np.ndarray]:
    return {f"{prefix}_{i}": values[:, i] for i in range(values.shape[1])}
