"""Record a tiny QDax MAP-Elites repertoire, in memory and as QDax saved it, for qdframe's peer-format tests.

Run with the reference environment's Python (QDax 0.5.0, jax 0.4.30), from the repository
root, giving it QDax 0.4.1's wheel (``pip download --no-deps qdax==0.4.1 -d /tmp/qdax041``):

    WHEEL=/tmp/qdax041/qdax-0.4.1-py3-none-any.whl
    /path/to/venv-qdax/bin/python tests/data/record_qdax_repertoire.py $WHEEL

QDax 0.5.0 dropped ``MapElitesRepertoire.save`` and ``load`` (QDax PR #225); 0.4.1 is the
last release that writes and reads a repertoire's directory of ``.npy`` files, so the
files are saved by 0.4.1's own ``save``, run from its wheel in a subprocess (its
``qdax.custom_types`` imports ``jumanji`` for one type alias, and the reference
environment's jumanji does not import on jax 0.4.30: a stand-in module is given instead).

It writes, under ``tests/data/qdax_repertoire/``:

- ``inputs.npz``: the batch offered: ``genotypes/bias`` (40, 2) and ``genotypes/weight``
  (40, 2, 3), ``fitnesses`` (40,), ``descriptors`` (40, 2) in ``[0, 1]^2``; and the 12
  ``centroids`` of QDax's ``compute_cvt_centroids`` (key 0);
- ``v0.5.0.npz``: ``MapElitesRepertoire.init(...)`` of QDax 0.5.0 on it, field by field
  (``fitnesses`` of shape (12, 1), ``descriptors`` 0 in empty cells);
- ``saved/``: QDax 0.4.1's ``init`` of the same batch, and its ``save(path="saved/")``:
  ``genotypes.npy`` (flattened by ``ravel_pytree``), ``fitnesses.npy`` (shape (12,)),
  ``descriptors.npy``, ``centroids.npy``.

``--check DIR`` loads a directory that qdframe's ``save_qdax`` wrote with QDax 0.4.1's own
``MapElitesRepertoire.load(reconstruction_fn, path)``, says whether every array equals
those of ``saved/`` as QDax loads them, and adds the batch again to the loaded repertoire
(nothing may change: every cell already holds the batch's best).
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import types
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np
from jax.flatten_util import ravel_pytree

HERE = Path(__file__).with_name("qdax_repertoire")
BATCH, CENTROIDS = 40, 12


def inputs() -> dict[str, np.ndarray]:
    """The batch and QDax 0.5.0's centroids (``compute_cvt_centroids``, key 0)."""
    from qdax.core.containers.mapelites_repertoire import compute_cvt_centroids

    keys = jax.random.split(jax.random.key(0), 5)
    centroids = compute_cvt_centroids(2, 500, CENTROIDS, 0.0, 1.0, keys[0])
    return {
        "genotypes/bias": np.asarray(jax.random.uniform(keys[1], (BATCH, 2), minval=-1.0, maxval=1.0)),
        "genotypes/weight": np.asarray(jax.random.uniform(keys[2], (BATCH, 2, 3), minval=-1.0, maxval=1.0)),
        "fitnesses": np.asarray(jax.random.normal(keys[3], (BATCH,))),
        "descriptors": np.asarray(jax.random.uniform(keys[4], (BATCH, 2))),
        "centroids": np.asarray(centroids, np.float32),
    }


def batch(data: dict[str, np.ndarray]) -> tuple[dict[str, jax.Array], jax.Array, jax.Array, jax.Array]:
    """Genotypes (a dict, as a Flax model's parameters are), fitnesses, descriptors and centroids."""
    genotypes = {"bias": jnp.asarray(data["genotypes/bias"]), "weight": jnp.asarray(data["genotypes/weight"])}
    return (
        genotypes,
        jnp.asarray(data["fitnesses"]),
        jnp.asarray(data["descriptors"]),
        jnp.asarray(data["centroids"]),
    )


def reconstruction_fn(data: dict[str, np.ndarray]):
    """QDax's way back from a flat genotype: ``ravel_pytree``'s inverse for one genotype."""
    genotypes = batch(data)[0]
    return ravel_pytree(jax.tree.map(lambda leaf: leaf[0], genotypes))[1]


