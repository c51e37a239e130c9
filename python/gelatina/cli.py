"""The ``gelatina`` command: run scenes, inspect recordings, benchmark.

Errors are printed as one sentence on standard error with exit code 2; never a traceback.
"""

from __future__ import annotations

import argparse
import sys
import warnings
from pathlib import Path
from typing import Any

import numpy as np

from gelatina.errors import GelatinaError
from gelatina.interruption import RunInterrupted
from gelatina.vocabulary import INTEGRATOR_CHOICES, LINEAR_SOLVERS

__all__ = ["main"]

#: Exit code for errors a user can fix (bad input, missing file).
EXIT_USER_ERROR = 2
#: Exit code after Ctrl-C.
EXIT_INTERRUPTED = 130
#: Pixel ratio `gelatina view` suggests for browsers without a GPU: half the pixels per side,
#: at which software WebGL paints a 100k-tet recording at its 30 frames per second on two cores
#: (docs/benchmarks.md).
SOFTWARE_PIXEL_RATIO = 0.5
#: Largest pixel ratio `gelatina view --pixel-ratio` takes (high-density screens use 2 or 3).
MAX_PIXEL_RATIO = 4.0


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="gelatina",
        description="Dynamic animation of elastic solid bodies made of linear tetrahedra.",
    )
    from gelatina import __version__

    p.add_argument("--version", action="version", version=f"gelatina {__version__}")
    sub = p.add_subparsers(dest="command", required=True, metavar="COMMAND")

    run = sub.add_parser(
        "run", help="simulate a scene file and write a recording", description="Simulate a scene file."
    )
    run.add_argument("scene", type=Path, nargs="?", help="scene file (.toml)")
    run.add_argument(
        "--from",
        dest="from_recording",
        type=Path,
        metavar="RECORDING",
        help="rerun the scene a recording holds, with its settings (the same frames); the output defaults to "
        "RECORDING's name with .rerun.h5",
    )
    run.add_argument("-o", "--output", type=Path, help="recording to write (.h5); default: the scene's output")
    run.add_argument("--duration", type=float, help="simulated seconds (overrides the scene)")
    run.add_argument("--fps", type=float, help="frames per second (overrides the scene)")
    run.add_argument(
        "--integrator",
        choices=INTEGRATOR_CHOICES,
        help="time integrator (overrides the scene; auto: implicit-euler where bodies touch colliders or each other)",
    )
    run.add_argument("--rtol", type=float, help="relative tolerance (overrides the scene)")
    run.add_argument("--atol", type=float, help="absolute tolerance (overrides the scene)")
    run.add_argument("--fixed-step", "--dt", type=float, help="fixed time step dt [s] (overrides the scene)")
    run.add_argument(
        "--newton-tolerance", type=float, help="implicit methods: Newton's tolerance (fraction of the step's)"
    )
    run.add_argument(
        "--newton-max-iterations", type=int, help="implicit methods: Newton iterations before a stage fails"
    )
    run.add_argument(
        "--linear-solver", choices=LINEAR_SOLVERS, help="implicit methods: how Newton's systems are solved"
    )
    run.add_argument("--static", action="store_true", default=None, help="solve for the static equilibrium (one frame)")
    run.add_argument("--quiet", action="store_true", help="no progress bar")
    run.add_argument("--overwrite", action="store_true", default=None, help="replace an existing recording")
    run.add_argument(
        "--resume",
        nargs="?",
        const=True,
        type=Path,
        metavar="RECORDING",
        help="go on with a killed or interrupted run from its last checkpoint (the output, or RECORDING); "
        "a complete recording is left as it is, a missing one started",
    )

    info = sub.add_parser(
        "info",
        help="summarize a recording or a mesh",
        description="Summarize a recording file, or report a mesh file's quality (tet meshes) or check (surfaces).",
    )
    info.add_argument("recording", type=Path, help="recording file (.h5) or mesh file (.msh, .vtu, .obj, .stl, …)")

    mesh = sub.add_parser(
        "mesh",
        help="tetrahedralize a surface mesh and report mesh quality",
        description="Tetrahedralize a triangle surface (OBJ, STL, PLY, …) with fTetWild (or TetGen), after checking "
        "and repairing it, and write the tet mesh; or report the quality of a tet mesh.",
    )
    mesh.add_argument("input", type=Path, help="surface mesh (.obj, .stl, .ply, .off, …) or tet mesh (.msh, .vtu, …)")
    mesh.add_argument("-o", "--output", type=Path, help="tet mesh to write (.msh, .vtu, .vtk, .mesh, …)")
    size = mesh.add_mutually_exclusive_group()
    size.add_argument("--edge-length", type=float, help="target tet edge length [m] (default: 1/20 of the diagonal)")
    size.add_argument("--max-volume", type=float, help="largest tet volume [m³] (as a regular tet's edge)")
    mesh.add_argument("--epsilon", type=float, help="fTetWild's envelope, a fraction of the diagonal (default 1e-3)")
    mesh.add_argument("--backend", choices=("ftetwild", "tetgen"), default="ftetwild", help="tetrahedralizer")
    mesh.add_argument("--report", action="store_true", help="print the mesh's quality report")
    for flag, default, what in (
        ("--young", 1e5, "Young's modulus [Pa]"),
        ("--poisson", 0.3, "Poisson's ratio"),
        ("--density", 1000.0, "density [kg/m³]"),
    ):
        mesh.add_argument(
            flag, type=float, default=default, help=f"{what} the explicit step is quoted for (default {default:g})"
        )

    export = sub.add_parser(
        "export", help="export a recording (usd, glb, vtk, obj)", description="Export a recording for other tools."
    )
    export.add_argument("recording", type=Path, help="recording file (.h5)")
    export.add_argument(
        "--to", dest="fmt", required=True, choices=("usd", "glb", "vtk", "xdmf", "obj", "mp4", "gif"), help="format"
    )
    export.add_argument(
        "-o",
        "--output",
        type=Path,
        required=True,
        help="file to write (.usd[a|c], .glb, .pvd, .xdmf, .obj, .mp4, .gif)",
    )
    export.add_argument("--fps", type=float, help="video frame rate (default: the recording's)")
    export.add_argument("--size", type=int, nargs=2, metavar=("WIDTH", "HEIGHT"), default=(640, 480), help="video size")
    export.add_argument(
        "--surface",
        choices=("render", "simulation"),
        default="render",
        help="which surface to write: each body's render surface (default) or its simulation surface",
    )
    export.add_argument("--no-volumes", action="store_true", help="usd: leave out the TetMesh prims")

    view = sub.add_parser(
        "view", help="play a recording in the browser", description="Play a recording in real time in the browser."
    )
    view.add_argument("recording", type=Path, help="recording file (.h5)")
    view.add_argument("--host", default="127.0.0.1", help="address to serve on (0.0.0.0 for remote machines)")
    view.add_argument("--port", type=int, default=8080, help="port to serve on")
    view.add_argument("--speed", type=float, default=1.0, help="playback speed (1 = real time)")
    view.add_argument(
        "--follow", action="store_true", help="keep up with a run writing the recording: new frames shown as they come"
    )
    view.add_argument(
        "--surface", choices=("render", "simulation"), default="render", help="show render or simulation surfaces"
    )
    view.add_argument(
        "--pixel-ratio",
        type=float,
        help="render at this many pixels per screen pixel, in (0, 4] (0.5 keeps the frame rate of a "
        "software-rendered browser at 100k tets; default: the browser's, lowered by viser when slow)",
    )

    plot = sub.add_parser(
        "plot", help="plot the energy audit and step sizes", description="Plot a recording's energy audit and steps."
    )
    plot.add_argument("recording", type=Path, help="recording file (.h5)")
    plot.add_argument("-o", "--output", type=Path, required=True, help="PNG to write")

    from gelatina.sweeps import command as sweep_command

    sweep_command.add_parser(sub)

    bench = sub.add_parser("bench", help="measure performance", description="Measure performance (medians of runs).")
    bench.add_argument("--quick", action="store_true", help="fewer repeats and no 1M-tet size (for a smoke test)")
    bench.add_argument("--repeats", type=int, default=5, help="runs per figure (median reported)")
    bench.add_argument("--implicit", action="store_true", help="only the implicit methods' benchmarks")
    bench.add_argument(
        "--soak", type=int, metavar="STEPS", help="a long run (the benchmark torus), resident memory sampled per frame"
    )
    bench.add_argument("--soak-wall", type=float, metavar="SECONDS", help="a soak that runs this long (wall time)")
    bench.add_argument("--soak-engine", action="store_true", help="a soak of the engine alone (no recording written)")
    bench.add_argument(
        "--soak-scene", type=Path, metavar="SCENE", help="the scene file a soak runs (default: the torus)"
    )
    bench.add_argument(
        "--json", type=Path, metavar="FILE", help="also write the figures as a JSON record (machine, triad, commit)"
    )
    bench.add_argument(
        "--compare",
        type=Path,
        nargs=2,
        metavar=("OLD", "NEW"),
        help="compare two JSON records (ratios, with the machine's speed change taken out); runs nothing",
    )
    bench.add_argument(
        "--mass", action="store_true", help="only the consistent against the lumped mass (torus and a beam)"
    )
    bench.add_argument(
        "--contact", action="store_true", help="only the contact benchmarks (cube stack, bunny with self-contact)"
    )
    bench.add_argument(
        "--forces",
        action="store_true",
        help="only the force loop (SIMD lanes against the per-tet kernel) and the mass solve, by size",
    )
    bench.add_argument(
        "--collision",
        action="store_true",
        help="only what collision detection costs the explicit path (torus self-collision on and off, landings)",
    )
    return p


