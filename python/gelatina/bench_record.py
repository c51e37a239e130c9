"""Benchmark results as a machine-readable record, and their history.

``gelatina bench --json FILE`` writes the figures of a run as one JSON document: the gelatina
version, the commit (when run in a git checkout), the time, the machine (CPU model, cores) and
its speed measured in the same process — the memory-bandwidth triad on 1 and 2 threads before
and after the benchmarks — and every figure under a flat, stable name such as
``torus[rkf45,rtol=0.0001].wall_s`` or ``sizes[100k].force_ns_per_tet_2t``.
``scripts/bench_history.sh`` writes one per commit into ``benchmarks/history/``;
``gelatina bench --compare OLD.json NEW.json`` prints each figure's ratio new / old, marking
those worse by more than :data:`REGRESSION_RATIO` (:data:`QUICK_REGRESSION_RATIO` when either
record is of a quick run: two repeats of the same commit differ by up to 15 % on this shared
machine), with the machine's speed change in the title. The triad is not divided out: most
figures are not bound by memory bandwidth, and the triad itself moves by several per cent from
run to run; a comparison whose triads differ by more than the threshold says so, and is worth
repeating on a quieter machine.
"""

from __future__ import annotations

import datetime
import json
import os
import platform
import subprocess
from pathlib import Path
from typing import Any

from rich.console import Console
from rich.markup import escape
from rich.table import Table

from gelatina import __version__

__all__ = ["QUICK_REGRESSION_RATIO", "REGRESSION_RATIO", "compare", "record", "write"]

#: Record format, checked when records are compared.
RECORD_FORMAT = "gelatina-bench"
RECORD_VERSION = 1
#: A figure that got worse by more than this factor is marked (full runs, five repeats each)…
REGRESSION_RATIO = 1.10
#: …and by more than this where a record is of a quick run (two repeats).
QUICK_REGRESSION_RATIO = 1.25
#: Field names of each section's rows: the labels that name a row, then its figures.
ROW_FIELDS: dict[str, tuple[tuple[str, ...], tuple[str, ...]]] = {
    "torus": (("integrator", "rtol"), ("wall_s", "steps", "rejected", "audit_drift")),
    "sizes": (
        ("size",),
        (
            "tets",
            "vertices",
            "build_s",
            "force_ns_per_tet_1t",
            "force_ns_per_tet_2t",
            "mass_solve_s",
            "solve_over_force",
            "mass_solver",
            "factor_nnz",
            "solve_iterations",
            "per_tet_force_ns_per_tet_1t",
            "per_tet_force_ns_per_tet_2t",
            "force_lanes",
        ),
    ),
    "ccd": (("kind",), ("queries", "queries_per_s", "missed", "false_positives")),
    "implicit.torus": (
        ("integrator", "settings"),
        ("wall_s", "rms_error", "steps", "rejected", "newton_iterations", "factorizations"),
    ),
    "implicit.bunny": (
        ("integrator", "fixed_step"),
        ("wall_per_simulated_s", "lowest_y", "newton_iterations", "factorizations", "newton_seconds"),
    ),
    "implicit.beam": (
        ("solver",),
        ("wall_per_step_s", "newton_per_step", "factorizations", "factor_s", "factor_nnz"),
    ),
}
STACK_FIELDS = ("wall_per_simulated_s", "collision_share", "simulated_s", "steps", "rejected")
#: Figures where more is better (all others are costs: times, counts, errors).
HIGHER_IS_BETTER = ("queries_per_s",)


def _label(value: Any, name: str) -> str:
    if isinstance(value, dict):
        return ",".join(f"{k}={v:g}" if isinstance(v, float) else f"{k}={v}" for k, v in value.items())
    if isinstance(value, float):
        return f"{name}={value:g}"
    return str(value)


def _figures(results: dict[str, Any]) -> dict[str, float]:
    """The results' numbers under flat names (labels and text fields are left out)."""
    out: dict[str, float] = {}
    sections = dict(results)
    for key, value in results.get("implicit", {}).items():
        sections[f"implicit.{key}"] = value
    for section, (labels, fields) in ROW_FIELDS.items():
        for row in sections.get(section, []):
            name = ",".join(_label(v, n) for v, n in zip(row[: len(labels)], labels, strict=True))
            for field, value in zip(fields, row[len(labels) :], strict=False):
                if isinstance(value, int | float) and not isinstance(value, bool):
                    out[f"{section}[{name}].{field}"] = float(value)
    if "stack" in results:
        for field, value in zip(STACK_FIELDS, results["stack"], strict=False):
            out[f"stack.{field}"] = float(value)
    return out


