"""A config shrunk to seconds: the same components, tiny sizes, to check that it runs.

`smoke_size` sets each of `SMOKE`'s fields wherever the result still validates
(the component has that option), and leaves the rest as it is; every component
keeps its kind and its other options. The preset fingerprints (``scripts/preset_fingerprints.py``)
and the contract tests of every registered component run at this size.
"""

from __future__ import annotations

import copy
from typing import Any

from pydantic import ValidationError

from ..experiment import Experiment

SMOKE: dict[str, Any] = {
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
    "emitter.td3.transitions_batch": 8,
    "emitter.td3.critic_hidden": [8],
    "emitter.instances": 2,
}
"""Dotted fields and their smoke sizes, set where the component has the option."""


def smoke_size(raw: dict[str, Any]) -> dict[str, Any]:
    """``raw`` (an experiment's fields) with each `SMOKE` field set wherever the result validates."""
    for dotted, value in SMOKE.items():
        *sections, field = dotted.split(".")
        trial = copy.deepcopy(raw)
        target = trial
        for section in sections:
            target = target.setdefault(section, {}) if isinstance(target, dict) else None
        if not isinstance(target, dict):
            continue
        target[field] = value
        try:
            Experiment.model_validate(trial)
        except ValidationError:
            continue
        raw = trial
    return raw