def _run(args: argparse.Namespace) -> int:
    from rich.console import Console

    from gelatina.progress import RunProgress
    from gelatina.scene import Scene

    console = Console(stderr=True, soft_wrap=True)
    if (args.scene is None) == (args.from_recording is None):
        raise GelatinaError("gelatina run takes a scene file or --from RECORDING (one of them)")
    if args.from_recording is not None:
        from gelatina.recording import load

        scene = load(args.from_recording).scene()
        default_output = args.from_recording.with_suffix(".rerun.h5")
        args._source = f"--from {args.from_recording}"
    else:
        scene = Scene.from_toml(args.scene)
        default_output = args.scene.with_suffix(".h5")
        args._source = str(args.scene)
    settings = scene.settings.replace(
        duration=args.duration,
        fps=args.fps,
        integrator=args.integrator,
        rtol=args.rtol,
        atol=args.atol,
        fixed_step=args.fixed_step,
        newton_tolerance=args.newton_tolerance,
        newton_max_iterations=args.newton_max_iterations,
        linear_solver=args.linear_solver,
        static=args.static,
        overwrite=args.overwrite,
    )
    if isinstance(args.resume, Path) and args.output is not None and args.output != args.resume:
        raise GelatinaError(f"--resume {args.resume} and -o {args.output} differ: a resumed run goes on in its file")
    output = (
        args.resume
        if isinstance(args.resume, Path)
        else args.output or (Path(settings.output) if settings.output else default_output)
    )
    args._output = output
    settings = settings.replace(output=str(output))
    model = scene.build()
    settings = settings.resolved(model)
    console.print(
        f"[bold]{args._source}[/]: {len(scene.bodies)} bodies, {model.vertex_count} vertices, {model.tet_count} tets, "
        f"{len(model.pinned_vertices)} pinned"
        + (f", {len(model.prescribed_vertices)} prescribed" if model.prescribed_vertices else "")
        + (f", {len(model.constraint_names)} constraints" if model.constraint_names else "")
        + (
            "; static equilibrium"
            if settings.static
            else f"; {settings.integrator} "
            + (f"dt={settings.step:g} s" if settings.step is not None else f"rtol={settings.rtol:g}")
            + f" for {settings.duration:g} s at {settings.fps:g} fps"
        )
    )
    resume = output if args.resume else None
    if settings.static:
        rec = scene.simulate(settings=settings, model=model, resume=resume)
        st = rec.stats
        console.print(
            f"[green]done[/]: equilibrium in {st['newton_iterations']} Newton iterations over {st['load_steps']} load "
            f"step(s), residual force {st['residual']:.3g} N (largest load on a vertex {st['load_scale']:.3g} N), "
            f"wall time {st['wall_time']:.3f} s"
        )
        _tell_where(console, output)
        return 0
    if resume is not None and output.exists():
        from gelatina.recording import STATUS_COMPLETE, recording_status

        if recording_status(output) == STATUS_COMPLETE:
            console.print(f"{output} is complete: nothing to resume")
            _tell_where(console, output)
            return 0
        console.print(f"resuming {output}")
    with RunProgress(console, float(settings.duration), enabled=not args.quiet) as progress:
        rec = scene.simulate(settings=settings, progress=progress, model=model, resume=resume)
    st = rec.stats
    if "resumed_after_frame" in st:
        console.print(f"resumed after frame {st['resumed_after_frame']} of {output}")
    work = (
        f"{st['newton_iterations']} Newton iterations ({st['linear_solver']}, {st['factorizations']} factorizations)"
        if st.get("newton_iterations")
        else f"{st['rhs_evaluations']} force evaluations"
    )
    console.print(
        f"[green]done[/]: {rec.frame_count} frames, {st['steps']} steps ({st['rejected']} rejected), "
        f"{work}, wall time {st['wall_time']:.3f} s, "
        f"energy audit drift {st['audit_drift']:.3g} J ({st['audit_relative_drift']:.2e} of the energy exchanged)"
        + (f", largest constraint drift {st['max_constraint_drift']:.2e} m" if rec.constraint_names else "")
        + (
            f"; numerical damping took {rec.energy.numerical_dissipated[-1]:.3g} J"
            if rec.frame_count and rec.energy.numerical_dissipated[-1] != 0
            else ""
        )
    )
    _tell_where(console, output)
    return 0


