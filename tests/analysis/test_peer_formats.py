"""Archives in pyribs' and QDax's formats: against QDax's own recorded repertoire, and the real pyribs."""

import io
import re
import sys
from pathlib import Path

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import pytest

from qdframe.analysis.peer_formats import (
    RIBS,
    PeerFormatError,
    QDaxRepertoire,
    flat_genotypes,
    from_qdax,
    load_qdax,
    save_qdax,
    to_qdax,
    to_ribs,
)
from qdframe.archives import GridArchive, ThresholdArchive, emptied
from qdframe.core.optional import MissingPackageError
from qdframe.core.transport import SlicedWasserstein

from helpers import cvt_archive, unstructured_archive

ROOT = Path(__file__).resolve().parents[2]
QDAX = ROOT / "tests" / "data" / "qdax_repertoire"
"""QDax's own repertoire (`tests/data/record_qdax_repertoire.py`): batch, 0.5.0's arrays, 0.4.1's files."""
INPUTS = dict(np.load(QDAX / "inputs.npz"))
V050 = dict(np.load(QDAX / "v0.5.0.npz"))
QDAX_FILES = ("genotypes", "fitnesses", "descriptors", "centroids")
GENOTYPE = {"bias": jnp.zeros(2), "weight": jnp.zeros((2, 3))}
"""One genotype as the recorder's are: a dict, as a Flax model's parameters are."""


def needs_ribs_marks(test):
    """``test`` marked ``extra`` and skipped where ribs is not installed (``make test-extras`` has it)."""
    skip = pytest.mark.skipif(not RIBS.installed(), reason=f"needs {RIBS.install}")
    return pytest.mark.extra(skip(test))


add = eqx.filter_jit(
    lambda archive, genotypes, fitness, descriptors: archive.add(genotypes, fitness, descriptors)[0]
)


def like(genotype=GENOTYPE, **options):
    """An empty CVT archive of ``genotype``s (one niche: loading replaces the centroids)."""
    return cvt_archive(jnp.zeros((1, 2)), genotype, **options)


def qdax_050() -> QDaxRepertoire:
    """QDax 0.5.0's repertoire of the recorded batch, as QDax built it."""
    genotypes = {"bias": V050["genotypes/bias"], "weight": V050["genotypes/weight"]}
    return QDaxRepertoire(genotypes, V050["fitnesses"], V050["descriptors"], V050["centroids"])


def assert_holds_qdax_elites(archive):
    """``archive`` holds QDax 0.5.0's repertoire row for row (QDax's cells are its centroids, in order)."""
    np.testing.assert_array_equal(archive.centroids, V050["centroids"])
    np.testing.assert_array_equal(archive.fitness, V050["fitnesses"][:, 0])
    np.testing.assert_array_equal(archive.descriptors, V050["descriptors"])
    for name in ("bias", "weight"):
        np.testing.assert_array_equal(archive.genotypes[name], V050[f"genotypes/{name}"])
    assert int(archive.filled.sum()) == 10  # of 12 cells: two got no descriptor


def test_load_qdax_reads_the_files_qdax_saved_into_its_elites():
    assert_holds_qdax_elites(load_qdax(QDAX / "saved", like()))


def test_from_qdax_takes_qdax_050_arrays_with_fitnesses_of_shape_niche_by_one():
    assert V050["fitnesses"].shape == (12, 1)
    assert_holds_qdax_elites(from_qdax(qdax_050(), like()))


def test_qdframe_keeps_the_elites_qdax_keeps_of_the_same_batch():
    archive = cvt_archive(jnp.asarray(INPUTS["centroids"]), GENOTYPE)
    genotypes = {
        "bias": jnp.asarray(INPUTS["genotypes/bias"]),
        "weight": jnp.asarray(INPUTS["genotypes/weight"]),
    }
    archive = add(archive, genotypes, jnp.asarray(INPUTS["fitnesses"]), jnp.asarray(INPUTS["descriptors"]))
    assert_holds_qdax_elites(archive)


