"""``qdframe list``: the registered components and the presets."""

from __future__ import annotations

import argparse

from ...core.registry import GROUPS, components
from ..sources import preset_names

NAME = "list"
HELP = "list registered components and presets"


def add_arguments(command: argparse.ArgumentParser) -> None:
    """No arguments: the listing is always whole."""


def handle(arguments: argparse.Namespace) -> int:
    """Every registered component by protocol (noting a missing optional extra), then the presets."""
    for group in GROUPS:
        print(f"{group}:")
        for name, config in components(group).items():
            summary = (config.__doc__ or "").strip().splitlines()
            missing = config.extra is not None and not config.extra.installed()
            note = f" [not installed: {config.extra.install}]" if missing else ""
            print(f"  {name:<16} {summary[0] if summary else ''}{note}")
    print("presets:")
    for name in preset_names():
        print(f"  {name}")
    return 0
