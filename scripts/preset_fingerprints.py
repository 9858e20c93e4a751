"""Fingerprint every shipped preset at a tiny size: a hash of its final state and metrics.

A change that only moves code (a refactor, a new default's home) must leave every
fingerprint as it was. Each preset runs with its own settings shrunk to seconds
(`qdframe.app.smoke.smoke_size`: two generations, a small batch and archive, short episodes); the hash
covers every leaf of the final state and every metric column, bit for bit.

    python scripts/preset_fingerprints.py --out before.json
    python scripts/preset_fingerprints.py --compare before.json

``scripts/preset_fingerprints.json`` is the record made on 2026-12-24 (every Point-Maze preset,
the smoke presets and the black-box presets; Linux x86-64 CPU, the locked packages), after
the last change of issue 40 that moves results: `MAPElites.init` and `start` draw their
keys by name (`_initial_keys`), no longer six keys of which one went unused, so every
preset that runs the MAP-Elites loop moved and only `pointmaze-ppo` kept its print.
Before it, the refactor of issue 40 had moved only the two DCRL presets (their emitter
state keeps the planned parents' rows, no longer their indices). The three QD-suite presets
were added when they were (issue 41).

``--compare`` exits 1 and names the presets whose fingerprint moved; without names it
fingerprints the record's presets. All presets in one process ran out of memory here (LLVM
could not allocate after 9 minutes, a dozen ant presets compiled), so the record leaves out
the physics presets but the smoke ones.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import sys
import time
from pathlib import Path

import jax
import numpy as np

from qdframe import Experiment
from qdframe.app.smoke import smoke_size
from qdframe.app.sources import load_raw, preset_names


def fingerprint(experiment: Experiment) -> str:
    """SHA-256 over every leaf of the final state and every metric column except wall time."""
    result = experiment.run(progress=False)
    digest = hashlib.sha256()
    for leaf in jax.tree.leaves(result.state):
        array = np.asarray(
            jax.random.key_data(leaf) if jax.dtypes.issubdtype(leaf.dtype, jax.dtypes.prng_key) else leaf
        )
        digest.update(str((array.shape, array.dtype)).encode())
        digest.update(np.ascontiguousarray(array).tobytes())
    for column in sorted(result.metrics):
        if column != "seconds":
            digest.update(column.encode())
            digest.update(np.ascontiguousarray(result.metrics[column]).tobytes())
    return digest.hexdigest()


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, help="write the fingerprints here as JSON")
    parser.add_argument("--compare", type=Path, help="compare against fingerprints written before")
    parser.add_argument(
        "presets", nargs="*", help="presets to fingerprint (default: those of --compare's record, else all)"
    )
    arguments = parser.parse_args()
    recorded = list(json.loads(arguments.compare.read_text())) if arguments.compare else []
    names = arguments.presets or recorded or preset_names()
    prints = {}
    for name in names:
        begin = time.perf_counter()
        experiment = Experiment.model_validate(smoke_size(load_raw(name)))
        prints[name] = fingerprint(experiment)
        print(f"{name:40s} {prints[name][:16]}  {time.perf_counter() - begin:6.1f} s", flush=True)
    if arguments.out:
        arguments.out.write_text(json.dumps(prints, indent=1, sort_keys=True) + "\n")
    if arguments.compare:
        before = json.loads(arguments.compare.read_text())
        moved = [name for name in prints if before.get(name, prints[name]) != prints[name]]
        unrecorded = [name for name in prints if name not in before]
        if unrecorded:
            print("not in the record: " + ", ".join(unrecorded))
        print("moved: " + (", ".join(moved) if moved else "none"))
        return 1 if moved else 0
    return 0


if __name__ == "__main__":
    sys.exit(main())