def import_qdax_041() -> types.ModuleType:
    """QDax 0.4.1's ``mapelites_repertoire`` (the wheel is on ``PYTHONPATH``), jumanji stood in for."""
    stand_in = types.ModuleType("jumanji")
    stand_in.types = types.SimpleNamespace(TimeStep=object)
    sys.modules["jumanji"] = stand_in
    import qdax
    from qdax.core.containers import mapelites_repertoire

    assert qdax.__version__ == "0.4.1", qdax.__version__
    return mapelites_repertoire


def save_with_041() -> None:
    """In QDax 0.4.1's process: ``init`` on the recorded batch, ``save`` into ``saved/``, load it back."""
    repertoire_class = import_qdax_041().MapElitesRepertoire
    data = dict(np.load(HERE / "inputs.npz"))
    genotypes, fitnesses, descriptors, centroids = batch(data)
    repertoire = repertoire_class.init(genotypes, fitnesses, descriptors, centroids)
    saved = HERE / "saved"
    saved.mkdir(exist_ok=True)
    repertoire.save(path=f"{saved}/")
    loaded = repertoire_class.load(reconstruction_fn=reconstruction_fn(data), path=f"{saved}/")
    same = jax.tree.map(np.array_equal, loaded, repertoire)
    print(f"QDax 0.4.1 saved {saved}; loaded back equal: {all(jax.tree.leaves(same))}")


def check_with_041(directory: Path) -> None:
    """In QDax 0.4.1's process: load ``directory`` (qdframe's) and ``saved/`` (QDax's) and compare."""
    repertoire_class = import_qdax_041().MapElitesRepertoire
    data = dict(np.load(HERE / "inputs.npz"))
    unflatten = reconstruction_fn(data)
    theirs = repertoire_class.load(reconstruction_fn=unflatten, path=f"{HERE / 'saved'}/")
    ours = repertoire_class.load(reconstruction_fn=unflatten, path=f"{directory}/")
    for name in ("genotypes", "fitnesses", "descriptors", "centroids"):
        equal = jax.tree.map(
            lambda a, b: a.shape == b.shape and a.dtype == b.dtype and np.array_equal(a, b),
            getattr(ours, name),
            getattr(theirs, name),
        )
        print(f"{name}: equal to QDax's own (shape, dtype, values): {all(jax.tree.leaves(equal))}")
    genotypes, fitnesses, descriptors, _ = batch(data)
    again = ours.add(genotypes, descriptors, fitnesses)
    unchanged = all(jax.tree.leaves(jax.tree.map(np.array_equal, again, ours)))
    print(f"the batch added again to the loaded repertoire changes nothing: {unchanged}")


def run_041(wheel: str, *arguments: str) -> None:
    """This script again, in a process that imports QDax 0.4.1 from ``wheel``."""
    env = os.environ | {"PYTHONPATH": wheel}
    subprocess.run([sys.executable, __file__, wheel, *arguments], env=env, check=True)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("wheel", help="QDax 0.4.1's wheel (pip download --no-deps qdax==0.4.1)")
    parser.add_argument("--check", type=Path, help="a directory qdframe's save_qdax wrote, to load with QDax")
    parser.add_argument("--in-041", choices=("save", "check"), help=argparse.SUPPRESS)
    options = parser.parse_args()
    if options.in_041 == "save":
        return save_with_041()
    if options.in_041 == "check":
        return check_with_041(options.check)
    if options.check is not None:
        return run_041(options.wheel, "--in-041", "check", "--check", str(options.check.resolve()))

    import qdax
    from qdax.core.containers.mapelites_repertoire import MapElitesRepertoire

    assert qdax.__version__ == "0.5.0", qdax.__version__
    HERE.mkdir(exist_ok=True)
    data = inputs()
    np.savez(HERE / "inputs.npz", **data)
    genotypes, fitnesses, descriptors, centroids = batch(data)
    repertoire = MapElitesRepertoire.init(genotypes, fitnesses, descriptors, centroids)
    np.savez(
        HERE / "v0.5.0.npz",
        **{f"genotypes/{name}": np.asarray(leaf) for name, leaf in repertoire.genotypes.items()},
        fitnesses=np.asarray(repertoire.fitnesses),
        descriptors=np.asarray(repertoire.descriptors),
        centroids=np.asarray(repertoire.centroids),
    )
    filled = int(np.sum(np.isfinite(np.asarray(repertoire.fitnesses))))
    print(f"QDax 0.5.0: {filled} of {CENTROIDS} cells filled, fitnesses {repertoire.fitnesses.shape}")
    run_041(options.wheel, "--in-041", "save")


if __name__ == "__main__":
    main()
