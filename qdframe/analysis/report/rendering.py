"""The report's tables as text, by pandas: Markdown (tabulate's pipe tables), LaTeX (pandas'
booktabs ``tabular``), and ``tables/<name>.csv`` and ``.tex`` written to disk."""

from __future__ import annotations

import math
from pathlib import Path

import pandas as pd

from .tables import Cell


def cell_text(cell: Cell, column: str, formats: dict[str, str]) -> str:
    """A cell as Markdown and LaTeX show it: a number in its column's format, ``n/a`` for none."""
    if isinstance(cell, str):
        return cell
    if cell is None or (isinstance(cell, float) and math.isnan(cell)):
        return "n/a"
    if isinstance(cell, int):
        return str(cell)
    return format(cell, formats.get(column, "+.2f" if column.endswith("(diff)") else ".2f"))


def texts(table: pd.DataFrame) -> pd.DataFrame:
    """``table``'s cells as text (`cell_text`), in the same columns."""
    formats = table.attrs.get("formats", {})
    return pd.DataFrame(
        {column: [cell_text(cell, column, formats) for cell in table[column]] for column in table.columns},
        columns=table.columns,
        dtype=object,
    )


def numeric(table: pd.DataFrame) -> list[bool]:
    """Per column, whether it holds numbers (right-aligned)."""
    return [any(isinstance(cell, int | float) for cell in table[column]) for column in table.columns]


def markdown(table: pd.DataFrame) -> str:
    """``table`` as a Markdown pipe table, numbers right-aligned."""
    shown = texts(table).map(lambda text: text.replace("|", "\\|"))
    shown.columns = [column.replace("|", "\\|") for column in table.columns]
    align = ["right" if number else "left" for number in numeric(table)]
    return shown.to_markdown(index=False, tablefmt="pipe", colalign=align, disable_numparse=True)


def latex(table: pd.DataFrame) -> str:
    """``table`` as a LaTeX ``tabular`` in booktabs style (``\\usepackage{booktabs}``), text escaped."""
    align = "".join("r" if number else "l" for number in numeric(table))
    styler = texts(table).style.hide(axis="index").format(escape="latex").format_index(escape="latex", axis=1)
    body = styler.to_latex(column_format=align, hrules=True)
    return f"% {table.attrs['title']}; needs \\usepackage{{booktabs}}\n{body}"


def write_table(table: pd.DataFrame, directory: Path) -> None:
    """``<name>.csv`` (full precision, ``n/a`` for none) and ``<name>.tex`` in ``directory``."""
    directory.mkdir(parents=True, exist_ok=True)
    name = table.attrs["name"]
    table.to_csv(directory / f"{name}.csv", index=False, na_rep="n/a", lineterminator="\r\n")
    (directory / f"{name}.tex").write_text(latex(table))
