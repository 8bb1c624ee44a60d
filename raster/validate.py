"""Checks shared by the public constructors: each raises SceneError naming the value."""

import numpy as np

from .errors import SceneError


def vector(value, name, length=3, *, positive=False, nonnegative=False):
    """A finite float64 vector of the given length; a scalar is broadcast."""
    try:
        arr = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError):
        raise SceneError(f"{name}: expected {length} numbers, got {value!r}") from None
    if arr.ndim == 0:
        arr = np.full(length, float(arr))
    if arr.shape != (length,):
        raise SceneError(f"{name}: expected {length} numbers, got {value!r}")
    if not np.all(np.isfinite(arr)):
        raise SceneError(f"{name}: expected finite numbers, got {value!r}")
    if positive and not np.all(arr > 0):
        raise SceneError(f"{name}: expected positive numbers, got {value!r}")
    if nonnegative and not np.all(arr >= 0):
        raise SceneError(f"{name}: expected numbers >= 0, got {value!r}")
    return arr


def direction(value, name):
    """A non-zero 3-vector, normalised."""
    arr = vector(value, name)
    norm = np.linalg.norm(arr)
    if norm == 0:
        raise SceneError(f"{name}: expected a non-zero direction, got {value!r}")
    return arr / norm


def number(value, name, *, low=None, high=None, low_open=False, integer=False):
    """A finite number within [low, high] (or (low, high] with low_open)."""
    ok_types = (int,) if integer else (int, float)
    if isinstance(value, bool) or not isinstance(value, ok_types + (np.number,)):
        kind = "an integer" if integer else "a number"
        raise SceneError(f"{name}: expected {kind}, got {value!r}")
    value = int(value) if integer else float(value)
    if not np.isfinite(value):
        raise SceneError(f"{name}: expected a finite number, got {value!r}")
    if low is not None and (value < low or (low_open and value == low)):
        bound = f"> {low}" if low_open else f">= {low}"
        raise SceneError(f"{name}: expected a number {bound}, got {value!r}")
    if high is not None and value > high:
        raise SceneError(f"{name}: expected a number <= {high}, got {value!r}")
    return value


def choice(value, name, options):
    """One of the given strings."""
    if value not in options:
        listed = ", ".join(repr(o) for o in options)
        raise SceneError(f"{name}: expected one of {listed}, got {value!r}")
    return value


def boolean(value, name):
    """A true/false flag."""
    if not isinstance(value, (bool, np.bool_)):
        raise SceneError(f"{name}: expected true or false, got {value!r}")
    return bool(value)


def name(value, label):
    """An optional name: None or a non-empty string."""
    if value is not None and (not isinstance(value, str) or not value):
        raise SceneError(f"{label}: expected a non-empty string, got {value!r}")
    return value
