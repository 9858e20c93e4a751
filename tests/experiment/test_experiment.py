"""Experiment validation: errors name the field and the allowed values, before any compile."""

import contextlib
import io
import json

import pytest
import yaml
from hypothesis import given, settings
from hypothesis import strategies as st
from pydantic import ValidationError

from qdframe import Experiment
from qdframe.app.cli import main
from qdframe.app.sources import apply_override, format_validation_error, load_raw


def problems(config: dict) -> list[dict]:
    with pytest.raises(ValidationError) as caught:
        Experiment.model_validate(config)
    return caught.value.errors()


def test_defaults_are_the_papers_occupancy_setup():
    experiment = Experiment()
    assert experiment.env.name == "point-maze" and experiment.batch_size == 128
    assert (experiment.descriptor.name, experiment.descriptor.bins) == ("occupancy", 501)
    assert (experiment.archive.name, experiment.archive.centroids) == ("cvt", 1001)
    assert (experiment.emitter.iso_sigma, experiment.emitter.line_sigma) == (0.005, 0.05)


def test_an_unknown_component_name_lists_the_known_ones():
    [problem] = problems({"descriptor": {"name": "nope"}})
    assert problem["loc"] == ("descriptor",)
    for known in ("last-position", "occupancy", "random", "snapshots"):
        assert known in problem["msg"]


def test_a_bad_option_is_reported_at_its_path():
    [problem] = problems({"descriptor": {"name": "occupancy", "bins": -3}})
    assert problem["loc"] == ("descriptor", "occupancy", "bins")
    assert "greater than 0" in problem["msg"]


def test_a_bad_choice_lists_the_allowed_values():
    [problem] = problems({"descriptor": {"name": "occupancy", "parts": "everything"}})
    assert problem["loc"][-1] == "parts"
    assert all(part in problem["msg"] for part in ("state-action", "state", "action"))


@pytest.mark.parametrize(
    ("config", "where"),
    [
        ({"generationz": 3}, ("generationz",)),
        ({"archive": {"name": "cvt", "centriods": 10}}, ("archive", "cvt", "centriods")),
    ],
)
def test_unknown_keys_are_refused(config, where):
    [problem] = problems(config)
    assert problem["loc"] == where and problem["type"] == "extra_forbidden"


@pytest.mark.parametrize(
    "config",
    [
        {"batch_size": 0},
        {"generations": -5},
        {"batch_size": "many"},
        {"policy": {"name": "mlp", "hidden": [64, 0]}},
        {"env": {"name": "point-maze", "episode_length": 0}},
        {"descriptor": {"name": "occupancy", "bins": 600, "samples": 500}},
        {"archive": {"name": "cvt", "centroids": 2000, "samples": 1000}},
        {"emitter": {"name": "iso-line", "iso_sigma": -1.0}},
    ],
)
def test_invalid_values_fail_validation(config):
    assert problems(config)


def test_an_incompatible_combination_fails_at_build_naming_the_field():
    experiment = Experiment.model_validate(
        {
            "descriptor": {"name": "occupancy", "bins": 8, "samples": 100},
            "archive": {"name": "grid"},
        }
    )
    with pytest.raises(ValueError, match="^archive: a grid cannot tessellate the simplex"):
        experiment.build()


def test_a_descriptor_reading_what_the_task_does_not_record_is_refused_at_validation():
    """Feet contacts on Point-Maze: the error names the descriptors that fit and the tasks with feet."""
    with pytest.raises(ValidationError) as refused:
        Experiment.model_validate({"env": {"name": "point-maze"}, "descriptor": {"name": "foot-contact"}})
    message = str(refused.value)
    assert "descriptor: foot-contact reads the rollouts' 'feet', which point-maze does not record" in message
    fitting = message.split("descriptors that fit point-maze: ")[1].split(";")[0].split(", ")
    assert {"last-position", "occupancy"} <= set(fitting) and "foot-contact" not in fitting
    recording = message.split("tasks that record 'feet': ")[1].split(" [")[0].split(", ")
    assert {"walker2d", "walker2d-uni", "ant-uni"} <= set(recording) and "ant-omni" not in recording
    Experiment.model_validate({"env": {"name": "walker2d-uni"}, "descriptor": {"name": "foot-contact"}})


def test_configs_round_trip_through_json(tmp_path):
    experiment = Experiment.model_validate({"descriptor": {"name": "snapshots", "n": 4}, "seed": 3})
    path = tmp_path / "config.json"
    path.write_text(experiment.model_dump_json())
    assert Experiment.from_file(path) == experiment


