"""Checks shared by the public constructors and the scene loader: each raises SceneError
naming the value, with a short rendering of what was given (:func:`show`).

Numbers are int or float (not bool, not strings of digits); arrays are nested lists,
tuples or NumPy arrays of them. Every magnitude is at most :data:`LIMIT`.
"""

import numpy as np

from .errors import SceneError, where

#: The largest magnitude of a scene value (coordinates, colours, intensities). Shading
#: works in float32 (up to 3.4e38): positions, their differences and the distances
#: between them must stay well inside it.
LIMIT = 1e36
#: A direction shorter than this cannot be normalised reliably (its squares underflow).
SHORTEST_DIRECTION = 1e-150


def show(value, depth=0) -> str:
    """A short one-line rendering of a (TOML) value for messages: at most a few items of
    a list or table, nothing nested deeper than three levels, long strings cut."""
    if depth >= 3:
        return "..."
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, np.ndarray):
        value = value.tolist()
    if isinstance(value, (np.integer, np.floating)):
        value = value.item()
    if isinstance(value, (list, tuple)):
        items = [show(v, depth + 1) for v in list(value[:4])]
        return "[" + ", ".join(items + (["..."] if len(value) > 4 else [])) + "]"
    if isinstance(value, dict):
        items = [f"{_cut(str(k), 20)} = {show(v, depth + 1)}" for k, v in list(value.items())[:4]]
        return "{ " + ", ".join(items + (["..."] if len(value) > 4 else [])) + " }"
    if isinstance(value, str):
        return _cut(repr(value), 40)
    if isinstance(value, int) and abs(value) > 10**15:
        return f"{float(value):.3g}" if value.bit_length() < 1000 else "(an integer of more than 300 digits)"
    return _cut(repr(value), 40)


def _error(name, text) -> SceneError:
    """'name: text', or the text alone for an empty name."""
    return SceneError(where(name, text))


def _cut(text, length):
    return text if len(text) <= length else text[:length - 3] + "..."


def is_number(value) -> bool:
    """True for an int or float (NumPy's too), not a bool."""
    return isinstance(value, (int, float, np.integer, np.floating)) and not isinstance(value, (bool, np.bool_))


def array(value, name, expected) -> np.ndarray:
    """``value`` as a float64 array, its every element a finite number of magnitude at
    most LIMIT (shape not checked); ``expected`` says what was wanted, for the message."""
    if isinstance(value, np.ndarray):
        ok = value.dtype.kind in "iuf"
    else:
        ok = _all_numbers(value, 0)
    if ok:
        try:
            arr = np.asarray(value, dtype=np.float64)
        except (TypeError, ValueError, OverflowError):       # ragged lists, integers beyond float64
            ok = False
    if not ok:
        raise _error(name, f"expected {expected}, got {show(value)}")
    if not np.all(np.isfinite(arr)) or np.any(np.abs(arr) > LIMIT):
        raise _error(name, f"expected finite numbers of magnitude at most {LIMIT:g}, got {show(value)}")
    return arr


def _all_numbers(value, depth) -> bool:
    """A number, or a (nested, at most 32 deep) list or tuple of numbers."""
    if isinstance(value, (list, tuple)):
        return depth < 32 and all(_all_numbers(v, depth + 1) for v in value)
    if isinstance(value, np.ndarray):
        return value.dtype.kind in "iuf"
    return is_number(value)


def vector(value, name, length=3, *, positive=False, nonnegative=False):
    """A float64 vector of the given length; a scalar is broadcast."""
    arr = array(value, name, f"{length} numbers")
    if arr.ndim == 0:
        arr = np.full(length, float(arr))
    if arr.shape != (length,):
        raise _error(name, f"expected {length} numbers, got {show(value)}")
    if positive and not np.all(arr > 0):
        raise _error(name, f"expected positive numbers, got {show(value)}")
    if nonnegative and not np.all(arr >= 0):
        raise _error(name, f"expected numbers >= 0, got {show(value)}")
    return arr


def points(value, name, minimum=3) -> np.ndarray:
    """An (N, 3) float64 array of N >= ``minimum`` points."""
    expected = f"a list of >= {minimum} points [x, y, z]"
    arr = array(value, name, expected)
    if arr.ndim != 2 or arr.shape[1] != 3 or len(arr) < minimum:
        raise _error(name, f"expected {expected}, got {show(value)}")
    return arr


def reach(centre, extent, name):
    """Refuse a shape around ``centre`` (3,) reaching ``extent`` from it beyond ``LIMIT``."""
    if np.abs(centre).max() + extent > LIMIT:
        raise _error(name, f"expected a shape within {LIMIT:g} of the origin, got one reaching "
                           f"{np.abs(centre).max() + extent:.3g}")


def unit(vector_) -> np.ndarray | None:
    """``vector_`` (3,) scaled to unit length without overflow or underflow; None for zero."""
    largest = np.abs(vector_).max()
    if largest == 0:
        return None
    scaled = vector_ / largest
    return scaled / np.linalg.norm(scaled)


def direction(value, name):
    """A 3-vector of length at least ``SHORTEST_DIRECTION``, normalised."""
    arr = vector(value, name)
    if np.abs(arr).max() < SHORTEST_DIRECTION:
        raise _error(name, f"expected a non-zero direction (length at least {SHORTEST_DIRECTION:g}), "
                         f"got {show(value)}")
    return unit(arr)


def number(value, name, *, low=None, high=None, low_open=False, integer=False):
    """A finite number within [low, high] (or (low, high] with low_open)."""
    if not is_number(value) or (integer and not isinstance(value, (int, np.integer))):
        kind = "an integer" if integer else "a number"
        raise _error(name, f"expected {kind}, got {show(value)}")
    if integer:
        value = int(value)
    else:
        value = float(value) if abs(value) < 1e308 or isinstance(value, float) else float("inf")
        if not np.isfinite(value):
            raise _error(name, f"expected a finite number, got {show(value)}")
    if low is not None and (value < low or (low_open and value == low)):
        bound = f"> {low}" if low_open else f">= {low}"
        raise _error(name, f"expected a number {bound}, got {show(value)}")
    if high is not None and value > high:
        raise _error(name, f"expected a number <= {high}, got {show(value)}")
    return value


def choice(value, name, options):
    """One of the given strings."""
    if not isinstance(value, str) or value not in options:
        listed = ", ".join(repr(o) for o in options)
        raise _error(name, f"expected one of {listed}, got {show(value)}")
    return value


def boolean(value, name):
    """A true/false flag."""
    if not isinstance(value, (bool, np.bool_)):
        raise _error(name, f"expected true or false, got {show(value)}")
    return bool(value)


def string(value, name):
    """A non-empty string."""
    if not isinstance(value, str) or not value:
        raise _error(name, f"expected a non-empty string, got {show(value)}")
    return value


def name(value, label):
    """An optional name: None or a non-empty string."""
    return None if value is None else string(value, label)
