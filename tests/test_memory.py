"""raster.memory: glibc keeps the memory one frame freed for the next."""

import os
import subprocess
import sys

import pytest

import raster.memory

_FAULTS = """
import resource, raster
from raster.bench.workloads import build_workload
from raster.hsr import zbuffer
w = build_workload("W1")
for _ in range(2):
    zbuffer.resolve_depth(w.xy, w.depth, *w.size)
before = resource.getrusage(resource.RUSAGE_SELF).ru_minflt
zbuffer.resolve_depth(w.xy, w.depth, *w.size)
print(raster.memory.KEPT, resource.getrusage(resource.RUSAGE_SELF).ru_minflt - before)
"""

glibc = pytest.mark.skipif(not raster.memory._glibc(), reason="the thresholds are glibc's")


def _page_faults_of_a_third_frame(**env):
    done = subprocess.run([sys.executable, "-c", _FAULTS], capture_output=True, text=True, check=True,
                          env={**os.environ, **env})
    kept, faults = done.stdout.split()
    return kept == "True", int(faults)


@glibc
def test_a_frame_reuses_the_pages_the_previous_frame_freed():
    kept, faults = _page_faults_of_a_third_frame()
    assert kept
    assert faults <= 50          # measured: 1 (W1's depth buffer alone is 512 pages)


@glibc
def test_raster_malloc_system_leaves_the_allocator_as_it_is():
    kept, faults = _page_faults_of_a_third_frame(RASTER_MALLOC="system")
    assert not kept
    assert faults >= 500         # measured: about 1,000, the key buffer and the decoded arrays faulted in again
