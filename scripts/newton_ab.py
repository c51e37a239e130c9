"""An implicit example scene timed by whichever gelatina is imported, for before/after
comparisons of two builds in alternated processes (``PYTHONPATH=OLD/python python
scripts/newton_ab.py pebble 3``, then without): per run the wall time, steps, Newton
iterations and factorizations, and the seconds Newton spent assembling, factorizing, solving
and in line searches (the recording's ``newton_seconds``); then the medians.

    python scripts/newton_ab.py pebble 3
"""

import argparse
import json
import pathlib
import statistics
import tempfile
import time

import gelatina

EXAMPLES = pathlib.Path(__file__).resolve().parent.parent / "examples"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("example", help="an example scene's name (examples/NAME.toml)")
    parser.add_argument("runs", type=int, help="runs timed (medians reported)")
    args = parser.parse_args()
    scene = gelatina.Scene.from_toml(EXAMPLES / f"{args.example}.toml")
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for _ in range(args.runs):
            start = time.perf_counter()
            rec = scene.simulate(progress=False, output=pathlib.Path(tmp) / "run.h5", overwrite=True)
            wall = time.perf_counter() - start
            stats = rec.stats
            seconds = json.loads(stats["newton_seconds"])
            rows.append({"wall": wall, **seconds})
            print(
                f"wall {wall:.2f} s, steps {stats['steps']}, Newton iterations {stats['newton_iterations']}, "
                f"factorizations {stats['factorizations']}; " + ", ".join(f"{k} {v:.2f} s" for k, v in seconds.items())
            )
    medians = {k: statistics.median(r[k] for r in rows) for k in rows[0]}
    print(f"{gelatina.__file__}: medians of {args.runs}: " + ", ".join(f"{k} {v:.2f} s" for k, v in medians.items()))


if __name__ == "__main__":
    main()
