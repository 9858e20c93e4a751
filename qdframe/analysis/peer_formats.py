"""An archive in its peers' formats: a pyribs archive to draw, a QDax repertoire's arrays and files.

`to_ribs` gives a pyribs ``GridArchive`` or ``CVTArchive`` holding the same elites in
the same cells, for ``ribs.visualize``'s heatmaps and pyribs' own scores
(``qdframe[ribs]``; importing qdframe never imports ribs). `to_qdax` and
`from_qdax` give and take QDax 0.5.0's ``MapElitesRepertoire`` arrays; `save_qdax`
and `load_qdax` write and read the directory of ``.npy`` files that QDax's
``repertoire.save(path)`` wrote and ``MapElitesRepertoire.load(reconstruction_fn,
path)`` read, up to QDax 0.4.1 (0.5.0 dropped both methods). A genotype travels as
one vector per elite, its arrays flattened as ``jax.flatten_util.ravel_pytree``
flattens them, QDax's own layout.

Grid and CVT archives convert, and a threshold archive (CMA-MAE's) over either as its
best elites, without its thresholds; an unstructured archive has no counterpart
among these formats, and a CVT archive niched by the earth mover's distance
(``transport``) none whose cells are its own.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING, NamedTuple

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
from jax.flatten_util import ravel_pytree
from jaxtyping import Array, Float, Int

from ..archives import CVTArchive, GridArchive
from ..core.errors import UserError
from ..core.optional import Extra
from ..core.protocols import Archive
from ..core.types import Genotypes
from ..engine.archive_table import archive_of_elites, flat_genotypes, niche_centres

if TYPE_CHECKING:
    from ribs.archives import ArchiveBase

RIBS = Extra("ribs", "ribs")
"""pyribs, with its plots: ``pip install 'qdframe[ribs]'``; `to_ribs` loads it, nothing else does."""

CONVERTIBLE = "a GridArchive, a CVTArchive without transport, or a ThresholdArchive over either"
"""The archive kinds that convert, as the refusal of any other names them."""

QDAX_FILES = ("genotypes", "fitnesses", "descriptors", "centroids")
"""The ``.npy`` files of a saved QDax repertoire, ``<name>.npy`` each."""

NUDGES = (1e-6, 1e-5, 1e-4, 1e-3)
"""How far (a fraction of the way to its cell's centre) an elite's measures move, at most, for pyribs
to find it in its qdframe cell: rounding only, never a move that a heatmap would show."""


class PeerFormatError(ValueError, UserError):
    """An archive, repertoire or directory that does not convert; the message names why and what would."""


def tessellated(archive: Archive, peer: str) -> GridArchive | CVTArchive:
    """The grid or CVT archive of ``archive`` (a threshold archive's best elites); refused for others.

    ``peer`` names the format for the error message.
    """
    elites = archive_of_elites(archive)
    if isinstance(elites, CVTArchive) and elites.transport is not None:
        raise PeerFormatError(
            f"this CVT archive finds niches by the earth mover's distance, {peer}'s by the Euclidean one, "
            f"so its elites would change cells; convert {CONVERTIBLE}"
        )
    if not isinstance(elites, GridArchive | CVTArchive):
        raise PeerFormatError(f"{type(archive).__name__} has no {peer} counterpart; convert {CONVERTIBLE}")
    return elites


def unflattened_genotypes(flat: Float[Array, "niche genotype"], like: Genotypes) -> Genotypes:
    """``flat``'s rows as genotypes structured as ``like``'s (any number of rows): `flat_genotypes` undone."""
    arrays, rest = eqx.partition(like, eqx.is_array)
    example_vector, unravel = ravel_pytree(jax.tree.map(lambda leaf: leaf[0], arrays))
    if flat.ndim != 2 or flat.shape[1] != example_vector.shape[0]:
        raise PeerFormatError(
            f"genotypes of shape {flat.shape} do not flatten the archive's genotypes "
            f"({example_vector.shape[0]} numbers each); load them into an archive of the run's genotypes"
        )
    return eqx.combine(jax.vmap(unravel)(jnp.asarray(flat, example_vector.dtype)), rest)


def to_ribs(
    archive: Archive, *, qd_score_offset: float = 0.0, ranges: Sequence[tuple[float, float]] | None = None
) -> ArchiveBase:
    """A pyribs archive holding ``archive``'s elites in the same cells, to draw with ``ribs.visualize``.

    A grid archive gives a ``GridArchive`` over its ``low``, ``high`` and ``cells``
    (``epsilon`` 0: qdframe's cells have none; both number cells in C order), a CVT
    archive a ``CVTArchive`` over its centroids, in their order; ``ranges`` are a
    CVT archive's measure bounds (default: the box around its centroids and
    elites), its heatmap's axes. Each elite's solution is its genotype flattened
    (`flat_genotypes`), its objective the fitness, its measures the descriptor.
    Where pyribs' float64 arithmetic puts an elite across a cell boundary from
    qdframe's float32 one, its measures move towards its cell's centre or centroid
    by the least of `NUDGES` that brings it home; an elite that no such move
    brings home (an approximate search's) is refused. ``qd_score_offset`` is
    pyribs' (its ``stats`` then report the run's QD score).
    """
    elites = tessellated(archive, "pyribs")
    ribs = RIBS.load("qdframe.analysis.peer_formats.to_ribs")
    rows = np.flatnonzero(np.asarray(elites.filled))
    solutions = np.asarray(flat_genotypes(elites.genotypes))[rows]
    fitness = np.asarray(elites.fitness, np.float64)[rows]
    descriptors = np.asarray(elites.descriptors, np.float64)[rows]
    common = {
        "solution_dim": solutions.shape[1],
        "solution_dtype": solutions.dtype,
        "qd_score_offset": qd_score_offset,
    }
    if isinstance(elites, GridArchive):
        if ranges is not None:
            raise PeerFormatError("ranges are a CVT archive's; a grid archive's are its low and high")
        bounds = list(zip(np.asarray(elites.low).tolist(), np.asarray(elites.high).tolist(), strict=True))
        peer = ribs.archives.GridArchive(dims=elites.cells, ranges=bounds, epsilon=0.0, **common)
        anchors = np.asarray(niche_centres(elites), np.float64)[rows]
    else:
        centroids = np.asarray(elites.centroids, np.float64)
        if ranges is None:
            points = np.concatenate([centroids, descriptors])
            ranges = list(zip(points.min(axis=0).tolist(), points.max(axis=0).tolist(), strict=True))
        peer = ribs.archives.CVTArchive(centroids=centroids, ranges=ranges, **common)
        anchors = centroids[rows]
    if rows.size:
        peer.add(solutions, fitness, placed(peer, descriptors, rows, anchors))
    return peer


def placed(
    peer: ArchiveBase,
    measures: Float[np.ndarray, "elite descriptor"],
    cells: Int[np.ndarray, " elite"],
    anchors: Float[np.ndarray, "elite descriptor"],
) -> Float[np.ndarray, "elite descriptor"]:
    """``measures``, each moved by the least of `NUDGES` towards its anchor that puts it in its ``cells``."""
    moved = measures
    for fraction in NUDGES:
        astray = peer.index_of(moved) != cells
        if not astray.any():
            return moved
        moved = np.where(astray[:, None], measures + fraction * (anchors - measures), moved)
    astray = peer.index_of(moved) != cells
    if astray.any():
        shown = ", ".join(map(str, cells[astray][:5])) + (", ..." if astray.sum() > 5 else "")
        raise PeerFormatError(
            f"pyribs finds {astray.sum()} of the {cells.size} elites in other cells than theirs (niches "
            f"{shown}), also moved {NUDGES[-1]} of the way to their cell's centre: a CVT archive searched "
            "approximately keeps elites off their nearest centroid's cell, pyribs' cell; convert one "
            "searched exactly (search='exact')"
        )
    return moved


class QDaxRepertoire(NamedTuple):
    """The arrays of a QDax 0.5.0 ``MapElitesRepertoire``, in its layout.

    ``genotypes``: a pytree, a leading niche axis on each array; ``fitnesses``: shape
    ``(niche, 1)``, ``-inf`` in an empty cell; ``descriptors``: 0 in an empty cell (QDax's
    ``init_default``); ``centroids``: the cells' centroids (a grid's cell centres), by
    whose nearest QDax places a descriptor. ``MapElitesRepertoire(**repertoire._asdict(),
    extra_scores={}, keys_extra_scores=())`` makes the repertoire.
    """

    genotypes: Genotypes
    fitnesses: Float[Array, "niche 1"]
    descriptors: Float[Array, "niche descriptor"]
    centroids: Float[Array, "niche descriptor"]


def to_qdax(archive: Archive) -> QDaxRepertoire:
    """``archive``'s elites as QDax 0.5.0's repertoire arrays, row for row (a grid's centroids: centres)."""
    elites = tessellated(archive, "QDax")
    centroids = jnp.asarray(niche_centres(elites))
    # an empty row of qdframe's is QDax's already: fitness -inf, zero descriptors and genotype
    return QDaxRepertoire(elites.genotypes, elites.fitness[:, None], elites.descriptors, centroids)


def from_qdax(repertoire: QDaxRepertoire, like: CVTArchive) -> CVTArchive:
    """A QDax repertoire (JAX or NumPy arrays) as a CVT archive over its centroids, row for row.

    ``like`` is a CVT archive of the run's genotypes (its search is kept; its
    centroids, any number, are replaced) and without extras, which QDax does not
    keep. Fitnesses of shape ``(niche,)`` (QDax up to 0.4) or ``(niche, 1)`` (0.5)
    both read; a cell whose fitness is ``-inf`` is empty, as in qdframe.
    """
    if not isinstance(like, CVTArchive) or like.transport is not None:
        raise PeerFormatError(
            f"a QDax repertoire loads into a CVT archive without transport, not {type(like).__name__}: "
            "its cells are its centroids' Euclidean Voronoi cells"
        )
    if jax.tree.leaves(like.extras):
        raise PeerFormatError("a QDax repertoire keeps no extras; load it into an archive built without them")
    fitnesses = jnp.asarray(repertoire.fitnesses)
    centroids = jnp.asarray(repertoire.centroids)
    niches = centroids.shape[0]
    if fitnesses.shape not in ((niches,), (niches, 1)):
        raise PeerFormatError(
            f"fitnesses of shape {fitnesses.shape} for {niches} centroids; QDax's are ({niches},) or "
            f"({niches}, 1), one fitness per cell"
        )
    if jnp.shape(repertoire.descriptors) != centroids.shape:
        raise PeerFormatError(
            f"descriptors of shape {jnp.shape(repertoire.descriptors)} for centroids of shape "
            f"{centroids.shape}; QDax keeps one descriptor per cell, in the centroids' space"
        )
    genotypes = jax.tree.map(jnp.asarray, repertoire.genotypes)
    _check_genotypes(genotypes, like.genotypes, niches)
    dtype = like.fitness.dtype
    return eqx.tree_at(
        lambda a: (a.centroids, a.fitness, a.descriptors, a.genotypes),
        like,
        (
            centroids.astype(dtype),
            fitnesses.reshape(niches).astype(dtype),
            jnp.asarray(repertoire.descriptors, dtype),
            jax.tree.map(lambda new, old: new.astype(old.dtype), genotypes, like.genotypes),
        ),
    )


def _check_genotypes(genotypes: Genotypes, like: Genotypes, niches: int) -> None:
    """Refuse genotypes that are not ``niches`` rows of ``like``'s structure and shapes."""
    same_structure = jax.tree.structure(genotypes) == jax.tree.structure(like)
    shapes = [leaf.shape for leaf in jax.tree.leaves(genotypes)]
    wanted = [(niches, *leaf.shape[1:]) for leaf in jax.tree.leaves(like)]
    if not same_structure or shapes != wanted:
        raise PeerFormatError(
            f"the repertoire's genotypes (leaf shapes {shapes}) are not {niches} rows of the archive's "
            f"genotypes (each {[shape[1:] for shape in wanted]}); pass an archive of the run's genotypes"
        )


def save_qdax(archive: Archive, directory: str | Path) -> None:
    """Write ``archive`` as QDax's ``repertoire.save(path)`` did: ``genotypes.npy`` (flattened) and
    ``fitnesses.npy`` (shape ``(niche,)``), ``descriptors.npy``, ``centroids.npy``.

    ``MapElitesRepertoire.load(reconstruction_fn, path)`` of QDax 0.4 reads it (``path``
    is the directory with a trailing ``/``: QDax appends the file names to it); for
    QDax 0.5, load the arrays with NumPy and give ``fitnesses[:, None]``.
    """
    repertoire = to_qdax(archive)
    arrays = {
        "genotypes": flat_genotypes(repertoire.genotypes),
        "fitnesses": repertoire.fitnesses[:, 0],
        "descriptors": repertoire.descriptors,
        "centroids": repertoire.centroids,
    }
    directory = Path(directory)
    directory.mkdir(parents=True, exist_ok=True)
    for name in QDAX_FILES:
        np.save(directory / f"{name}.npy", np.asarray(arrays[name]))


def load_qdax(directory: str | Path, like: CVTArchive) -> CVTArchive:
    """The repertoire QDax saved in ``directory`` (`save_qdax`'s files) as a CVT archive (`from_qdax`).

    ``like``'s genotypes give the structure each flattened genotype is unflattened
    into, as QDax's ``reconstruction_fn`` does.
    """
    directory = Path(directory)
    missing = [name for name in QDAX_FILES if not (directory / f"{name}.npy").is_file()]
    if missing:
        raise PeerFormatError(
            f"{directory} holds no saved QDax repertoire: no {', '.join(f'{name}.npy' for name in missing)} "
            f"(QDax's save writes {', '.join(f'{name}.npy' for name in QDAX_FILES)})"
        )
    arrays = {name: jnp.asarray(np.load(directory / f"{name}.npy")) for name in QDAX_FILES}
    genotypes = unflattened_genotypes(arrays["genotypes"], like.genotypes)
    repertoire = QDaxRepertoire(genotypes, arrays["fitnesses"], arrays["descriptors"], arrays["centroids"])
    return from_qdax(repertoire, like)