def _tell_where(console: Any, output: Path) -> None:
    console.print(f"recording: {output}")
    console.print(f"inspect it with: gelatina info {output}")
    console.print(
        f"watch it with: gelatina view {output}   (or export it: gelatina export {output} --to usd -o out.usda)"
    )


def _info(args: argparse.Namespace) -> int:
    import h5py
    from rich.console import Console
    from rich.table import Table

    from gelatina.recording import load, resume_frame

    if args.recording.is_file() and not h5py.is_hdf5(args.recording) and _is_mesh_path(args.recording):
        return _mesh_info(args.recording)
    rec = load(args.recording)
    console = Console()
    t = Table(title=str(args.recording), show_header=False)
    a = rec.attrs
    t.add_row("gelatina", f"{a.get('gelatina_version')} (format {a.get('format_version')})")
    if rec.complete:
        t.add_row("state", "complete")
    else:
        how = "stopped by a signal" if rec.status == "interrupted" else "killed, failed or still running"
        after = resume_frame(args.recording)
        # A file still being written may have checkpointed frames written after it was read.
        at = f" (t = {rec.times[after]:g} s)" if after is not None and after < rec.frame_count else ""
        goes_on = (
            f"; resumable after frame {after}{at}: gelatina run SCENE --resume {args.recording}"
            if after is not None
            else "; no checkpoint: --resume starts it again"
        )
        t.add_row("state", f"incomplete ({how}){goes_on}")
    t.add_row(
        "mesh",
        f"{rec.rest_positions.shape[0]} vertices, {rec.tets.shape[0]} tets, {rec.surface_faces.shape[0]} surface faces",
    )
    t.add_row("bodies", ", ".join(f"{b.name} ({b.vertex_count} vertices, {b.tet_count} tets)" for b in rec.bodies))
    r = rec.render
    if r.embedded.any():
        own = [
            f"{b.name} ({int(r.body_vertex_count[i])} vertices, {int(r.body_face_count[i])} faces)"
            for i, b in enumerate(rec.bodies)
            if r.embedded[i]
        ]
        t.add_row("render surfaces", ", ".join(own))
    counts = np.bincount(rec.tet_material, minlength=len(rec.material_names))
    t.add_row("materials", ", ".join(f"{n} ({c} tets)" for n, c in zip(rec.material_names, counts, strict=True)))
    t.add_row("pinned", f"{rec.pinned.shape[0]} vertices")
    prescribed = rec.reaction_vertices.shape[0] - rec.pinned.shape[0]
    if prescribed:
        t.add_row("prescribed", f"{prescribed} vertices")
    if rec.constraint_names:
        names = ", ".join(rec.constraint_names[:6]) + (" …" if len(rec.constraint_names) > 6 else "")
        drift = f"; largest drift {rec.constraint_drift.max():.2e} m" if rec.constraint_drift.size else ""
        t.add_row("constraints", f"{len(rec.constraint_names)} ({names}){drift}")
    if rec.frame_count:
        t.add_row("frames", f"{rec.frame_count} at {rec.fps:g} fps, t = {rec.times[0]:g} … {rec.times[-1]:g} s")
    else:
        t.add_row("frames", "none")
    t.add_row("integrator", f"{a.get('integrator')} rtol={a.get('rtol')} atol={a.get('atol')}, {a.get('mass')} mass")
    if rec.stats:
        s = rec.stats
        if s.get("static"):
            t.add_row(
                "static equilibrium",
                f"residual force {s['residual']:.3g} N (largest load {s['load_scale']:.3g} N), "
                f"{s['newton_iterations']} Newton iterations, {s['load_steps']} load step(s)",
            )
        else:
            t.add_row(
                "steps", f"{s['steps']} accepted, {s['rejected']} rejected, {s['rhs_evaluations']} force evaluations"
            )
            if s.get("newton_iterations"):
                t.add_row(
                    "newton",
                    f"{s['newton_iterations']} iterations ({s.get('linear_solver')}), "
                    f"{s['line_search_cuts']} line-search cuts",
                )
        t.add_row("wall time", f"{s['wall_time']:.3f} s")
    if rec.frame_count:
        e = rec.energy
        t.add_row(
            "energy (last frame)",
            f"kinetic {e.kinetic[-1]:.4g} J, elastic {e.elastic[-1]:.4g} J, gravitational {e.gravitational[-1]:.4g} J, "
            f"dissipated {e.dissipated[-1]:.4g} J",
        )
        works = [
            (label, series[-1])
            for label, series in (
                ("taken by drag", e.drag_dissipated),
                ("work of external forces", e.external_work),
                ("work of prescribed motion", e.prescribed_work),
                ("work of constraint forces", e.constraint_work),
                ("taken by contacts", e.contact_dissipated),
                ("stored in contact barriers", e.barrier_energy),
                ("taken by numerical damping", e.numerical_dissipated),
            )
            if np.any(series != 0)
        ]
        if works:
            t.add_row("work and losses", ", ".join(f"{label} {value:.4g} J" for label, value in works))
        t.add_row("audit drift", f"{abs(e.drift).max():.3g} J ({e.relative_drift:.2e} of {e.scale:.4g} J exchanged)")
    console.print(t)
    return 0


