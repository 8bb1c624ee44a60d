"""``shadows="none"``: every light reaches every point that faces it (the local model alone)."""

from __future__ import annotations


class NoShadows:
    """No shadow pass: nothing is blocked."""

    name = "none"
    options: dict = {}
    none = True

    def __init__(self, scene, geometry, fragments, memory_budget=None):
        pass

    def blocked(self, light_index, samples, points, normal):
        return None
