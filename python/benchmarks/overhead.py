"""What calling from Python adds to the library's own time, for the 20-parameter exact
sensitivities of each scenario on the paper's grid (0 … 4 s at 100 Hz).

    python python/benchmarks/overhead.py [REPETITIONS]

For each scenario, alternating one against the other in the same process: the median wall
time of `Model.sensitivities` as Python sees it (its arrays `x`, `y`, `sx`, `sy` included), and
the median time of the library's own call for the same sensitivities from Rust
(`neolung::lung::identify::sensitivities`, what `cargo bench --bench simulate --
sensitivities_20_params` times, its result dropped included); and the first relative to the
second.
"""

import platform
import statistics
import sys
import time

import numpy as np

import neolung

SCENARIOS = ["high-none", "high-grunt", "high-cpap", "low-none", "low-grunt", "low-cpap"]


def main(reps: int) -> None:
    t = np.arange(0, 401) * 0.01
    print(f"neolung {neolung.__version__}, Python {platform.python_version()}, {reps} repetitions")
    print(f"{'scenario':<11} {'Python (ms)':>12} {'library (ms)':>13} {'overhead':>9}")
    worst = 0.0
    for name in SCENARIOS:
        m = neolung.Model(name)
        m.sensitivities(t)  # warm up
        neolung._neolung._library_seconds(name, 3)
        outer, inner = [], []
        for _ in range(reps):
            start = time.perf_counter()
            s = m.sensitivities(t)
            _ = (s.x, s.y, s.sx, s.sy)
            del s
            outer.append(time.perf_counter() - start)
            inner.extend(neolung._neolung._library_seconds(name, 1))
        po, pi = statistics.median(outer), statistics.median(inner)
        worst = max(worst, po / pi - 1)
        print(f"{name:<11} {po * 1e3:>12.3f} {pi * 1e3:>13.3f} {100 * (po / pi - 1):>8.1f}%")
    print(f"largest overhead: {100 * worst:.1f} %")


if __name__ == "__main__":
    main(int(sys.argv[1]) if len(sys.argv) > 1 else 200)
