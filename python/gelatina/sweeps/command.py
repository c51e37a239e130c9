"""``gelatina sweep``: the command line of :func:`gelatina.sweep`, with a progress display over
the whole sweep and one line per finished run."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

from gelatina.errors import GelatinaError

__all__ = ["add_parser", "run"]


def add_parser(sub: Any) -> None:
    p = sub.add_parser(
        "sweep",
        help="run a scene over a grid or random draws of its parameters",
        description="Run a scene file at every point of its parameters (local processes, or Ray), each run a "
        "recording, with a summary table (CSV, Parquet). Run it again to finish an interrupted sweep.",
        epilog="example: gelatina sweep examples/torus.toml --set materials.torus.young=1e5,2e5 "
        "--set simulation.rtol=1e-3,1e-4 -o torus-sweep",
    )
    p.add_argument("scene", type=Path, help="scene file (.toml)")
    p.add_argument(
        "--set",
        dest="parameters",
        action="append",
        required=True,
        metavar="PATH=VALUES",
        help="a parameter: PATH=V1,V2,... or PATH=LOW..HIGH (with --samples; LOW..HIGH:log for a logarithmic "
        "range); PATH is a key of the scene file, e.g. materials.jelly.young, simulation.rtol, bodies.torus.velocity",
    )
    combine = p.add_mutually_exclusive_group()
    combine.add_argument("--grid", dest="mode", action="store_const", const="grid", help="every combination (default)")
    combine.add_argument("--zip", dest="mode", action="store_const", const="zip", help="the i-th values together")
    p.add_argument("--samples", type=int, help="random draws of the ranges")
    p.add_argument("--seed", type=int, default=0, help="seed of the random draws (default 0)")
    p.add_argument("--workers", type=int, help="runs at a time (default: one per core)")
    p.add_argument(
        "--ray",
        metavar="ADDRESS",
        help="run on Ray: 'auto' starts a local Ray instance, another address joins that cluster "
        "(needs gelatina[sweep])",
    )
    p.add_argument(
        "--metric",
        dest="metrics",
        action="append",
        default=[],
        metavar="NAME",
        help="a column of the summary: lowest_point, final_centre, max_strain_energy, final_kinetic_energy, or "
        "module:function (a function of the recording)",
    )
    p.add_argument("-o", "--output", type=Path, required=True, help="folder of the sweep's recordings and summary")
    p.add_argument("--overwrite", action="store_true", help="start every run again (or replace another sweep)")
    p.add_argument("--quiet", action="store_true", help="no progress display")


def run(args: argparse.Namespace) -> int:
    from rich.console import Console
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn

    from gelatina.sweeps import parse_set, sweep
    from gelatina.sweeps.summary import PARQUET_MISSING
    from gelatina.sweeps.task import COMPLETE

    parameters: dict[str, Any] = {}
    for text in args.parameters:
        path, values = parse_set(text)
        if path in parameters:
            raise GelatinaError(f"--set {path} is given twice")
        parameters[path] = values
    console = Console(stderr=True, soft_wrap=True)
    progress = Progress(
        TextColumn("sweep"),
        BarColumn(),
        MofNCompleteColumn(),
        TextColumn("runs, {task.fields[failed]} failed"),
        TimeElapsedColumn(),
        console=console,
        disable=args.quiet,
    )
    bar = progress.add_task("sweep", total=None, failed=0)
    failed = 0

    def on_run(row: dict[str, Any], done: int, total: int) -> None:
        nonlocal failed
        shown = " ".join(f"{p}={row.get(p)}" for p in parameters)
        if row["status"] == COMPLETE:
            resumed = f", resumed after frame {row['resumed_after_frame']}" if row["resumed_after_frame"] >= 0 else ""
            line = (
                f"run {row['run']} {shown}: {row['frames']} frames, {row['steps']} steps ({row['rejected']} rejected), "
                f"{row['wall_time']:.2f} s{resumed}"
            )
        else:
            failed += 1
            line = f"run {row['run']} {shown}: [red]failed[/]: {row['error']}"
        progress.update(bar, completed=done, total=total, failed=failed)
        if not args.quiet:
            progress.console.print(line)

    with progress:
        result = sweep(
            args.scene,
            parameters,
            output=args.output,
            mode=args.mode or "grid",
            samples=args.samples,
            seed=args.seed,
            workers=args.workers,
            ray=args.ray,
            metrics=args.metrics,
            overwrite=args.overwrite,
            on_run=on_run,
        )
    console.print(
        f"{len(result.rows)} runs, {len(result.failed)} failed; summary: " + ", ".join(map(str, result.files))
    )
    if not any(f.suffix == ".parquet" for f in result.files):
        console.print(PARQUET_MISSING)
    return 0 if not result.failed else 1
