"""Accuracy and wall time of the explicit pairs (and TR-BDF2) on the benchmark torus (whole 1.8 s) against an
rkf45 run at rtol 1e-8: relative RMS error of the positions over all frames (and the largest
frame's), with self-collision off and on.

    python scripts/torus_methods.py
"""

import numpy as np

from gelatina.bench import benchmark_torus_scene, timed_run

#: (method, rtol) pairs compared with the reference.
RUNS = [("rkf45", 1e-3), ("dopri5", 1e-3), ("dopri5", 1e-4), ("dopri5", 1e-6), ("rkf45", 1e-6), ("tr-bdf2", 1e-3)]
#: rtol of the reference run.
REFERENCE_RTOL = 1e-8


def main() -> None:
    for collision in (False, True):
        scene = benchmark_torus_scene()
        if not collision:
            scene.disable_collision("torus")
        model = scene.build()
        reference = np.asarray(timed_run(scene, model, 1.8, "rkf45", REFERENCE_RTOL)[1].positions)
        # The size of the motion: RMS distance of the vertices from their frame's centroid.
        scale = np.sqrt(np.mean((reference - reference.mean(axis=1, keepdims=True)) ** 2))
        for method, rtol in RUNS:
            wall, rec = timed_run(scene, model, 1.8, method, rtol)
            per_frame = np.sqrt(np.mean((np.asarray(rec.positions) - reference) ** 2, axis=(1, 2))) / scale
            print(
                f"self-collision {'on ' if collision else 'off'} {method} rtol {rtol:g}: {wall * 1e3:.1f} ms, "
                f"{rec.stats['steps']} steps, relative RMS error {np.sqrt(np.mean(per_frame**2)):.2e} "
                f"(largest frame {per_frame.max():.2e}, frame {per_frame.argmax()})",
                flush=True,
            )


if __name__ == "__main__":
    main()
