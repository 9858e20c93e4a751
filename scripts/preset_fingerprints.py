"""Fingerprint every shipped preset at a tiny size: a hash of its final state and metrics.

A change that only moves code (a refactor, a new default's home) must leave every
fingerprint as it was. Each preset runs with its own settings shrunk to seconds
(``SHRINK``: two generations, a small batch and archive, short episodes); the hash
covers every leaf of the final state and every metric column, bit for bit.

    python scripts/preset_fingerprints.py --out before.json
    python scripts/preset_fingerprints.py --compare before.json

``scripts/preset_fingerprints.json`` is the record of commit ``3efb017`` (the Point-Maze
presets, ``ant-trap-smoke`` and ``walker2d-smoke``; Linux x86-64 CPU, the locked packages).

``--compare`` exits 1 and names the presets whose fingerprint moved.
"""

from __future__ import annotations

import argparse
import copy
import hashlib
import json
import sys
import time
from pathlib import Path

import jax
import numpy as np
from pydantic import ValidationError

from qdframe import Experiment
from qdframe.app.sources import load_raw, preset_names

SHRINK = {
    "generations": 2,
    "log_every": 1,
    "batch_size": 8,
    "env.episode_length": 20,
    "archive.centroids": 16,
    "archive.samples": 1000,
    "descriptor.bins": 32,
    "algorithm.num_envs": 8,
    "algorithm.minibatch_size": 8,
    "algorithm.num_minibatches": 2,
    "algorithm.unroll_length": 5,
    "emitter.td3.replay_size": 1000,
    "emitter.td3.critic_training_steps": 2,
    "emitter.td3.pg_training_steps": 2,
    "emitter.td3.batch_size": 8,
}
"""Dotted fields set where the preset has the section (a field it lacks is left out)."""


def shrunk(raw: dict) -> dict:
    """``raw`` with each `SHRINK` field set where its section is in the preset and the result validates."""
    for dotted, value in SHRINK.items():
        *sections, field = dotted.split(".")
        trial = copy.deepcopy(raw)
        target = trial
        for section in sections:
            target = target.get(section) if isinstance(target, dict) else None
        if not isinstance(target, dict):
            continue
        target[field] = value
        try:
            Experiment.model_validate(trial)
        except ValidationError:
            continue
        raw = trial
    return raw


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
    parser.add_argument("presets", nargs="*", help="presets to fingerprint (default: all)")
    arguments = parser.parse_args()
    names = arguments.presets or preset_names()
    prints = {}
    for name in names:
        begin = time.perf_counter()
        experiment = Experiment.model_validate(shrunk(load_raw(name)))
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
