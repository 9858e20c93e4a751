"""What the side-by-side benchmarks share: sides in processes taking turns, other stacks' venvs, the commit.

Each side of a comparison runs in its own process (another library, often another
JAX): it prints one JSON line when it is ready, then one per line it reads from its
stdin (a timed chunk), and, where it has one, a last line when its stdin closes.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent


class Child:
    """One side's serving process, talked to over its stdin and stdout; its stderr goes to ``log``."""

    def __init__(self, command: list[str], log: Path):
        self.log = log
        with log.open("w") as errors:  # import warnings and notices stay out of the table
            self.process = subprocess.Popen(
                command,
                stdin=subprocess.PIPE,
                stdout=subprocess.PIPE,
                stderr=errors,
                text=True,
                env=os.environ | {"PYTHONPATH": ""},
            )

    def read(self) -> dict:
        """The next line the child printed; its log's tail if it ended instead."""
        line = self.process.stdout.readline()
        if not line:
            tail = self.log.read_text()[-3000:]
            raise RuntimeError(f"a child process ended early: {' '.join(self.process.args)}\n{tail}")
        return json.loads(line)

    def time_chunk(self) -> dict:
        """Have the child run one chunk; what it reports of it (``seconds`` at least)."""
        self.process.stdin.write("go\n")
        self.process.stdin.flush()
        return self.read()

    def close(self) -> None:
        """End the child."""
        self.process.stdin.close()
        self.process.wait()

    def finish(self) -> dict:
        """End the child and return the last line it prints once its stdin closes."""
        self.process.stdin.close()
        last = self.read()
        self.process.wait()
        return last


def venv_python(venv: Path, requirements: Path, stack: str) -> str:
    """``venv``'s python, building the venv from the pinned ``requirements`` if it is missing."""
    python = venv / "bin" / "python"
    if not python.exists():
        print(f"building the {stack} venv at {venv} (once; a few minutes)", flush=True)
        subprocess.run([sys.executable, "-m", "venv", str(venv)], check=True)
        pip = [str(python), "-m", "pip", "install", "--quiet", "--no-deps", "-r", str(requirements)]
        subprocess.run(pip, check=True)
    return str(python)


def commit(record: Path) -> str:
    """The checkout's commit, with ``+dirty`` when tracked files but ``record`` differ from it."""
    head = subprocess.run(["git", "rev-parse", "--short", "HEAD"], capture_output=True, text=True, cwd=HERE)
    others = ["git", "diff", "--quiet", "HEAD", "--", ".", f":!{record.relative_to(HERE.parent)}"]
    dirty = subprocess.run(others, cwd=HERE.parent).returncode != 0
    return head.stdout.strip() + ("+dirty" if dirty else "")


def binned_occupancy(distances, mask):
    """On QDax's side: each pair's bin (its smallest of ``distances``, pairs x bins, by ``approx_min_k``
    as the authors' notebook finds it) counted over each episode's valid steps (``mask`` 0), normalised."""
    import jax
    import jax.numpy as jnp

    index = jax.lax.approx_min_k(distances, k=1, recall_target=0.95)[1][:, 0].reshape(mask.shape)
    counts = jax.vmap(lambda i, w: jnp.zeros(distances.shape[1]).at[i].add(w))(index, 1.0 - mask)
    return counts / jnp.sum(counts, axis=1, keepdims=True)
