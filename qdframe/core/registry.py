"""Component registry fed by Python entry points, one group per protocol.

A component is registered by naming its config class in the group
``qdframe.<group>`` (``qdframe.envs``, ``qdframe.descriptors``, ...) of a
package's entry points; qdframe registers its own components the same way.
"""

from __future__ import annotations

import functools
import warnings
from importlib.metadata import EntryPoint, entry_points

from .config import CONFIG_BASES, ComponentConfig
from .errors import UserError

GROUPS: tuple[str, ...] = tuple(CONFIG_BASES)


class RegistryError(ValueError, UserError):
    """A registered entry point is broken or names a component that is not there."""


@functools.cache
def components(group: str) -> dict[str, type[ComponentConfig]]:
    """The config class of every component registered in ``group``, by name.

    An entry point that fails to load, or loads something other than a config of
    its group under its own name, is skipped with a `BrokenComponentWarning`
    naming it: one broken plugin leaves qdframe and every other component usable.
    """
    if group not in CONFIG_BASES:
        raise RegistryError(f"unknown component group {group!r}; known: {', '.join(GROUPS)}")
    found: dict[str, type[ComponentConfig]] = {}
    for point in entry_points(group=f"qdframe.{group}"):
        try:
            found[point.name] = _load(point, CONFIG_BASES[group])
        except Exception as error:  # noqa: BLE001 - whatever a plugin's import raises
            warnings.warn(
                f"skipping the {group[:-1]} {point.name!r} ({point.value}): {error}",
                BrokenComponentWarning,
                stacklevel=2,
            )
    return dict(sorted(found.items()))


class BrokenComponentWarning(UserWarning):
    """A registered component that cannot be used: its entry point fails to load or is not a config."""


def _load(point: EntryPoint, base: type[ComponentConfig]) -> type[ComponentConfig]:
    """The config class ``point`` names, checked to derive from ``base`` and to declare ``point``'s name."""
    config = point.load()
    if not (isinstance(config, type) and issubclass(config, base)):
        raise RegistryError(f"it is not a {base.__name__}")
    declared = config.model_fields["name"].default
    if declared != point.name:
        raise RegistryError(f"it loads {config.__name__}, whose name is {declared!r}")
    return config


def lookup(group: str, name: str) -> type[ComponentConfig]:
    """The config class of ``name`` in ``group``; an unknown name lists the known ones."""
    known = components(group)
    if name not in known:
        raise RegistryError(f"unknown {group[:-1]} {name!r}; known: {', '.join(known) or 'none'}")
    return known[name]
