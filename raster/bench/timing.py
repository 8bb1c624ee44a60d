"""Timing shared by the benchmarks: warm-up, runs interleaved with the OpenGL peer, medians
and ratios."""

from __future__ import annotations

import time

import numpy as np

#: Warm-up before timing, the same for every side: at least this many runs and this long.
WARM_UP_RUNS, WARM_UP_SECONDS = 3, 0.3


def warm_up(fn):
    """Run ``fn`` at least ``WARM_UP_RUNS`` times and for ``WARM_UP_SECONDS`` (caches, allocator, clocks)."""
    start, runs = time.perf_counter(), 0
    while runs < WARM_UP_RUNS or time.perf_counter() - start < WARM_UP_SECONDS:
        result = fn()
        runs += 1
    return result


def time_call(fn, repeats):
    """Warm ``fn`` up, then run it ``repeats`` times: (median seconds, times, last result)."""
    median, times, result, _ = interleaved(fn, None, None, repeats)
    return median, times, result


def interleaved(fn, peer, draw, repeats):
    """Warm up ``fn`` and the peer's ``draw``, then time them in turn ``repeats`` times.

    ``peer`` is a :class:`raster.bench.gl.GLPeer` or None (``fn`` alone). Returns the
    median seconds of ``fn``, its times, its last result and the peer's times ([] without one).
    """
    if peer is not None:
        peer.warm(draw)
    result = warm_up(fn)
    times, gl_times = [], []
    for _ in range(repeats):
        start = time.perf_counter()
        result = fn()
        times.append(time.perf_counter() - start)
        if peer is not None:
            gl_times.append(peer.time(draw))
    return float(np.median(times)), times, result, gl_times


def in_rounds(fns, repeats) -> list[list[float]]:
    """Warm every function of ``fns`` up, then time them one after another in ``repeats`` rounds:
    the seconds of each function's runs."""
    for fn in fns:
        warm_up(fn)
    times = [[] for _ in fns]
    for _ in range(repeats):
        for fn, runs in zip(fns, times):
            start = time.perf_counter()
            fn()
            runs.append(time.perf_counter() - start)
    return times


def ratios(times, gl_times) -> dict:
    """The peer's median and times, the ratio of the medians and the paired ratio (the median of
    the ratios of runs timed one after the other, steadier on a busy machine)."""
    gl_median = float(np.median(gl_times))
    return {"gl_median_s": gl_median, "gl_times_s": list(gl_times), "ratio": float(np.median(times)) / gl_median,
            "paired_ratio": float(np.median(np.divide(times, gl_times)))}