def test_save_qdax_writes_the_very_files_qdax_saved(tmp_path):
    # QDax 0.4.1's `load` read these files back (the recorder's --check); equal files read the same
    save_qdax(load_qdax(QDAX / "saved", like()), tmp_path / "out")
    for name in QDAX_FILES:
        ours, theirs = np.load(tmp_path / "out" / f"{name}.npy"), np.load(QDAX / "saved" / f"{name}.npy")
        assert (ours.shape, ours.dtype) == (theirs.shape, theirs.dtype), name
        np.testing.assert_array_equal(ours, theirs)


def test_to_qdax_gives_qdax_050_arrays():
    repertoire = to_qdax(from_qdax(qdax_050(), like()))
    expected = qdax_050()
    for name in ("fitnesses", "descriptors", "centroids"):
        ours, theirs = getattr(repertoire, name), getattr(expected, name)
        assert (ours.shape, ours.dtype) == (theirs.shape, theirs.dtype), name
        np.testing.assert_array_equal(ours, theirs)
    jax.tree.map(np.testing.assert_array_equal, repertoire.genotypes, expected.genotypes)


def test_a_grid_goes_to_qdax_with_its_cell_centres_where_qdax_finds_each_elite_in_its_row():
    archive = GridArchive(jnp.array([-1.0, 0.0]), jnp.array([1.0, 2.0]), (4, 3), GENOTYPE)
    descriptors = jax.random.uniform(jax.random.key(0), (30, 2), minval=jnp.array([-1.0, 0.0]), maxval=2.0)
    genotypes = jax.tree.map(lambda leaf: jnp.ones((30, *leaf.shape)), GENOTYPE)
    archive = add(archive, genotypes, jnp.arange(30.0), descriptors)
    repertoire = to_qdax(archive)
    rows = np.flatnonzero(np.asarray(archive.filled))
    # QDax's get_cells_indices: the nearest centroid by squared Euclidean distance
    distances = np.sum(
        (np.asarray(repertoire.descriptors)[rows, None] - np.asarray(repertoire.centroids)) ** 2, 2
    )
    np.testing.assert_array_equal(np.argmin(distances, axis=1), rows)
    np.testing.assert_allclose(repertoire.centroids[0], [-0.75, 1.0 / 3.0])


def test_what_does_not_convert_is_refused_naming_what_does(tmp_path):
    unstructured = unstructured_archive(8, 2, GENOTYPE)
    with pytest.raises(
        PeerFormatError, match="UnstructuredArchive has no QDax counterpart; convert a GridArchive"
    ):
        to_qdax(unstructured)
    with pytest.raises(PeerFormatError, match="no pyribs counterpart"):
        to_ribs(unstructured)
    bins = jnp.array([[0.0, 0.0], [1.0, 0.0], [0.0, 1.0]])
    transport = SlicedWasserstein(bins, 4, key=jax.random.key(0))
    earth_movers = cvt_archive(jnp.eye(3), GENOTYPE)
    earth_movers = eqx.tree_at(lambda a: a.transport, earth_movers, transport, is_leaf=lambda x: x is None)
    with pytest.raises(PeerFormatError, match="earth mover's distance"):
        to_ribs(earth_movers)
    with pytest.raises(PeerFormatError, match="into a CVT archive without transport"):
        load_qdax(QDAX / "saved", earth_movers)
    with pytest.raises(PeerFormatError, match="keeps no extras"):
        load_qdax(QDAX / "saved", like(extras_example={"features": jnp.zeros(2)}))
    with pytest.raises(PeerFormatError, match=re.escape("do not flatten the archive's genotypes (3 numbers")):
        load_qdax(QDAX / "saved", like({"w": jnp.zeros(3)}))
    with pytest.raises(PeerFormatError, match="are not 12 rows of the archive's genotypes"):
        from_qdax(qdax_050(), like({"w": jnp.zeros(8)}))
    (tmp_path / "fitnesses.npy").touch()
    with pytest.raises(PeerFormatError, match="no genotypes.npy, descriptors.npy, centroids.npy"):
        load_qdax(tmp_path, like())