def _mesh(args: argparse.Namespace) -> int:
    import meshio

    from gelatina.material import Material
    from gelatina.mesh import SurfaceWarning, load, quality
    from gelatina.mesh.reading import read_surface
    from gelatina.mesh.tet_mesh import TET_CELL_TYPES

    material = Material(young=args.young, poisson=args.poisson, density=args.density)
    is_tet_mesh = args.input.suffix.lower() in (".usd", ".usda", ".usdc", ".usdz") or _has_tets(args.input)
    if is_tet_mesh:
        mesh = load(args.input)
    else:
        options = {"edge_length": args.edge_length, "max_volume": args.max_volume, "epsilon": args.epsilon}
        options = {k: v for k, v in options.items() if v is not None}
        surface = read_surface(args.input)
        print(
            f"{args.input}: {len(surface.vertices)} vertices, {len(surface.faces)} triangles; "
            f"tetrahedralizing with {args.backend} …",
            flush=True,
        )
        with warnings.catch_warnings():
            # The report printed below says the same.
            warnings.simplefilter("ignore", SurfaceWarning)
            mesh = load(args.input, tetrahedralize={**options, "backend": args.backend})
        if mesh.surface_report is not None:
            print(mesh.surface_report)
    if args.output is not None:
        if args.output.suffix.lower() in ("", ".h5"):
            raise GelatinaError(f"{args.output}: give a mesh file name meshio writes (.msh, .vtu, .vtk, .mesh)")
        args.output.parent.mkdir(parents=True, exist_ok=True)
        meshio.write(args.output, meshio.Mesh(mesh.vertices, [(TET_CELL_TYPES[0], mesh.tets)]))
        print(f"wrote {args.output}: {mesh.tet_count} tets, {mesh.vertex_count} vertices")
    if args.report or args.output is None:
        print(quality(mesh, material))
    return 0


