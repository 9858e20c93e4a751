"""Component registry fed by Python entry points, one group per protocol.

A component is registered by naming its config class in the group
``qdframe.<group>`` (``qdframe.envs``, ``qdframe.descriptors``, ...) of a
package's entry points; qdframe registers its own components the same way.
"""

from __future__ import annotations

import functools
from importlib.metadata import entry_points

from .config import CONFIG_BASES, ComponentConfig

GROUPS: tuple[str, ...] = tuple(CONFIG_BASES)


class RegistryError(ValueError):
    """A registered entry point is broken or names a component that is not there."""


@functools.cache
def components(group: str) -> dict[str, type[ComponentConfig]]:
    """The config class of every component registered in ``group``, by name."""
    if group not in CONFIG_BASES:
        raise RegistryError(f"unknown component group {group!r}; known: {', '.join(GROUPS)}")
    base = CONFIG_BASES[group]
    found: dict[str, type[ComponentConfig]] = {}
    for point in entry_points(group=f"qdframe.{group}"):
        config = point.load()
        if not (isinstance(config, type) and issubclass(config, base)):
            raise RegistryError(f"entry point {point.value!r} ({point.name}) is not a {base.__name__}")
        declared = config.model_fields["name"].default
        if declared != point.name:
            raise RegistryError(
                f"entry point {point.name!r} loads {config.__name__}, whose name is {declared!r}"
            )
        found[point.name] = config
    return dict(sorted(found.items()))


def lookup(group: str, name: str) -> type[ComponentConfig]:
    """The config class of ``name`` in ``group``; an unknown name lists the known ones."""
    known = components(group)
    if name not in known:
        raise RegistryError(f"unknown {group[:-1]} {name!r}; known: {', '.join(known) or 'none'}")
    return known[name]
