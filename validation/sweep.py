"""The chart's measurements as independent tasks, run where the work fits.

A task is one measurement: a scene's truth for one seed (:class:`Truth`), a scene's raster
configurations timed together (:class:`Raster`) or Mitsuba at one sample count timed
(:class:`Ladder`). Each carries its scene (pickled) and returns the images with their times,
so that any worker can run any task: :func:`run_local` in a pool of processes on this
machine, :func:`run_dask` on an existing Dask cluster (``dask.distributed``, the
``dask`` extra) whose workers have this package installed; truths are cached in each
worker's :class:`validation.ReferenceCache`.

Times are the least CPU seconds (``time.process_time``) and, apart, the least wall
seconds of the timed runs after a warm-up run (a scene's raster configurations in
rounds); on a shared machine the CPU time of a single-threaded render is the steadier one.
Mitsuba runs on one thread in these tasks (``drjit.set_thread_count(1)``), as the raster
does. Peak memory (``tracemalloc``,
NumPy's buffers) is taken over the warm-up run of a raster configuration; Dr.Jit's
memory is not traced, so Mitsuba's is None.
"""

from __future__ import annotations

import math
import os
import sys
import time
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import dataclass
from multiprocessing import get_context

import numpy as np

from raster import Scene
from raster.plan import Config

#: A configuration is timed at least REPEATS times after its warm-up, and more, up to
#: MAX_REPEATS, until the timed runs add up to TIMED_SECONDS (frames of a few milliseconds
#: vary most); once when the warm-up took longer than LONG_SECONDS.
REPEATS, MAX_REPEATS, TIMED_SECONDS = 3, 15, 0.1
LONG_SECONDS = 0.5


@dataclass(frozen=True)
class Truth:
    """The converged truth of ``scene`` for one ``seed`` (:func:`validation.truth.truth`), a
    :class:`validation.Reference`."""

    name: str
    scene: Scene
    k: int
    m: int
    seed: int

    def __call__(self, cache_directory=None):
        from .cache import ReferenceCache
        from .truth import truth

        _one_thread()
        return truth(self.scene, ReferenceCache(cache_directory), self.k, self.m, self.seed)


@dataclass(frozen=True)
class Raster:
    """Every configuration of ``configs`` rendered on ``scene``: per configuration its image
    (float32), times and peak memory. The configurations are timed in rounds, each round
    rendering every one of them still due once, so that a change of load on a shared
    machine falls on all of a scene's configurations alike: their times are compared
    with each other (the chart's front)."""

    name: str
    scene: Scene
    configs: tuple[Config, ...]
    repeats: int = REPEATS

    def __call__(self, cache_directory=None):
        images, peaks, runs = [], [], []
        for config in self.configs:
            image, peak, first = _traced(lambda: config.render(self.scene))
            images.append(image.rgb)
            peaks.append(peak)
            runs.append(1 if first >= LONG_SECONDS else
                        min(max(self.repeats, math.ceil(TIMED_SECONDS / first)), MAX_REPEATS))
        cpu, wall = [np.inf] * len(runs), [np.inf] * len(runs)
        for round_ in range(max(runs, default=0)):
            for k, config in enumerate(self.configs):
                if round_ < runs[k]:
                    c0, w0 = time.process_time(), time.perf_counter()
                    config.render(self.scene)
                    cpu[k], wall[k] = min(cpu[k], time.process_time() - c0), min(wall[k], time.perf_counter() - w0)
        return [{"rgb": images[k], "seconds": cpu[k], "wall_s": wall[k], "peak_mib": peaks[k] / 2 ** 20,
                 "repeats": runs[k]} for k in range(len(runs))]


@dataclass(frozen=True)
class Ladder:
    """Mitsuba on ``scene`` at ``spp`` samples per pixel (:func:`validation.truth.mitsuba_sampled`)."""

    name: str
    scene: Scene
    spp: int
    seed: int = 0
    repeats: int = 1

    def __call__(self, cache_directory=None):
        from .truth import mitsuba_sampled

        _one_thread()
        rgb, cpu, wall = mitsuba_sampled(self.scene, self.spp, self.seed, self.repeats)
        return {"rgb": rgb, "seconds": cpu, "wall_s": wall, "peak_mib": None, "repeats": self.repeats}


def _one_thread():
    from .variant import mitsuba

    mitsuba()
    import drjit as dr

    dr.set_thread_count(1)


def _traced(fn):
    """(result, peak traced bytes, seconds) of one call of ``fn``."""
    from raster.bench.frame import peak_memory

    out = {}

    def run():
        start = time.perf_counter()
        out["result"] = fn()
        out["seconds"] = time.perf_counter() - start

    peak = peak_memory(run)
    return out["result"], peak, out["seconds"]


def run_task(task, cache_directory=None):
    """Run one task (in a worker), with warnings about the scene silenced (the chart
    renders configurations that warn on purpose: opaque methods on transparent scenes,
    maps with transparent occluders)."""
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return task(cache_directory)


class Progress:
    """A progress bar on stderr: ``chart: done/total [####    ] elapsed``."""

    def __init__(self, total, enabled=True, stream=None):
        self.total, self.done, self.enabled = total, 0, enabled
        self.stream = stream or sys.stderr
        self.start = time.perf_counter()

    def step(self):
        self.done += 1
        if self.enabled:
            width = 30
            filled = int(width * self.done / max(self.total, 1))
            self.stream.write(f"\rchart: {self.done}/{self.total} [{'#' * filled}{' ' * (width - filled)}] "
                              f"{time.perf_counter() - self.start:.0f} s")
            if self.done == self.total:
                self.stream.write("\n")
            self.stream.flush()


def run_local(tasks, workers=None, cache_directory=None, progress=True) -> list:
    """Run ``tasks`` in a pool of ``workers`` processes (default: the processors this
    process may use); results in task order."""
    workers = workers or len(os.sched_getaffinity(0))
    bar = Progress(len(tasks), progress)
    results = [None] * len(tasks)
    for key in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
        os.environ.setdefault(key, "1")        # before the spawned workers import NumPy
    with ProcessPoolExecutor(max_workers=workers, mp_context=get_context("spawn")) as pool:
        futures = {pool.submit(run_task, task, cache_directory): i for i, task in enumerate(tasks)}
        for future in as_completed(futures):
            results[futures[future]] = future.result()
            bar.step()
    return results


def run_dask(tasks, scheduler, cache_directory=None, progress=True) -> list:
    """Run ``tasks`` on the Dask cluster at ``scheduler`` (an address, or a
    ``distributed.Client``); results in task order."""
    try:
        from distributed import Client, as_completed as dask_completed
    except ImportError:
        from raster import SceneError

        raise SceneError("chart --scheduler: dask.distributed is not installed (pip install 'raster[dask]')") from None
    client = scheduler if isinstance(scheduler, Client) else Client(scheduler)
    try:
        bar = Progress(len(tasks), progress)
        futures = [client.submit(run_task, task, cache_directory, pure=False) for task in tasks]
        index = {future.key: i for i, future in enumerate(futures)}
        results = [None] * len(tasks)
        for future in dask_completed(futures):
            results[index[future.key]] = future.result()
            bar.step()
        return results
    finally:
        if client is not scheduler:
            client.close()