def _has_tets(path: Path) -> bool:
    """Whether a mesh file holds tetrahedra (read once more by the caller; meshes are small)."""
    from gelatina.mesh.reading import read_mesh_file
    from gelatina.mesh.tet_mesh import TET_CELL_TYPES

    return any(c.type in TET_CELL_TYPES for c in read_mesh_file(path).cells)


def _is_mesh_path(path: Path) -> bool:
    """Whether the file name ends like a mesh format meshio or USD reads."""
    import meshio

    name = path.name.lower()
    return name.endswith((".usd", ".usda", ".usdc", ".usdz")) or any(
        name.endswith(ext) for ext in meshio.extension_to_filetypes
    )


def _mesh_info(path: Path) -> int:
    """`gelatina info` on a mesh file: a tet mesh's quality, or a surface's check."""
    from gelatina.mesh import load, quality, repair_surface
    from gelatina.mesh.reading import read_surface

    if path.suffix.lower() in (".usd", ".usda", ".usdc", ".usdz") or _has_tets(path):
        mesh = load(path)
        print(f"{path}: tet mesh")
        print(quality(mesh))
        tags = ", ".join(f"{k} ({len(np.unique(v))} values)" for k, v in mesh.cell_data.items())
        if tags:
            print(f"cell tags: {tags}")
        return 0
    surface = read_surface(path)
    _, report = repair_surface(surface.vertices, surface.faces)
    print(f"{path}: triangle surface (no tets)")
    print(report)
    print(f"tetrahedralize it with: gelatina mesh {path} -o {path.with_suffix('.msh').name} --report")
    return 0


