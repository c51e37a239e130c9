"""The sweep's summary table: one row per run, written as CSV (always) and Parquet (with the
``sweep`` extra's pyarrow), rewritten after every finished run so a stopped sweep keeps it."""

from __future__ import annotations

import csv
import os
from collections.abc import Sequence
from pathlib import Path
from typing import Any

__all__ = ["PARQUET_MISSING", "columns", "write"]

#: Columns that come first and last, in this order; parameters and metrics sit between.
LEADING = ("run",)
COUNTS = (
    "status",
    "frames",
    "steps",
    "rejected",
    "wall_time",
    "audit_drift",
    "audit_relative_drift",
    "resumed_after_frame",
)
TRAILING = ("error", "recording")
#: What the summary says when it cannot write Parquet.
PARQUET_MISSING = "summary.parquet needs pyarrow: pip install 'gelatina[sweep]'"


def columns(parameters: Sequence[str], rows: Sequence[dict[str, Any]]) -> list[str]:
    """The table's columns: run, the parameters, the counts, the metrics (in the order first
    seen), error and recording."""
    fixed = [*LEADING, *parameters, *COUNTS, *TRAILING]
    metrics: list[str] = []
    for row in rows:
        metrics += [k for k in row if k not in fixed and k not in metrics]
    return [*LEADING, *parameters, *COUNTS, *metrics, *TRAILING]


def write(folder: Path, parameters: Sequence[str], rows: Sequence[dict[str, Any]]) -> list[Path]:
    """Writes ``summary.csv`` (and ``summary.parquet`` when pyarrow is there) in `folder`, rows
    by run; returns the files written. Each file is written beside and renamed over the old one,
    so a reader never sees half a table."""
    names = columns(parameters, rows)
    ordered = sorted(rows, key=lambda r: int(r["run"]))
    written = [folder / "summary.csv"]
    partial = folder / "summary.csv.partial"
    with partial.open("w", newline="", encoding="utf-8") as f:
        out = csv.DictWriter(f, fieldnames=names, restval="")
        out.writeheader()
        for row in ordered:
            out.writerow({k: _cell(row.get(k, "")) for k in names})
    os.replace(partial, written[0])
    try:
        import pyarrow as pa
        import pyarrow.parquet as pq
    except ImportError:
        return written
    table = pa.table({k: _parquet_column([row.get(k) for row in ordered]) for k in names})
    partial = folder / "summary.parquet.partial"
    pq.write_table(table, partial)
    os.replace(partial, folder / "summary.parquet")
    return [*written, folder / "summary.parquet"]


def _cell(value: Any) -> Any:
    """Lists (vector parameters) as their TOML text, the rest as they are."""
    if isinstance(value, list):
        return "[" + ", ".join(str(v) for v in value) + "]"
    return value


def _parquet_column(values: list[Any]) -> list[Any]:
    """Parquet columns hold one type: a column of numbers (or of booleans, or of text) stays as
    it is; a mixed one (a metric's error beside numbers, vector parameters) becomes text."""
    kinds = {
        bool if isinstance(v, bool) else float if isinstance(v, int | float) else str for v in values if v is not None
    }
    if len(kinds) <= 1 and all(v is None or isinstance(v, bool | int | float | str) for v in values):
        return values
    return [None if v is None else str(_cell(v)) for v in values]
