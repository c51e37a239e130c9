"""The benchmark torus timed by whichever gelatina is imported, for before/after comparisons of
two builds in alternated processes (``PYTHONPATH=OLD/python python scripts/torus_ab.py``, then
without): median and least wall time of N runs, steps, collision code, and a checksum of the
positions (equal checksums: the same bits).

    python scripts/torus_ab.py off 7          # self-collision off, whole 1.8 s, rtol 1e-3
    python scripts/torus_ab.py on 5 --duration 0.85
"""

import argparse
import statistics

import numpy as np

import gelatina
from gelatina.bench import benchmark_torus_scene, timed_run


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("collision", choices=["on", "off"], help="self-collision of the torus")
    parser.add_argument("runs", type=int, help="runs timed (median and least reported)")
    parser.add_argument("--duration", type=float, default=1.8, help="simulated seconds (default 1.8)")
    parser.add_argument("--rtol", type=float, default=1e-3, help="rkf45's rtol (default 1e-3)")
    args = parser.parse_args()
    scene = benchmark_torus_scene()
    if args.collision == "off":
        scene.disable_collision("torus")
    model = scene.build()
    walls = []
    for _ in range(args.runs):
        wall, rec = timed_run(scene, model, args.duration, "rkf45", args.rtol)
        walls.append(wall)
    checksum = float(np.abs(np.asarray(rec.positions)).sum())
    print(
        f"{gelatina.__file__}: collision {args.collision}, median {statistics.median(walls) * 1e3:.1f} ms "
        f"(least {min(walls) * 1e3:.1f}), steps {rec.stats['steps']}, collision code "
        f"{rec.stats['collision_seconds'] * 1e3:.1f} ms, checksum {checksum:.17g}"
    )


if __name__ == "__main__":
    main()
