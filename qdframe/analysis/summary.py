"""Summaries of multi-seed runs: per seed, over seeds, and one plot for several methods."""

from __future__ import annotations

import csv
import json
from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np

from ..core.results import RunResult
from .plots import plot_best_over_seeds


def seed_rows(results: Sequence[RunResult], seeds: Sequence[int]) -> list[dict[str, float | int | None]]:
    """Per seed: best fitness, first solved generation (or ``None``), final coverage and QD score."""
    return [
        {
            "seed": seed,
            "best_fitness": result.best_fitness,
            "solved_generation": result.solved_generation,
            "coverage": float(result.metrics["coverage"][-1]),
            "qd_score": float(result.metrics["qd_score"][-1]),
        }
        for seed, result in zip(seeds, results, strict=True)
    ]


def over_seeds(results: Sequence[RunResult]) -> dict[str, float | int]:
    """Seeds run and solved, and the mean and standard error of the best fitness."""
    best = np.array([result.best_fitness for result in results])
    error = float(best.std(ddof=1) / np.sqrt(best.size)) if best.size > 1 else float("nan")
    return {
        "seeds": int(best.size),
        "solved": sum(result.solved_generation is not None for result in results),
        "best_fitness_mean": float(best.mean()),
        "best_fitness_sem": error,
    }


def write_summary(out: Path, runs: Mapping[str, tuple[Sequence[int], Sequence[RunResult]]]) -> str:
    """Write ``summary.json``, ``summary.csv`` and ``best_fitness.png`` to ``out``; return a table.

    ``runs`` maps a method's name (its config) to its seeds and their results.
    """
    out.mkdir(parents=True, exist_ok=True)
    report = {
        name: {"over_seeds": over_seeds(results), "per_seed": seed_rows(results, seeds)}
        for name, (seeds, results) in runs.items()
    }
    (out / "summary.json").write_text(json.dumps(report, indent=2))
    with (out / "summary.csv").open("w", newline="") as handle:
        writer = csv.writer(handle)
        writer.writerow(["method", "seed", "best_fitness", "solved_generation", "coverage", "qd_score"])
        for name, entry in report.items():
            for row in entry["per_seed"]:
                writer.writerow([name, *row.values()])
    curves = {
        name: (
            results[0].metrics["generation"],
            np.stack([result.metrics["max_fitness"] for result in results]),
        )
        for name, (_, results) in runs.items()
    }
    thresholds = {name: results[0].solved_threshold for name, (_, results) in runs.items()}
    plot_best_over_seeds(curves, thresholds, out / "best_fitness.png")
    lines = [f"{'method':<28}{'solved':>8}{'best fitness (mean +- s.e.)':>30}"]
    for name, entry in report.items():
        summary = entry["over_seeds"]
        lines.append(
            f"{name:<28}{summary['solved']:>4}/{summary['seeds']:<3}"
            f"{summary['best_fitness_mean']:>18.2f} +- {summary['best_fitness_sem']:.2f}"
        )
    return "\n".join(lines)
