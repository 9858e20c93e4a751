"""Pytree files: every array of a pytree in one ``.npz``, by key path, with a format version.

Archive files (`save_archive`) and checkpoints (`qdframe.engine.checkpoint`) are both
written this way. The file is readable with plain NumPy (``fitness``,
``descriptors``, ``centroids`` ... and the genotype weights under
``genotypes/...``), and loads back into a pytree of the same structure; random
keys are stored as their raw key data.
"""

from __future__ import annotations

from pathlib import Path
from typing import IO, TypeVar

import jax
import jax.numpy as jnp
import numpy as np

FORMAT_VERSION = 1
T = TypeVar("T")


class ArchiveFileError(ValueError):
    """A file does not hold the pytree it is loaded into (other version, structure or shapes)."""


def _names(tree: object) -> list[str]:
    paths, _ = jax.tree_util.tree_flatten_with_path(tree)
    return ["/".join(_key(part) for part in path) for path, _ in paths]


def _key(part: object) -> str:
    for attribute in ("name", "key", "idx"):
        if hasattr(part, attribute):
            return str(getattr(part, attribute))
    return str(part)


def _is_key(leaf: object) -> bool:
    return isinstance(leaf, jax.Array) and jax.dtypes.issubdtype(leaf.dtype, jax.dtypes.prng_key)


def save_tree(file: str | Path | IO[bytes], tree: object, **extra: np.ndarray) -> None:
    """Write ``tree``'s arrays (and the ``extra`` arrays, by their names) to an ``.npz``."""
    arrays = {
        name: np.asarray(jax.random.key_data(leaf) if _is_key(leaf) else leaf)
        for name, leaf in zip(_names(tree), jax.tree.leaves(tree), strict=True)
    }
    np.savez(file, __format_version__=np.asarray(FORMAT_VERSION), **arrays, **extra)


def load_tree(path: str | Path, like: T, extra: tuple[str, ...] = ()) -> tuple[T, dict[str, np.ndarray]]:
    """Load ``path`` into a pytree structured like ``like``, and the named ``extra`` arrays."""
    with np.load(Path(path)) as data:
        version = int(data["__format_version__"]) if "__format_version__" in data else None
        if version != FORMAT_VERSION:
            raise ArchiveFileError(f"{path}: format version {version}, expected {FORMAT_VERSION}")
        names = _names(like)
        missing = sorted(set(names) - set(data.files))
        if missing:
            raise ArchiveFileError(
                f"{path}: no arrays for {', '.join(missing[:5])}"
                f"{f' and {len(missing) - 5} more' if len(missing) > 5 else ''}: the file holds another "
                "layout of this state (written by another version of qdframe or another configuration)"
            )
        leaves, treedef = jax.tree.flatten(like)
        loaded = []
        for name, leaf in zip(names, leaves, strict=True):
            array = data[name]
            if _is_key(leaf):
                loaded.append(jax.random.wrap_key_data(jnp.asarray(array), impl=jax.random.key_impl(leaf)))
                continue
            if array.shape != leaf.shape:
                raise ArchiveFileError(f"{path}: {name} has shape {array.shape}, expected {leaf.shape}")
            loaded.append(jnp.asarray(array, dtype=leaf.dtype))
        extras = {name: data[name] for name in extra}
    return jax.tree.unflatten(treedef, loaded), extras


def save_archive(path: str | Path, archive: object) -> None:
    """Write ``archive``'s arrays to ``path`` (an ``.npz``), with a format version."""
    save_tree(Path(path), archive)


def load_archive(path: str | Path, like: T) -> T:
    """Load ``path`` into an archive with the structure of ``like`` (e.g. a freshly built one)."""
    return load_tree(path, like)[0]
