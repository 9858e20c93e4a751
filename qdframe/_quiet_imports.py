"""Import mujoco's MJX without the two lines it prints when NVIDIA's Warp is absent.

Brax imports ``mujoco.mjx``, whose Warp backend prints "Failed to import warp"
and "Failed to import mujoco_warp" to stdout whenever the ``warp`` package is
missing, which it is wherever qdframe runs (qdframe uses Brax's JAX pipelines,
never Warp). Those lines are dropped; anything else the import prints still
shows. Delete this module once mujoco stops printing on import.
"""

from __future__ import annotations

import contextlib
import io
import sys

WARP_LINES = ("Failed to import warp:", "Failed to import mujoco_warp:")
"""The starts of the lines mujoco prints without Warp."""


def import_mujoco_quietly() -> None:
    """Import ``mujoco.mjx`` (once per process), printing what it prints except `WARP_LINES`."""
    if "mujoco.mjx" in sys.modules:
        return
    captured = io.StringIO()
    with contextlib.redirect_stdout(captured):
        import mujoco.mjx  # noqa: F401
    for line in captured.getvalue().splitlines(keepends=True):
        if not line.startswith(WARP_LINES):
            sys.stdout.write(line)
