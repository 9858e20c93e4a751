"""Archive files: every array of an archive pytree in one ``.npz``, by key path.

The file is readable with plain NumPy (``fitness``, ``descriptors``,
``centroids`` ... and the genotype weights under ``genotypes/...``), and loads
back into an archive of the same structure with `load_archive`.
"""

from __future__ import annotations

from pathlib import Path
from typing import TypeVar

import jax
import jax.numpy as jnp
import numpy as np

FORMAT_VERSION = 1
T = TypeVar("T")


class ArchiveFileError(ValueError):
    """An archive file does not match the archive it is loaded into."""


def _names(tree: object) -> list[str]:
    paths, _ = jax.tree_util.tree_flatten_with_path(tree)
    return ["/".join(_key(part) for part in path) for path, _ in paths]


def _key(part: object) -> str:
    for attribute in ("name", "key", "idx"):
        if hasattr(part, attribute):
            return str(getattr(part, attribute))
    return str(part)


def save_archive(path: str | Path, archive: object) -> None:
    """Write ``archive``'s arrays to ``path`` (an ``.npz``), with a format version."""
    leaves = jax.tree.leaves(archive)
    arrays = {name: np.asarray(leaf) for name, leaf in zip(_names(archive), leaves, strict=True)}
    np.savez(Path(path), __format_version__=np.asarray(FORMAT_VERSION), **arrays)


def load_archive(path: str | Path, like: T) -> T:
    """Load ``path`` into an archive with the structure of ``like`` (e.g. a freshly built one)."""
    with np.load(Path(path)) as data:
        version = int(data["__format_version__"]) if "__format_version__" in data else None
        if version != FORMAT_VERSION:
            raise ArchiveFileError(f"{path}: archive format version {version}, expected {FORMAT_VERSION}")
        names = _names(like)
        missing = sorted(set(names) - set(data.files))
        if missing:
            raise ArchiveFileError(f"{path}: no arrays for {', '.join(missing[:5])}")
        leaves, treedef = jax.tree.flatten(like)
        loaded = []
        for name, leaf in zip(names, leaves, strict=True):
            array = data[name]
            if array.shape != leaf.shape:
                raise ArchiveFileError(f"{path}: {name} has shape {array.shape}, expected {leaf.shape}")
            loaded.append(jnp.asarray(array, dtype=leaf.dtype))
    return jax.tree.unflatten(treedef, loaded)