def _export(args: argparse.Namespace) -> int:
    from gelatina.export import export
    from gelatina.recording import load

    rec = load(args.recording)
    options: dict[str, Any] = {"fps": args.fps, "size": tuple(args.size)} if args.fmt in ("mp4", "gif") else {}
    options["surface"] = args.surface
    if args.fmt == "usd":
        options["volumes"] = not args.no_volumes
    files = export(rec, args.fmt, args.output, **options)
    more = f" and {len(files) - 1} more files beside it" if len(files) > 1 else ""
    print(f"wrote {files[0]}{more} ({rec.frame_count} frames at {rec.fps:g} fps)")
    return 0


def _view(args: argparse.Namespace) -> int:
    import time

    from gelatina.recording import load
    from gelatina.viewer.server import serve

    ratio = args.pixel_ratio
    if ratio is not None and not 0 < ratio <= MAX_PIXEL_RATIO:
        raise GelatinaError(f"--pixel-ratio {ratio:g} is invalid: use a number in (0, {MAX_PIXEL_RATIO:g}]")
    rec = _wait_for_first_frame(args.recording) if args.follow else load(args.recording)
    server, _, stop = serve(
        rec,
        host=args.host,
        port=args.port,
        speed=args.speed,
        surface=args.surface,
        follow=args.recording if args.follow else None,
    )
    shown = "localhost" if args.host in ("0.0.0.0", "127.0.0.1") else args.host
    # viser's page reads a fixed device-pixel ratio from its address.
    query = f"/?fixedDpr={ratio:g}" if ratio is not None else ""
    print(f"gelatina view: open http://{shown}:{args.port}{query} in a browser (Ctrl-C to stop)", flush=True)
    if ratio is None:
        print(
            f"  in a browser without a GPU (software WebGL), http://{shown}:{args.port}/?fixedDpr="
            f"{SOFTWARE_PIXEL_RATIO:g} draws {SOFTWARE_PIXEL_RATIO:g}× the pixels per side and keeps a large "
            "mesh at the recording's frame rate",
            flush=True,
        )
    try:
        while True:
            time.sleep(1.0)
    finally:
        stop.set()
        server.stop()


#: How long `gelatina view --follow` waits for a run to write its first frame [s].
FOLLOW_START_SECONDS = 60.0


def _wait_for_first_frame(path: Path) -> Any:
    """The recording at `path` once it holds a frame (a run may be starting it)."""
    import time

    from gelatina.recording import load, written_frames

    deadline = time.monotonic() + FOLLOW_START_SECONDS
    while written_frames(path)[0] < 1:
        if time.monotonic() > deadline:
            raise GelatinaError(f"{path}: no frame written within {FOLLOW_START_SECONDS:g} s; is a run writing it?")
        time.sleep(0.2)
    return load(path)


