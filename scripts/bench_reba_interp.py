"""Benchmark: the smooth REBA's hand-written multilinear table lookup (``ergorl.risk.reba._interp``)
against scipy's ``RegularGridInterpolator`` (with the clipping the REBA needs), side by side in
one run, same inputs.

Usage: ``python scripts/bench_reba_interp.py [--points 64] [--repeats 2000]``. Prints the largest
difference and the time per call of each. Measured on the 2-core machine over four runs: scipy
0.85-1.47x the hand-written time (a shared machine; 1.16-1.28x in the last, quiet run), equal to
4e-15. Not faster, so the hand-written lookup stays (with scipy in its place, the property test
"smooth equals discrete away from band edges" also failed once; not examined further).
Since the lookup takes all corners at once (same arithmetic, same bits), one run under load ~2
gave scipy 1.6-2.5x its time (it was 1.2-1.3x in the same run for the corner-by-corner loop).
"""

from __future__ import annotations

import argparse
import time

import numpy as np
from scipy.interpolate import RegularGridInterpolator

from ergorl.risk import reba


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--points", type=int, default=64, help="postures per call (a window of frames x arms)")
    parser.add_argument("--repeats", type=int, default=2000)
    args = parser.parse_args()
    rng = np.random.default_rng(0)
    for name in ("A", "B", "C"):
        table = getattr(reba, f"TABLE_{name}").astype(float)
        coords = [rng.uniform(0.5, n + 0.5, args.points) for n in table.shape]
        scipy_lookup = RegularGridInterpolator([np.arange(1, n + 1, dtype=float) for n in table.shape], table)

        def scipy_call(table=table, coords=coords, scipy_lookup=scipy_lookup):
            clipped = np.stack([np.clip(c, 1, n) for c, n in zip(coords, table.shape)], axis=-1)
            return scipy_lookup(clipped)

        calls = {"hand-written": lambda: reba._interp(table, *coords), "scipy": scipy_call}
        times = {}
        for label, call in calls.items():
            start = time.perf_counter()
            for _ in range(args.repeats):
                call()
            times[label] = (time.perf_counter() - start) / args.repeats
        diff = float(np.abs(calls["hand-written"]() - calls["scipy"]()).max())
        print(f"TABLE_{name} {table.shape}: hand-written {1e6 * times['hand-written']:.1f} us, scipy "
              f"{1e6 * times['scipy']:.1f} us, ratio scipy/hand-written {times['scipy'] / times['hand-written']:.2f}, "
              f"max diff {diff:.1e}")


if __name__ == "__main__":
    main()
