"""Reports over finished runs: the paper's tables, significance tests and figures, nothing rerun.

`discover` finds the finished runs under some directories and a `Study` groups them
(`records`); `write_report` writes the tables (`tables`: DataFrames, as Markdown, CSV and
LaTeX by `rendering`) and the PNG figures (`figures`) with ``report.md``, and with ``paper=True``
the paper's numbers (`paper`) and the difference beside tables 1, 2 and 3.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import pandas as pd

from .figures import BUDGET_AXIS, on_common_grid, scaled_best, write_figures
from .paper import (
    KEY_FIGURES,
    PAPER_DESCRIPTORS,
    PAPER_METHODS,
    PAPER_TABLES,
    PAPER_TASKS,
    load_paper_tables,
)
from .records import (
    RESULT_FILES,
    SEED_DIRECTORY,
    ReportError,
    Run,
    Study,
    Task,
    build_tasks,
    discover,
    finished,
    method_label,
    paper_method,
    read_metrics,
    read_run,
    unfinished,
)
from .rendering import cell_text, latex, markdown, numeric, texts, write_table
from .tables import (
    Cell,
    best_table,
    corrected_qd_score,
    corrected_table,
    key_figures,
    key_figures_table,
    mann_whitney,
    mann_whitney_table,
    report_table,
    runs_table,
    scores_table,
    solved_table,
    tasks_table,
    versus_table,
)

__all__ = [
    "BUDGET_AXIS",
    "KEY_FIGURES",
    "PAPER_DESCRIPTORS",
    "PAPER_METHODS",
    "PAPER_TABLES",
    "PAPER_TASKS",
    "RESULT_FILES",
    "SEED_DIRECTORY",
    "Cell",
    "ReportError",
    "Run",
    "Study",
    "Task",
    "best_table",
    "corrected_qd_score",
    "corrected_table",
    "build_tasks",
    "cell_text",
    "discover",
    "finished",
    "key_figures",
    "key_figures_table",
    "latex",
    "load_paper_tables",
    "mann_whitney",
    "mann_whitney_table",
    "markdown",
    "method_label",
    "on_common_grid",
    "numeric",
    "paper_method",
    "read_metrics",
    "read_run",
    "report_table",
    "runs_table",
    "scaled_best",
    "scores_table",
    "solved_table",
    "tasks_table",
    "texts",
    "unfinished",
    "versus_table",
    "write_figures",
    "write_report",
    "write_table",
]


def write_report(
    study: Study,
    out: Path,
    *,
    paper: bool = False,
    command: str | None = None,
    baseline: Study | None = None,
    pairs: Sequence[tuple[str, str]] = (),
    skipped: Sequence[Path] = (),
) -> Path:
    """Write the report of ``study`` into ``out``: ``report.md``, ``tables/`` and ``figures/``.

    ``paper`` puts the paper's numbers and the difference beside tables 1, 2 and 3;
    ``baseline``, another study, adds `versus_table` over ``pairs`` and every method
    the two share by label; ``command``, the command that made the report, and
    ``skipped``, unfinished runs left out, are recorded in ``report.md``. Returns
    the path of ``report.md``.
    """
    reference = load_paper_tables() if paper else None
    results = [
        tasks_table(study),
        solved_table(study, reference),
        best_table(study, reference),
        key_figures_table(study, reference),
        mann_whitney_table(study),
    ]
    if any(run.corrected is not None for run in study.runs):
        results.append(corrected_table(study))
        results.append(
            mann_whitney_table(study, corrected_qd_score, "mann_whitney_corrected", "the corrected QD score")
        )
    if any(run.scores is not None for run in study.runs):
        results.append(scores_table(study))
    if baseline is not None:
        shared = [(method, method) for method in study.methods if method in baseline.methods]
        results.append(versus_table(study, baseline, [*shared, *(p for p in pairs if p not in shared)]))
    runs = runs_table(study)
    for table in [*results, runs]:
        write_table(table, out / "tables")
    figures = write_figures(study, out / "figures")
    made = f", made by `{command}`" if command else ""
    lines = ["# qdframe report", ""]
    lines += [
        f"{study.size()}{made}.",
        "",
    ]
    if skipped:
        shown = ", ".join(f"`{path}`" for path in skipped)
        lines += [f"Left out, not finished when the report was made ({len(skipped)}): {shown}.", ""]
    if paper:
        lines += [
            "Beside tables 1, 2 and 3: the paper's numbers (10 runs per method and task) and ours minus "
            "the paper's; blank where the paper has no such method or task.",
            "",
        ]

    def section(table: pd.DataFrame) -> list[str]:
        name = table.attrs["name"]
        files = f"[CSV](tables/{name}.csv), [LaTeX](tables/{name}.tex)"
        return [
            f"## {table.attrs['title']}",
            "",
            table.attrs["note"],
            "",
            markdown(table) if len(table) else "(none)",
            "",
            files,
            "",
        ]

    for table in results:
        lines += section(table)
    lines += ["## Figures", ""]
    for caption, file in figures:
        lines += [f"### {caption}", "", f"![{caption}](figures/{file})", ""]
    lines += section(runs)
    (out / "report.md").write_text("\n".join(lines))
    return out / "report.md"