def test_to_ribs_without_ribs_names_the_extra_to_install(monkeypatch):
    monkeypatch.setitem(sys.modules, "ribs", None)
    with pytest.raises(MissingPackageError, match=re.escape("pip install 'qdframe[ribs]'")):
        to_ribs(like())


def grid_with_elites_on_cell_boundaries() -> GridArchive:
    """A 10 x 8 grid over ``[-1, 1] x [0, 2]``, its elites on and one float32 step beside cell boundaries."""
    low, high, cells = np.float32([-1.0, 0.0]), np.float32([1.0, 2.0]), (10, 8)
    boundaries = [np.linspace(low[i], high[i], cells[i] + 1, dtype=np.float32) for i in range(2)]
    beside = [np.concatenate([b, np.nextafter(b, -np.inf), np.nextafter(b, np.inf)]) for b in boundaries]
    rng = np.random.default_rng(0)
    descriptors = np.stack([rng.choice(beside[0], 400), rng.choice(beside[1], 400)], axis=1)
    archive = GridArchive(jnp.asarray(low), jnp.asarray(high), cells, GENOTYPE)
    genotypes = jax.tree.map(
        lambda leaf: jnp.asarray(rng.normal(size=(400, *leaf.shape)), jnp.float32), GENOTYPE
    )
    fitness = jnp.asarray(rng.normal(size=400), jnp.float32)
    return add(archive, genotypes, fitness, jnp.asarray(descriptors))


def cvt_with_elites() -> ThresholdArchive:
    """A 30-centroid CVT archive under CMA-MAE's thresholds, with 200 elites offered."""
    keys = jax.random.split(jax.random.key(1), 4)
    archive = ThresholdArchive(cvt_archive(jax.random.uniform(keys[0], (30, 2)), GENOTYPE), 0.5, 0.0)
    genotypes = jax.tree.map(lambda leaf: jax.random.normal(keys[1], (200, *leaf.shape)), GENOTYPE)
    return add(archive, genotypes, jax.random.normal(keys[2], (200,)), jax.random.uniform(keys[3], (200, 2)))


def assert_same_elites_per_cell(peer, archive):
    """pyribs' elite of each cell is the archive's elite of that row: objective, solution, measures."""
    rows = np.flatnonzero(np.asarray(archive.filled))
    data = peer.data()
    order = np.argsort(data["index"])
    np.testing.assert_array_equal(data["index"][order], rows)
    np.testing.assert_array_equal(data["objective"][order], np.asarray(archive.fitness)[rows])
    np.testing.assert_array_equal(
        data["solution"][order], np.asarray(flat_genotypes(archive.genotypes))[rows]
    )
    np.testing.assert_allclose(
        data["measures"][order], np.asarray(archive.descriptors)[rows], rtol=2e-6, atol=1e-7
    )
    return data["measures"][order], np.asarray(archive.descriptors)[rows]


@needs_ribs_marks
def test_a_grid_converts_to_a_pyribs_grid_with_its_boundaries_and_each_elite_in_its_cell():
    archive = grid_with_elites_on_cell_boundaries()
    peer = to_ribs(archive, qd_score_offset=-3.0)
    assert type(peer).__name__ == "GridArchive"
    np.testing.assert_array_equal(peer.dims, archive.cells)
    for axis, cells in enumerate(archive.cells):
        low, high = float(archive.low[axis]), float(archive.high[axis])
        np.testing.assert_allclose(peer.boundaries[axis], low + np.arange(cells + 1) * (high - low) / cells)
    measures, descriptors = assert_same_elites_per_cell(peer, archive)
    # some elites lie where float64 and float32 disagree on the cell; they were moved home, by rounding
    assert np.any(measures != descriptors)
    np.testing.assert_allclose(peer.stats.qd_score, archive.metrics(-3.0)["qd_score"], rtol=1e-6)
    assert len(to_ribs(emptied(archive))) == 0
    with pytest.raises(PeerFormatError, match="a grid archive's are its low and high"):
        to_ribs(archive, ranges=[(0.0, 1.0), (0.0, 1.0)])