def _plot(args: argparse.Namespace) -> int:
    from gelatina.plot import plot_recording
    from gelatina.recording import load

    print(f"wrote {plot_recording(load(args.recording), args.output)}")
    return 0


def _bench(args: argparse.Namespace) -> int:
    from gelatina.bench import run_benchmarks

    if args.compare:
        from rich.console import Console

        from gelatina.bench_record import REGRESSION_RATIO, compare

        old, new = args.compare
        worse = compare(old, new, Console(width=200))
        if worse:
            print(f"{len(worse)} figures worse by more than ×{REGRESSION_RATIO:g}: {', '.join(worse)}")
            return 1
        return 0
    if args.soak or args.soak_wall:
        from rich.console import Console

        from gelatina.bench_soak import soak

        soak(
            args.soak, Console(width=200), wall=args.soak_wall, scene_path=args.soak_scene, engine_only=args.soak_engine
        )
        return 0
    if args.mass:
        from rich.console import Console

        from gelatina.bench_mass import mass_benchmarks

        mass_benchmarks(quick=args.quick, repeats=2 if args.quick else args.repeats, console=Console(width=200))
        return 0
    if args.forces:
        from rich.console import Console

        from gelatina.bench import force_kernel_benchmarks

        force_kernel_benchmarks(quick=args.quick, repeats=2 if args.quick else args.repeats, console=Console(width=200))
        return 0
    if args.collision:
        from rich.console import Console

        from gelatina.bench_collision import collision_benchmarks

        collision_benchmarks(quick=args.quick, repeats=1 if args.quick else args.repeats, console=Console(width=200))
        return 0
    if args.contact:
        from rich.console import Console

        from gelatina.bench_contact import contact_benchmarks

        contact_benchmarks(quick=args.quick, console=Console(width=200))
        return 0
    results = run_benchmarks(quick=args.quick, repeats=args.repeats, only_implicit=args.implicit)
    if args.json:
        from gelatina.bench_record import write

        doc = write(args.json, results, quick=args.quick, repeats=2 if args.quick else args.repeats)
        print(f"wrote {args.json}: {len(doc['figures'])} figures")
    return 0


def _show_warning(message: Warning | str, category: type[Warning], *_: Any, **__: Any) -> None:
    print(f"gelatina: warning: {message}", file=sys.stderr)


def _sweep(args: argparse.Namespace) -> int:
    from gelatina.sweeps import command

    return command.run(args)


def main(argv: list[str] | None = None) -> int:
    """Entry point of the ``gelatina`` command; returns the exit code."""
    args = _parser().parse_args(argv)
    # Warnings are one line on standard error, like errors (no source line of the package).
    warnings.showwarning = _show_warning
    handlers = {
        "run": _run,
        "info": _info,
        "mesh": _mesh,
        "view": _view,
        "export": _export,
        "plot": _plot,
        "bench": _bench,
        "sweep": _sweep,
    }
    try:
        return handlers[args.command](args)
    except GelatinaError as e:
        print(f"gelatina: error: {e}", file=sys.stderr)
        return EXIT_USER_ERROR
    except OSError as e:
        print(f"gelatina: error: {e.strerror or e}: {e.filename or ''}".rstrip(": "), file=sys.stderr)
        return EXIT_USER_ERROR
    except RunInterrupted as e:
        print(
            f"gelatina: interrupted by {e.signal_name}: the run stopped after {e.frames} frames (t = {e.time:g} s)",
            file=sys.stderr,
        )
        if args.command == "run" and e.output:
            print(
                f"{e.output} holds them, marked interrupted; "
                f"go on with: gelatina run {args._source} --resume {e.output}",
                file=sys.stderr,
            )
        return EXIT_INTERRUPTED
    except KeyboardInterrupt:
        if args.command == "run":
            print("gelatina: interrupted; the frames written so far are kept", file=sys.stderr)
            if getattr(args, "_output", None) is not None:
                print(f"go on with: gelatina run {args._source} --resume {args._output}", file=sys.stderr)
        return EXIT_INTERRUPTED


if __name__ == "__main__":
    sys.exit(main())
