"""Where experiments come from: YAML files, presets, their ``base`` chains, ``--set`` overrides, seed lists.

Every problem is a `ConfigError` (a `ValueError`) that names the source and
what was expected, so that a Python caller gets an exception and the
``qdframe`` command one line and exit status 2.
"""

from __future__ import annotations

from collections.abc import Iterable
from importlib import resources
from pathlib import Path
from typing import Any

import yaml
from pydantic import ValidationError

from ..core.errors import UserError
from ..experiment import Experiment


class ConfigError(ValueError, UserError):
    """A config, preset, override or seed list that cannot be read as given."""


PRESETS = resources.files("qdframe") / "presets"
"""Where the preset YAML files ship inside the package."""


def preset_names() -> list[str]:
    """Names of the presets shipped with qdframe."""
    return sorted(
        entry.name.removesuffix(".yaml") for entry in PRESETS.iterdir() if entry.name.endswith(".yaml")
    )


def load_raw(config: str, *, _seen: tuple[str, ...] = ()) -> dict[str, Any]:
    """The unvalidated dict of a YAML/JSON file path or of a preset name, its ``base`` merged in.

    A config may name a ``base`` (a preset, or a file relative to the config's
    own folder): the base's dict with this config's sections merged into it
    (`merge_sections`), so that a variant of a preset says only what it changes.
    """
    path = Path(config)
    if path.is_file():
        text = path.read_text()
    elif config in preset_names():
        text = (PRESETS / f"{config}.yaml").read_text()
    else:
        raise ConfigError(f"{config!r} is neither a file nor a preset; presets: {', '.join(preset_names())}")
    raw = read_yaml(text, config)
    if not isinstance(raw, dict):
        raise ConfigError(f"{config} must hold a mapping of Experiment fields, got {type(raw).__name__}")
    base = raw.pop("base", None)
    if base is None:
        return raw
    if not isinstance(base, str):
        raise ConfigError(f"{config}: base must name a preset or a file, got {base!r}")
    if path.is_file() and (path.parent / base).is_file():
        base = str(path.parent / base)
    if base in (*_seen, config):
        raise ConfigError(f"{config}: its bases form a cycle: {' -> '.join((*_seen, config, base))}")
    return merge_sections(load_raw(base, _seen=(*_seen, config)), raw)


def load_experiment(config: str, *overrides: str) -> Experiment:
    """The validated experiment of a preset name or a YAML/JSON file, with ``PATH=VALUE`` ``overrides``.

    As ``qdframe run CONFIG --set PATH=VALUE`` reads it: ``load_experiment("pointmaze-occupancy",
    "generations=50")``. An invalid result raises pydantic's ``ValidationError``, naming the field.
    """
    return Experiment.model_validate(load_overridden(config, overrides))


def load_overridden(config: str, overrides: Iterable[str]) -> dict[str, Any]:
    """`load_raw` of ``config`` with each ``PATH=VALUE`` of ``overrides`` applied in turn, not validated."""
    raw = load_raw(config)
    for assignment in overrides:
        apply_override(raw, assignment)
    return raw


def merge_sections(base: dict[str, Any], changes: dict[str, Any]) -> dict[str, Any]:
    """``base`` with ``changes`` merged in: sections merge key by key, other values are replaced.

    A section whose ``name`` changes is replaced whole: the base's options
    belong to the component it named.
    """
    merged = dict(base)
    for key, value in changes.items():
        old = merged.get(key)
        same_component = (
            isinstance(old, dict)
            and isinstance(value, dict)
            and value.get("name", old.get("name")) == old.get("name")
        )
        merged[key] = merge_sections(old, value) if same_component else value
    return merged


def read_yaml(text: str, source: str | Path) -> Any:
    """Parse YAML; a syntax error exits with one line naming ``source`` and the line and column."""
    try:
        return yaml.safe_load(text)
    except yaml.YAMLError as error:
        mark = getattr(error, "problem_mark", None)
        where = f"{source}:{mark.line + 1}:{mark.column + 1}" if mark is not None else str(source)
        problem = getattr(error, "problem", None) or str(error).splitlines()[0]
        raise ConfigError(f"{where}: invalid YAML: {problem}") from None


def apply_override(raw: dict[str, Any], assignment: str) -> None:
    """Apply ``a.b.c=value`` to ``raw`` in place; the value is parsed as YAML (``50``, ``[64, 64]``)."""
    dotted, sep, text = assignment.partition("=")
    if not sep or not dotted:
        raise ConfigError(f"--set expects path=value, got {assignment!r}")
    *parents, leaf = dotted.split(".")
    node = raw
    for part in parents:
        child = node.setdefault(part, {})
        if not isinstance(child, dict):
            raise ConfigError(f"--set {dotted}: {part!r} is not a section")
        node = child
    node[leaf] = yaml.safe_load(text)


def format_validation_error(error: ValidationError) -> str:
    """One line per problem: the field's dotted path and pydantic's message."""
    lines = [f"invalid experiment ({error.error_count()} problem(s)):"]
    for problem in error.errors():
        where = ".".join(str(part) for part in problem["loc"])
        # a whole-config problem names the fields that clash; the whole config is no help
        got = f" (got {problem.get('input')!r})" if where else ""
        lines.append(f"  {where or '(top level)'}: {problem['msg']}{got}")
    return "\n".join(lines)


def parse_seeds(text: str) -> list[int]:
    """``"0-4"`` -> ``[0, 1, 2, 3, 4]``; ``"1,3,7"`` -> ``[1, 3, 7]``; ranges and lists combine."""
    seeds: list[int] = []
    try:
        for part in text.split(","):
            low, dash, high = part.strip().partition("-")
            seeds += list(range(int(low), int(high) + 1)) if dash else [int(low)]
    except ValueError:
        raise ConfigError(f"--seeds expects e.g. 0-9 or 0,3,5, got {text!r}") from None
    if not seeds or min(seeds) < 0 or len(set(seeds)) != len(seeds):
        raise ConfigError(f"--seeds needs distinct non-negative seeds, got {text!r}")
    return seeds
