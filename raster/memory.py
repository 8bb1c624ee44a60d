"""The C allocator asked to keep freed memory for the next frame (glibc only).

A frame allocates and frees arrays of megabytes: the depth buffer, the decoded ids and
depths, the temporaries of each block of pixels. With its default settings glibc's
malloc maps blocks above its mmap threshold (128 KiB, rising as such blocks are freed, to
at most 32 MiB) afresh from the system and gives freed memory at the top of its heap
back once more than its trim threshold is free, so every frame faults its arrays in
again, a 4 KiB page at a time. On import raster sets the mmap threshold to
``MMAP_THRESHOLD`` and the trim threshold to ``TRIM_THRESHOLD``: blocks up to the first
come from the heap and are reused once freed, and the process keeps up to the second of
freed memory instead of handing it back. Memory traced by ``tracemalloc`` is the same
either way; the resident size stays nearer its peak.

``RASTER_MALLOC=system`` in the environment leaves the allocator as it is; other C
libraries than glibc are always left alone.
"""

from __future__ import annotations

import ctypes
import ctypes.util
import os

#: Blocks up to this many bytes are served from the heap (and reused), larger ones mapped.
MMAP_THRESHOLD = 32 << 20
#: Freed memory at the top of the heap kept for reuse, in bytes, before any is given back.
TRIM_THRESHOLD = 128 << 20

_M_TRIM_THRESHOLD, _M_MMAP_THRESHOLD = -1, -3      # glibc's mallopt parameters (malloc.h)


def keep_freed_memory() -> bool:
    """Set glibc's thresholds (see the module docstring); True when they were set, False where
    the C library is not glibc or ``RASTER_MALLOC=system``."""
    if os.environ.get("RASTER_MALLOC", "") == "system" or not _glibc():
        return False
    libc = ctypes.CDLL(ctypes.util.find_library("c") or "libc.so.6")
    return bool(libc.mallopt(_M_MMAP_THRESHOLD, MMAP_THRESHOLD)) and \
        bool(libc.mallopt(_M_TRIM_THRESHOLD, TRIM_THRESHOLD))


def _glibc() -> bool:
    try:
        return os.confstr("CS_GNU_LIBC_VERSION").startswith("glibc")
    except (ValueError, OSError, AttributeError):        # not a GNU C library, or no confstr
        return False


KEPT = keep_freed_memory()
"""Whether this process's allocator keeps freed memory (set once, on import)."""