# Each entry: (dotted path, a value that field must refuse). "+" adds an unknown key there.
MALFORMED = [
    ("batch_size", -1),
    ("batch_size", 0),
    ("batch_size", "many"),
    ("batch_size", [128]),
    ("generations", 1.5),
    ("generations", None),
    ("seed", -1),
    ("log_every", 0),
    ("checkpoint_every", -2),
    ("checkpoint_keep", 0),
    ("env.episode_length", 0),
    ("env.actions", "teleport"),
    ("policy.hidden", [-8]),
    ("policy.hidden", "64"),
    ("descriptor.bins", 0),
    ("descriptor.samples", {"n": 5}),
    ("archive.centroids", -1001),
    ("emitter.iso_sigma", "wide"),
    ("emitter.name", "teleporter"),
    ("descriptor", {"name": 7}),  # no component is named 7 ({} is the default descriptor, valid)
    ("descriptor", {"n": 10}),  # snapshots' option, under the default (occupancy) name
    ("+", 1),
    ("env.+", 1),
    ("archive.+", True),
]
VALID = {
    "env": {"name": "point-maze", "episode_length": 30},
    "policy": {"name": "mlp", "hidden": [8]},
    "descriptor": {"name": "occupancy", "bins": 16, "samples": 500},
    "archive": {"name": "cvt", "centroids": 32},
    "emitter": {"name": "iso-line"},
    "batch_size": 8,
    "generations": 4,
}


def malformed(mutations: list[tuple[str, object]]) -> tuple[dict, set[str]]:
    config = json.loads(json.dumps(VALID))
    touched = set()
    for path, value in mutations:
        *parents, leaf = path.split(".")
        node = config
        for part in parents:
            node = node[part]
        if leaf == "+":
            leaf = "unknown_option"
        node[leaf] = value
        touched.add(parents[0] if parents else leaf)
    return config, touched


@settings(deadline=None, max_examples=40)
@given(
    mutations=st.lists(st.sampled_from(MALFORMED), min_size=1, max_size=3, unique_by=lambda entry: entry[0])
)
def test_malformed_configs_fail_validation_naming_the_field_and_never_reach_jax(mutations, tmp_path_factory):
    config, touched = malformed(mutations)
    with pytest.raises(ValidationError) as caught:
        Experiment.model_validate(config)
    named = {str(problem["loc"][0]) for problem in caught.value.errors() if problem["loc"]}
    assert named <= touched | {"unknown_option"} and named
    path = tmp_path_factory.mktemp("config") / "bad.yaml"
    path.write_text(yaml.safe_dump(config))
    with contextlib.redirect_stderr(io.StringIO()) as stderr:
        assert main(["run", str(path), "--quiet"]) == 2
    message = stderr.getvalue()
    assert "Traceback" not in message and "jax" not in message
    assert any(field in message for field in named)


def test_a_run_saved_before_an_option_existed_is_the_same_run():
    experiment = Experiment.model_validate({"batch_size": 8, "generations": 2})
    saved = json.loads(experiment.model_dump_json())
    del saved["algorithm"]["devices"]  # as a qdframe without that option wrote it
    assert experiment.differs_from(saved) == []
    assert experiment.differs_from(saved | {"batch_size": 16}) == ["batch_size"]
    # a config this version cannot read is compared as written, its missing option included
    assert experiment.differs_from(saved | {"no_such_field": 1}) == ["algorithm", "no_such_field"]
    assert experiment.differs_from(saved | {"loggers": [{"name": "tensorboard"}]}) == []


def test_a_section_without_a_name_is_the_default_components():
    experiment = Experiment.model_validate(
        {"algorithm": {"devices": "all"}, "descriptor": {"bins": 64}, "emitter": {"iso_sigma": 0.1}}
    )
    assert (experiment.algorithm.name, experiment.algorithm.devices) == ("map-elites", "all")
    assert (experiment.descriptor.name, experiment.descriptor.bins) == ("occupancy", 64)
    assert (experiment.emitter.name, experiment.emitter.iso_sigma) == ("iso-line", 0.1)
    # an option of another component is refused under the default component's name
    with pytest.raises(ValidationError, match="descriptor.occupancy.n"):
        Experiment.model_validate({"descriptor": {"n": 3}})


def test_the_readmes_device_override_validates_on_a_preset():
    raw = load_raw("pointmaze-occupancy")
    apply_override(raw, "algorithm.devices=all")
    assert Experiment.model_validate(raw).algorithm.devices == "all"


def test_a_batch_that_does_not_split_over_the_devices_names_the_two_numbers_not_the_whole_config():
    with pytest.raises(ValidationError) as error:
        Experiment.model_validate({"batch_size": 7, "algorithm": {"devices": 2}})
    message = format_validation_error(error.value)
    assert "7" in message and "2" in message and "(got {" not in message
