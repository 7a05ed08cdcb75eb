"""The interpreter lock is released during solves: two fits in two threads finish in clearly
less than twice one fit (on two cores or more)."""

import os
import threading
import time

import numpy as np
import pytest

import neolung


STARTS = [{"gamma": 0.7 + 0.05 * i, "k": 0.05 + 0.005 * i} for i in range(6)]


def one_fit(data):
    """Eighteen fits from six starts, one after the other (a few tenths of a second)."""
    m = neolung.Model("low-cpap")
    fits = [m.fit(data, params="gamma,k,Rum,Rumult,Amus,dw", start=s) for s in STARTS * 3]
    return fits[-1]


@pytest.mark.skipif((os.cpu_count() or 1) < 2, reason="needs two cores")
def test_two_fits_in_two_threads_run_in_parallel():
    sim = neolung.Model("low-cpap", set={"gamma": 0.95}).simulate(np.arange(200, 400) * 0.01)
    data = {"t": sim.t, "flow": sim.y[:, 0], "ppl": sim.y[:, 1]}
    one_fit(data)  # warm up
    start = time.perf_counter()
    expect = one_fit(data)
    single = time.perf_counter() - start
    results = [None, None]

    def work(i):
        results[i] = one_fit(data)

    threads = [threading.Thread(target=work, args=(i,)) for i in range(2)]
    start = time.perf_counter()
    for th in threads:
        th.start()
    for th in threads:
        th.join()
    both = time.perf_counter() - start
    assert all(r.estimate == expect.estimate for r in results)
    assert both < 1.6 * single, f"two fits took {both:.3f} s, one {single:.3f} s"
