"""The report's tables as text: Markdown, LaTeX (booktabs, special characters escaped), and
``tables/<name>.csv`` and ``.tex`` written to disk."""

from __future__ import annotations

import csv
import math
import re
from collections.abc import Sequence
from pathlib import Path

from .tables import Cell, Table


def markdown(table: Table) -> str:
    """``table`` as a Markdown table, numbers right-aligned."""

    def line(cells: Sequence[str]) -> str:
        return "| " + " | ".join(cell.replace("|", "\\|") for cell in cells) + " |"

    rule = ["---:" if table.numeric(i) else "---" for i in range(len(table.columns))]
    return "\n".join([line(table.columns), "| " + " | ".join(rule) + " |", *map(line, table.texts())])


LATEX_SPECIAL = re.compile(r"[\\&%$#_{}~^]")
LATEX_ESCAPES = {"\\": r"\textbackslash{}", "~": r"\textasciitilde{}", "^": r"\textasciicircum{}"}


def _latex_text(text: str) -> str:
    return LATEX_SPECIAL.sub(lambda match: LATEX_ESCAPES.get(match[0], "\\" + match[0]), text)


def latex(table: Table) -> str:
    """``table`` as a LaTeX ``tabular`` in booktabs style (``\\usepackage{booktabs}``)."""

    def line(cells: Sequence[str]) -> str:
        return " & ".join(_latex_text(cell) for cell in cells) + r" \\"

    align = "".join("r" if table.numeric(i) else "l" for i in range(len(table.columns)))
    return "\n".join(
        [
            f"% {table.title}; needs \\usepackage{{booktabs}}",
            f"\\begin{{tabular}}{{{align}}}",
            r"\toprule",
            line(table.columns),
            r"\midrule",
            *map(line, table.texts()),
            r"\bottomrule",
            r"\end{tabular}",
            "",
        ]
    )


def write_table(table: Table, directory: Path) -> None:
    """``<name>.csv`` (full precision, ``n/a`` for none) and ``<name>.tex`` in ``directory``."""
    directory.mkdir(parents=True, exist_ok=True)

    def value(cell: Cell) -> str:
        if cell is None or (isinstance(cell, float) and math.isnan(cell)):
            return "n/a"
        return repr(cell) if isinstance(cell, float) else str(cell)

    with (directory / f"{table.name}.csv").open("w", newline="") as handle:
        writer = csv.writer(handle)
        writer.writerow(table.columns)
        writer.writerows([value(cell) for cell in row] for row in table.rows)
    (directory / f"{table.name}.tex").write_text(latex(table))