def _commit() -> str | None:
    try:
        done = subprocess.run(
            ["git", "rev-parse", "HEAD"],
            capture_output=True,
            text=True,
            cwd=Path(__file__).resolve().parent,
            timeout=10,
        )
    except (OSError, subprocess.SubprocessError):
        return None
    return done.stdout.strip() or None if done.returncode == 0 else None


def _cpu() -> str:
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


def record(results: dict[str, Any], *, quick: bool, repeats: int) -> dict[str, Any]:
    """The record of one `gelatina bench` run (see the module's notes)."""
    before, after = results.get("stream", ([], []))
    return {
        "format": RECORD_FORMAT,
        "version": RECORD_VERSION,
        "gelatina": __version__,
        "commit": _commit(),
        "time": datetime.datetime.now(datetime.UTC).isoformat(timespec="seconds"),
        "quick": quick,
        "repeats": repeats,
        "machine": {
            "cpu": _cpu(),
            "cores": os.cpu_count(),
            "triad_bytes_per_s": {"before": list(before), "after": list(after)},
        },
        "figures": _figures(results),
    }


def write(path: Path, results: dict[str, Any], *, quick: bool, repeats: int) -> dict[str, Any]:
    """Writes the record of `results` to `path` (JSON); returns it."""
    doc = record(results, quick=quick, repeats=repeats)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(doc, indent=1, sort_keys=True) + "\n", encoding="utf-8")
    return doc


def _read(path: Path) -> dict[str, Any]:
    from gelatina.errors import GelatinaError

    try:
        doc = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError) as e:
        raise GelatinaError(f"{path}: cannot read a benchmark record ({e})") from None
    if not isinstance(doc, dict) or doc.get("format") != RECORD_FORMAT:
        raise GelatinaError(f"{path}: not a benchmark record (written by `gelatina bench --json`)")
    return doc


def _speed(doc: dict[str, Any]) -> float:
    """The machine's speed during a run: the mean of its 2-thread triads [bytes/s]."""
    triads = doc["machine"]["triad_bytes_per_s"]
    values = [t[-1] for t in (triads["before"], triads["after"]) if t]
    return sum(values) / len(values) if values else float("nan")


def compare(old_path: Path, new_path: Path, console: Console) -> list[str]:
    """Prints every figure of both records with its ratio new / old, marking those worse (or
    better) beyond the threshold; returns the names of the figures that got worse."""
    old, new = _read(old_path), _read(new_path)
    threshold = QUICK_REGRESSION_RATIO if old.get("quick") or new.get("quick") else REGRESSION_RATIO
    machine = _speed(new) / _speed(old)
    table = Table(
        title=escape(
            f"{old_path.name} ({(old.get('commit') or '?')[:9]}) → {new_path.name} "
            f"({(new.get('commit') or '?')[:9]}); machine speed (2-thread triad) ×{machine:.2f}; "
            f"marked beyond ×{threshold:g}"
        )
    )
    for col in ("figure", "old", "new", "new / old", ""):
        table.add_column(escape(col), justify="right" if col not in ("figure", "") else "left")
    worse = []
    for name in sorted(set(old["figures"]) & set(new["figures"])):
        a, b = old["figures"][name], new["figures"][name]
        ratio = b / a if a else float("inf") if b else 1.0
        badness = 1 / ratio if any(name.endswith(f) for f in HIGHER_IS_BETTER) and ratio else ratio
        flag = "worse" if badness > threshold else "better" if badness < 1 / threshold else ""
        if flag == "worse":
            worse.append(name)
        table.add_row(escape(name), f"{a:.4g}", f"{b:.4g}", f"{ratio:.3f}", flag)
    console.print(table)
    if not 1 / threshold <= machine <= threshold:
        console.print(f"the machine's speed changed by ×{machine:.2f} between the runs: repeat on a quieter machine")
    missing = sorted(set(old["figures"]) ^ set(new["figures"]))
    if missing:
        console.print(f"in one record only: {', '.join(missing)}")
    return worse