@needs_ribs_marks
def test_a_threshold_archive_over_a_cvt_converts_as_its_best_elites_over_the_same_centroids():
    archive = cvt_with_elites()
    peer = to_ribs(archive)
    assert type(peer).__name__ == "CVTArchive"
    np.testing.assert_array_equal(peer.centroids, archive.elites.centroids)
    assert_same_elites_per_cell(peer, archive.elites)


@needs_ribs_marks
def test_elites_off_their_nearest_centroids_cell_are_refused_not_moved_by_pyribs():
    archive = cvt_with_elites().elites
    first, second = np.flatnonzero(np.asarray(archive.filled))[:2]
    swapped = np.arange(archive.size)
    swapped[[first, second]] = swapped[[second, first]]
    rows = lambda a: (a.fitness, a.descriptors, a.genotypes)  # noqa: E731
    off_cells = eqx.tree_at(rows, archive, jax.tree.map(lambda leaf: leaf[swapped], rows(archive)))
    message = f"pyribs finds 2 of the 28 elites in other cells than theirs \\(niches {first}, {second}\\)"
    with pytest.raises(PeerFormatError, match=message):
        to_ribs(off_cells)


@needs_ribs_marks
@pytest.mark.parametrize("kind", ["grid", "cvt"])
def test_ribs_visualize_draws_the_converted_archive(kind):
    from matplotlib.figure import Figure
    from ribs.visualize import cvt_archive_heatmap, grid_archive_heatmap

    archive = grid_with_elites_on_cell_boundaries() if kind == "grid" else cvt_with_elites()
    heatmap = grid_archive_heatmap if kind == "grid" else cvt_archive_heatmap
    figure = Figure()
    axes = figure.add_subplot()
    heatmap(to_ribs(archive), ax=axes)
    assert axes.collections
    figure.savefig(io.BytesIO(), format="png")


def example(name: str) -> str:
    """The Python block after ``<!-- example: name -->`` on the docs page of this module."""
    text = (ROOT / "docs" / "scores-and-formats.md").read_text()
    return re.search(rf"<!-- example: {name} -->\n```python\n(.*?)```", text, re.S).group(1)


def run_examples(names, directory, monkeypatch) -> dict:
    """The docs page's examples ``names``, one after the other in one namespace, run in ``directory``."""
    monkeypatch.chdir(directory)
    namespace: dict = {}
    for name in names:
        exec(compile(example(name), f"docs/scores-and-formats.md ({name})", "exec"), namespace)
    return namespace


@pytest.mark.slow
def test_the_qdax_example_of_the_docs_runs(tmp_path, monkeypatch):
    namespace = run_examples(["scores", "qdax"], tmp_path, monkeypatch)
    assert sorted(path.name for path in (tmp_path / "runs" / "arm-qdax").iterdir()) == sorted(
        f"{name}.npy" for name in QDAX_FILES
    )
    assert int(namespace["reloaded"].filled.sum()) == int(namespace["archive"].filled.sum()) > 0


@pytest.mark.slow
@needs_ribs_marks
def test_the_ribs_example_of_the_docs_runs(tmp_path, monkeypatch):
    namespace = run_examples(["scores", "ribs"], tmp_path, monkeypatch)
    assert (tmp_path / "arm-heatmap.png").stat().st_size > 0
    assert namespace["peer"].stats.num_elites == int(namespace["archive"].filled.sum())
