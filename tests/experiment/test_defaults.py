"""One source of each default: a component's pydantic config; its equinox module takes every option."""

import dataclasses
import inspect

import pytest

from qdframe.archives import CVTArchive, ThresholdArchive, UnstructuredArchive
from qdframe.core.cvt import dirichlet_centroids
from qdframe.descriptors import Occupancy, RandomNiche, Snapshots
from qdframe.emitters import CMAES, DCRL, IsoLine
from qdframe.emitters.td3 import TD3, QNetwork, TwinCritic
from qdframe.envs.arm import PlanarArm
from qdframe.envs.linear_projection import LinearProjection
from qdframe.envs.point_maze import PointMaze
from qdframe.policies.mlp import MLPPolicy
from qdframe.policies.vector import VectorFactory
from qdframe.scorers.rollout import RolloutScorer

FIELD_MODULES = (
    TD3,
    DCRL,
    IsoLine,
    CMAES,
    RolloutScorer,
    PointMaze,
    LinearProjection,
    PlanarArm,
    VectorFactory,
)
"""Modules whose options are their dataclass fields."""

INIT_MODULES = (
    MLPPolicy,
    CVTArchive,
    UnstructuredArchive,
    ThresholdArchive,
    Occupancy,
    Snapshots,
    RandomNiche,
    QNetwork,
    TwinCritic,
)
"""Modules that take their options in ``__init__``."""

STRUCTURAL = {"extras_example"}
"""Arguments whose default says "none given", not a setting (an archive that stores no extras)."""


@pytest.mark.parametrize("module", FIELD_MODULES, ids=lambda module: module.__name__)
def test_a_modules_fields_have_no_defaults_of_their_own(module):
    defaulted = [
        field.name
        for field in dataclasses.fields(module)
        if field.default is not dataclasses.MISSING or field.default_factory is not dataclasses.MISSING
    ]
    assert defaulted == []


@pytest.mark.parametrize("callable_", [*INIT_MODULES, dirichlet_centroids], ids=lambda c: c.__name__)
def test_a_modules_arguments_have_no_defaults_of_their_own(callable_):
    parameters = inspect.signature(callable_).parameters.values()
    defaulted = [p.name for p in parameters if p.default is not p.empty and p.name not in STRUCTURAL]
    assert defaulted == []
