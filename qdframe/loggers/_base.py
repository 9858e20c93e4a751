"""What the optional loggers share: rows as scalars at a step."""

from __future__ import annotations

from collections.abc import Iterator

from ..core.types import MetricRows


def scalar_rows(rows: MetricRows) -> Iterator[tuple[int, dict[str, float]]]:
    """Each row as its step and its other values, for backends that plot scalars against a step.

    The step is the row's generation, rounded down to the whole generation it
    falls in where it is fractional (PPO's: transitions over one generation's).
    Values a run does not have (``None``) are left out.
    """
    for values in zip(*rows.values(), strict=True):
        row = dict(zip(rows, values, strict=True))
        step = int(row.pop("generation"))
        yield step, {name: float(value) for name, value in row.items() if value is not None}
